"""Melodic repetition as evidence for the metrical-level chooser (recipe v16, docs/beat_tracking.md;
a study, `tools/meter_selfsim.py`).

The renderings of the dance tunes (validation, test and the training's dance segments) play every
note at one velocity, so a run of even eighths carries no accent: in a double jig the 6/8 grouping
(3 + 3 eighths) and the 3/4 one (2 + 2 + 2) hit the same onsets and the same bar lines, and the
chooser's activation, onset and bar features read both levels alike (v9's largest test-like
validation misses are jigs at 3:2 of their tempo). What tells them apart is the melody: its figures
repeat with the beat (an arpeggio of three eighths in a jig). These features measure how much the
spectrum repeats at a candidate's beat period and its multiples and fractions: the log-mel frames
(the network's input, `activation.frames_to_features`), each band minus its mean over the example
and each frame scaled to unit length, and the mean cosine similarity of frame t and frame t + lag
over the example, at lag = k x the candidate's median beat period for k in `LAGS` (a fractional lag
is interpolated between the two integer lags around it). Frames are 100 per second.
"""

from __future__ import annotations

import numpy as np

# Multiples of the beat period the repetition is read at: a third and a half of a beat (the
# subdivisions a level error confuses with the beat), the beat, and bars of 2, 3 and 4 beats.
LAGS = (1 / 3, 1 / 2, 1.0, 2.0, 3.0, 4.0)
_LAG_NAMES = ("third", "half", "beat", "bar2", "bar3", "bar4")
SELFSIM_FEATURES = tuple(f"selfsim_{name}" for name in _LAG_NAMES)
# v16b: the similarity at each lag minus the mean of the similarities at (1 - PEAK_OFFSET) and
# (1 + PEAK_OFFSET) times it. v16's plain similarities fall with the lag (a note sounds for a while,
# so near frames are alike), which favours the faster level whatever the melody does; a melody that
# repeats with the beat makes a peak at the beat's lag above its neighbours.
PEAK_OFFSET = 0.2
SELFSIM_PEAK_FEATURES = tuple(f"selfsim_peak_{name}" for name in _LAG_NAMES)
EPS = 1e-9


def unit_frames(mel: np.ndarray) -> np.ndarray:
    """The frames (T, bands) with each band's mean over the frames removed, each frame then scaled
    to unit length (a silent frame stays zero)."""
    x = np.asarray(mel, np.float64)
    x = x - x.mean(axis=0)
    return x / (np.linalg.norm(x, axis=1, keepdims=True) + EPS)


def similarity_at(z: np.ndarray, lag: float) -> float:
    """Mean cosine similarity of unit frames z[t] and z[t + lag] over every t with both inside the
    example (lag in frames, > 0; a fractional lag interpolates linearly between the similarities at
    its floor and its ceiling). NaN when the lag is not shorter than the example."""
    if lag <= 0:
        raise ValueError(f"similarity_at needs a positive lag (frames), got {lag}")
    lo = int(np.floor(lag))
    w = lag - lo

    def at(k: int) -> float:
        if k <= 0:
            return 1.0
        if k >= z.shape[0]:
            return np.nan
        return float(np.einsum("ij,ij->i", z[:-k], z[k:]).mean())

    return at(lo) if w < 1e-9 else (1 - w) * at(lo) + w * at(lo + 1)


def selfsim_features(beats_f: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The SELFSIM_FEATURES of one candidate (its beat frames) on unit frames z: the similarity at
    k x its median beat period for k in LAGS. NaN when fewer than 2 beats."""
    beats_f = np.asarray(beats_f, float)
    if beats_f.size < 2:
        return np.full(len(LAGS), np.nan)
    period = float(np.median(np.diff(beats_f)))
    return np.array([similarity_at(z, k * period) for k in LAGS])


def selfsim_peak_features(beats_f: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The SELFSIM_PEAK_FEATURES of one candidate (v16b): for each lag L = k x its median beat
    period (k in LAGS), the similarity at L minus the mean of those at (1 -+ PEAK_OFFSET) L. NaN
    when fewer than 2 beats."""
    beats_f = np.asarray(beats_f, float)
    if beats_f.size < 2:
        return np.full(len(LAGS), np.nan)
    period = float(np.median(np.diff(beats_f)))
    out = []
    for k in LAGS:
        lag = k * period
        out.append(similarity_at(z, lag) - 0.5 * (similarity_at(z, (1 - PEAK_OFFSET) * lag)
                                                  + similarity_at(z, (1 + PEAK_OFFSET) * lag)))
    return np.array(out)
