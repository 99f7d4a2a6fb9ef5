"""How much a finite set of excerpts can tell: bootstrap intervals of a mean over excerpts, of a
paired difference between two trackers on the same excerpts, of a difference between two sets, and
the Wilson interval of a share (docs/protocols.md, "What the test set can resolve").

Resampling is over excerpts (the unit the sets are drawn by), with a seeded generator, so every
interval is reproducible to the last digit.
"""

from __future__ import annotations

import math

import numpy as np

N_RESAMPLES = 10_000
LEVEL = 0.95


def _check(values, name: str) -> np.ndarray:
    v = np.asarray(values, float).ravel()
    if v.size < 2:
        raise ValueError(f"{name}: a bootstrap needs at least 2 values, got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: {int(np.sum(~np.isfinite(v)))} values are not finite")
    return v


def _interval(stats: np.ndarray, level: float) -> tuple[float, float]:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def bootstrap_mean_ci(values, level: float = LEVEL, n_resamples: int = N_RESAMPLES,
                      seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean of values and its percentile bootstrap interval at `level`,
    resampling the values with replacement n_resamples times."""
    v = _check(values, "bootstrap_mean_ci")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_resamples, v.size))].mean(axis=1)
    return (float(v.mean()), *_interval(means, level))


def paired_difference_ci(a, b, level: float = LEVEL, n_resamples: int = N_RESAMPLES,
                         seed: int = 0) -> tuple[float, float, float]:
    """(mean of a - b, low, high) for two scores of the same excerpts (a[i], b[i] on excerpt i),
    resampling excerpts."""
    a, b = _check(a, "paired_difference_ci a"), _check(b, "paired_difference_ci b")
    if a.size != b.size:
        raise ValueError(f"paired_difference_ci: {a.size} against {b.size} values (needs one pair "
                         "per excerpt)")
    return bootstrap_mean_ci(a - b, level, n_resamples, seed)


def set_difference_ci(a, b, level: float = LEVEL, n_resamples: int = N_RESAMPLES,
                      seed: int = 0) -> tuple[float, float, float]:
    """(mean(a) - mean(b), low, high) for two independent sets of excerpts, each resampled on its
    own."""
    a, b = _check(a, "set_difference_ci a"), _check(b, "set_difference_ci b")
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, size=(n_resamples, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, size=(n_resamples, b.size))].mean(axis=1)
    return (float(a.mean() - b.mean()), *_interval(ma - mb, level))


def wilson_interval(k: int, n: int, level: float = LEVEL) -> tuple[float, float, float]:
    """(k / n, low, high): the Wilson score interval of a share of k successes in n trials."""
    from scipy.stats import norm

    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval needs 0 <= k <= n and n >= 1, got k={k}, n={n}")
    z = float(norm.ppf((1 + level) / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)
