"""The dance's metrical level: the candidate level whose folded steps most probably land on every beat.

Why: `dance` steps on the offline tracker's beats folded by powers of two into
[`tempo.DANCE_FMIN_HZ`, 4] Hz ([conventions](../../docs/conventions.md#tempo-fold)), and the dance's
goal (issue 15) is an RF footfall within 0.06 s of every true beat. Steps at twice the true level
meet it (every other step is extra); steps at half the true level, at 3:2, or on the off-beat do
not. The level chooser (`meter`) picks the level most probably right by F-measure, which treats
those errors alike; the dance can instead take a level whose steps also cover the levels that the
chooser finds nearly as likely.

How: for the candidate levels c, t of one decode, cover[c, t] = 1 when c's folded steps lie within
`tol_s` of every beat of t in the window (`coverage_matrix`); with the chooser's probabilities p
(`meter.MeterChooser.probabilities`), c's expected coverage is (cover @ p)[c]. `dance_pick` keeps
the chooser's pick unless another level's expected coverage exceeds the pick's by more than
`delta` (then it takes the one with the highest). delta = inf never moves the pick; it is chosen on
validation (`tools/dance_level.py`, docs/beat_tracking.md, v13) and shipped as `dance_level.json`
beside the offline model.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError

# A footfall this close to a beat counts (s): the dance goal's bound.
TOL_S = 0.06
# The coverage window starts here (s): the dance is scored from 5 s on (the mir_eval trim alike).
WINDOW_START_S = 5.0
# ... and ends this long before the last frame (s): a decode's last beats are its least certain.
WINDOW_END_MARGIN_S = 2.0
# The deltas the study weighs (inf: the chooser's pick, the shipped behaviour before v13).
DELTA_GRID = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, math.inf)
FILE = "dance_level.json"


def coverage_window(duration_s: float) -> tuple[float, float]:
    """The window (s) in which a level's beats must be covered: WINDOW_START_S to
    WINDOW_END_MARGIN_S before the end, or the whole file when that leaves nothing."""
    lo, hi = WINDOW_START_S, float(duration_s) - WINDOW_END_MARGIN_S
    return (lo, hi) if hi > lo else (0.0, float(duration_s))


def coverage_matrix(beat_lists: list[np.ndarray], fmin_hz: float, window_s: tuple[float, float],
                    tol_s: float = TOL_S) -> np.ndarray:
    """(C, C) array: [c, t] = 1.0 when level c's beats, folded as `dance` folds them
    (`evaluate.ideal_footfall_dt_max`), lie within tol_s of every beat (s) of level t inside
    window_s; 0.0 otherwise (also when t has no beat there or c fewer than 3)."""
    from mw_lib.music.evaluate import ideal_footfall_dt_max

    n = len(beat_lists)
    out = np.zeros((n, n))
    for c in range(n):
        for t in range(n):
            dt = ideal_footfall_dt_max(beat_lists[c], beat_lists[t], fmin_hz, window_s)
            out[c, t] = float(np.isfinite(dt) and dt <= tol_s)
    return out


def expected_coverage(beat_lists: list[np.ndarray], probs: np.ndarray, fmin_hz: float,
                      window_s: tuple[float, float], tol_s: float = TOL_S) -> np.ndarray:
    """(C,) each level's expected coverage: the probability mass (probs, the chooser's) of the
    levels its folded steps cover (`coverage_matrix`)."""
    return coverage_matrix(beat_lists, fmin_hz, window_s, tol_s) @ _checked(beat_lists, probs)


def _checked(beat_lists: list, probs) -> np.ndarray:
    """probs as a float array, one per level (ValueError otherwise)."""
    probs = np.asarray(probs, float)
    if probs.shape != (len(beat_lists),):
        raise ValueError(f"{probs.shape[0] if probs.ndim else 0} probabilities for "
                         f"{len(beat_lists)} levels")
    return probs


def pick_by_coverage(expected: np.ndarray, probs: np.ndarray, delta: float) -> int:
    """The chooser's pick (argmax probs) unless another level's expected coverage exceeds the
    pick's by more than delta (then the highest; ties to the earlier level)."""
    pick = int(np.argmax(probs))
    best = int(np.argmax(expected))
    return best if expected[best] > expected[pick] + delta else pick


def dance_pick(beat_lists: list[np.ndarray], probs: np.ndarray, delta: float, fmin_hz: float,
               window_s: tuple[float, float], tol_s: float = TOL_S) -> int:
    """The level the dance steps to: `pick_by_coverage` of the levels' `expected_coverage`
    (the chooser's pick when delta is inf or there is one level)."""
    probs = _checked(beat_lists, probs)
    if not math.isfinite(delta) or len(beat_lists) < 2:
        return int(np.argmax(probs))
    return pick_by_coverage(expected_coverage(beat_lists, probs, fmin_hz, window_s, tol_s), probs, delta)


def save(folder, delta: float, record: dict) -> Path:
    """Writes FILE in folder: {'delta' (null for inf), 'tol_s', 'record'}."""
    path = Path(folder) / FILE
    path.write_text(json.dumps({"delta": None if not math.isfinite(delta) else float(delta),
                                "tol_s": TOL_S, "record": record}, indent=2, default=float))
    return path


def load_delta(folder) -> float:
    """The shipped delta of the model in folder: inf (the chooser's pick) when it has no FILE."""
    path = Path(folder) / FILE
    if not path.exists():
        return math.inf
    try:
        d = json.loads(path.read_text())["delta"]
    except (json.JSONDecodeError, KeyError) as err:
        raise CheckpointError(f"{path} is not a dance-level record ({err})") from err
    if d is None:
        return math.inf
    if not isinstance(d, (int, float)) or d < 0:
        raise CheckpointError(f"{path}: delta must be null or a number >= 0, got {d!r}")
    return float(d)
