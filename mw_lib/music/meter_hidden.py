"""The beat network's own hidden state as evidence for the metrical-level chooser (recipe v15,
docs/beat_tracking.md; a study, `tools/meter_hidden.py`).

Every feature of `meter.FEATURES` and `meter_bar.BAR_FEATURES` reads one of three signals (the beat
activation, the downbeat activation, the onset strength) at a candidate's beats and between them.
The network's last residual stream (`ActivationModel.hidden`: 24 channels per member, the frames'
representation that the 1 x 1 output convolution maps to the beat and downbeat logits) sees +-10 s
of music and carries more than those two outputs: what a channel does at a level's beats and at
their halves and thirds may tell the level that the scores call the beat from its neighbours
(for example a channel that follows long notes or bar lines). These features measure that:

- each channel standardized over the example (mean 0, standard deviation 1 over its frames), so
  that a level's values do not depend on the example's loudness or its network's scale;
- per channel, its mean at the candidate's beats, and that mean minus its mean at the 1/2 and at
  the 1/3, 2/3 positions between consecutive beats (`CONTRASTS`);
- these 3 x C values are projected onto the first principal components of the training split's
  candidates (`Projection`, fit by `fit_projection`), so that the chooser reads a few numbers,
  not hundreds.

Frames are the network's (100 frames/s); beat positions are frames before the HMM's beat offset,
as in `meter.candidates`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# The sub-beat positions a channel's value at the beats is compared with: the half-beat, and the
# two thirds of a beat (the subdivisions the level errors confuse: 2x and 3:2 / 3x).
CONTRASTS = (2, 3)
EPS = 1e-6


def standardized(hidden: np.ndarray) -> np.ndarray:
    """Each channel of hidden (T, C) minus its mean over the frames, over its standard deviation."""
    h = np.asarray(hidden, np.float64)
    return (h - h.mean(axis=0)) / (h.std(axis=0) + EPS)


def _mean_at(z: np.ndarray, frames: np.ndarray) -> np.ndarray:
    idx = np.clip(np.rint(frames).astype(int), 0, z.shape[0] - 1)
    return z[idx].mean(axis=0)


def raw_features(beats_f: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The 3 C raw values of one candidate (beat frames beats_f) on the standardized hidden state z
    (T, C): the mean at the beats, then for each k in CONTRASTS that mean minus the mean at the j/k
    positions between consecutive beats (j = 1 .. k - 1). NaN when fewer than 2 beats or no two
    beats a whole period inside the example."""
    beats_f = np.asarray(beats_f, float)
    c = z.shape[1]
    if beats_f.size < 2:
        return np.full(c * (1 + len(CONTRASTS)), np.nan)
    period = float(np.median(np.diff(beats_f)))
    inner = beats_f[beats_f + period < z.shape[0]]
    if inner.size == 0:
        return np.full(c * (1 + len(CONTRASTS)), np.nan)
    at = _mean_at(z, beats_f)
    parts = [at]
    for k in CONTRASTS:
        pos = np.concatenate([inner + j * period / k for j in range(1, k)])
        parts.append(_mean_at(z, inner) - _mean_at(z, pos))
    return np.concatenate(parts)


@dataclasses.dataclass(frozen=True)
class Projection:
    """Principal components of raw hidden features: z = ((x - mean) / scale) @ components.T."""

    mean: np.ndarray
    """(3 C,) mean of the raw features over the fitting candidates"""
    scale: np.ndarray
    """(3 C,) their standard deviation"""
    components: np.ndarray
    """(n, 3 C) the first n principal axes of the standardized features, unit rows"""

    @property
    def n(self) -> int:
        return int(self.components.shape[0])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The projection of raw features x (..., 3 C) onto the n components (..., n)."""
        x = np.asarray(x, float)
        if x.shape[-1] != self.mean.size:
            raise ValueError(f"raw hidden features have {x.shape[-1]} values, the projection was "
                             f"fit on {self.mean.size}")
        return ((x - self.mean) / self.scale) @ self.components.T

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist(),
                "components": self.components.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Projection":
        return cls(np.asarray(d["mean"], float), np.asarray(d["scale"], float),
                   np.asarray(d["components"], float))


def fit_projection(x: np.ndarray, n: int) -> Projection:
    """The first n principal components of the rows of x (candidates, 3 C), each column
    standardized first (a channel with a large spread does not own the axes)."""
    x = np.asarray(x, float)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"fit_projection needs a (candidates, features) array of at least 2 rows, "
                         f"got shape {x.shape}")
    if not 1 <= n <= min(x.shape):
        raise ValueError(f"n = {n} components: needs 1 <= n <= {min(x.shape)}")
    mean, scale = x.mean(axis=0), x.std(axis=0) + EPS
    _, _, vt = np.linalg.svd((x - mean) / scale, full_matrices=False)
    return Projection(mean, scale, vt[:n])


def names(n: int) -> tuple:
    """The chooser's names of n projected hidden features."""
    return tuple(f"hidden_pc{i + 1}" for i in range(n))
