"""Bar-level evidence for the metrical-level chooser: how a candidate level's beats group into bars.

Why (found on validation with offline v8, `tools/meter_features.py`): over the second-source and
test-like validation tunes the best of the chooser's candidate levels reaches F 0.97 / 0.95, its
pick 0.92 / 0.84; the losses are jigs taken at 3:2 or 3 times their tempo, strathspeys at twice
theirs, fast reels at half theirs. `meter.FEATURES` look inside one beat (the activation at the
beats against their 1/2, 1/3 and 1/4 subdivisions); none looks across beats. A jig's beats (dotted
quarters) fall two to a bar, its 3:2 level's (quarters) three to a bar and its eighths six: the
network's downbeat output and the onset strength mark the bar, so the accent pattern of the
candidate's beats tells how many of them a bar holds.

For k in BEATS_PER_BAR, `bar_contrast` is the log ratio of the mean value at the beats of the
best phase (every k-th beat from one of the first k) to the mean at the others: high when the
signal accents one beat in k. Read at each beat as the signal's maximum within +-`meter.RADIUS`
frames.
"""

from __future__ import annotations

import numpy as np

BEATS_PER_BAR = (2, 3, 4)
BAR_FEATURES = tuple(f"{sig}_bar{k}" for sig in ("downbeat", "onset", "act") for k in BEATS_PER_BAR)
EPS = 1e-3


def at_beats(x_max: np.ndarray, beats_f: np.ndarray) -> np.ndarray:
    """Values of x_max (a `meter._local_max` signal) at each beat frame inside the signal."""
    idx = np.round(np.asarray(beats_f, float)).astype(int)
    return x_max[idx[(idx >= 0) & (idx < x_max.size)]]


def bar_contrast(values: np.ndarray, k: int) -> float:
    """max over phases p < k of log(mean(values[p::k]) / mean(the other values)); 0 with fewer
    than 2k beats (too few bars to say)."""
    v = np.asarray(values, float)
    if v.size < 2 * k:
        return 0.0
    best = -np.inf
    for p in range(k):
        mask = np.zeros(v.size, bool)
        mask[p::k] = True
        best = max(best, float(np.log(v[mask].mean() + EPS) - np.log(v[~mask].mean() + EPS)))
    return best


def bar_features(beats_f: np.ndarray, act_max: np.ndarray, downbeat_max: np.ndarray,
                 onset_max: np.ndarray) -> np.ndarray:
    """BAR_FEATURES of one candidate's beat frames, from the local-max signals
    (`meter._local_max` of the downbeat activation, onset strength and beat activation)."""
    sig = {"downbeat": downbeat_max, "onset": onset_max, "act": act_max}
    vals = {}
    for name, x in sig.items():
        v = at_beats(x, beats_f)
        for k in BEATS_PER_BAR:
            vals[f"{name}_bar{k}"] = bar_contrast(v, k)
    return np.array([vals[f] for f in BAR_FEATURES], float)
