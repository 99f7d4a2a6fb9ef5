"""The beat phase: whether a decoded beat grid or its half-beat shift is on the beat.

Why this exists (found on validation with offline v9, `results/tables/beat_no_beat_gate_per_track.csv`):
of the validation examples the tracker misses (F < 0.8), 19 of 400 are at the true tempo but off
in phase, most of them on the off-beat all along; in the dance, three of the six test misses at
the true tempo are on the off-beat. The HMM places a grid where the beat activation is highest;
over an unaccompanied tune the network fires on the half-beat almost as much as on the beat
(`meter`'s `act_vs_half`), so a weak cue decides. Music keeps other evidence of where the beat
is: the network's downbeat output falls on a bar's first beat, never between beats; notes that
start on a beat tend to last longer than those between (an agogic accent) and to sound more
often; the onset strength of the low bands (a bass note, a drum) marks the beat.

`grid_features` measures that evidence at a grid's positions (`PHASE_FEATURES`), `pair_features`
the difference between a decoded grid's half-beat shift and the grid, and `fit` a logistic model
of which of the two is on the beat. `tools/phase_evidence.py` (validation data only,
results/tables/beat_phase_evidence.md) found that none of it helps the shipped decoder (v9): each
cue sides with the true beats against their half-beat shift on 80-98 % of the 400 validation
examples, but of the 4 decoded on the off-beat only the loudness after the position (3 of 4) and
the onset strength (1 of 4) side with the shift, and choosing between every decode and its shift
at best (each example's better of the two, 13 examples) would raise the four validation sets'
mean F by 0.012 only; logistic choosers fit on the validation examples themselves (in-sample)
gain nothing. Most phase errors are part of a tune, after a bar that moves the pulse, not all of
it. Kept as the study's instrument; no tracker uses it.

Local phase: `beat_hmm.viterbi`'s `log_jump` lets the HMM's path jump to any state with log probability
`log_jump` per frame, so that after a bar that moves the pulse the grid can re-align at once
instead of through several beats of tempo change; `decode_level_with_jumps` decodes the offline
decoder's chosen level again that way, in the state space it was decoded in. On the same
validation examples it does not help either (`tools/phase_evidence.py`, the `phase jumps` rows):
at log p -100 the path never jumps, at -50 the four-set F moves by +0.0002, and at -25 and -15 it
falls by 0.003 and 0.014 (the meter-mix set, which holds most of the tunes with an irregular bar,
gains 0.004 at -25 while the others lose more). The activation does not mark where a pulse moved
clearly enough for the path to follow it there and nowhere else.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.music.beat_hmm import BeatStateSpace, HMMConfig, viterbi
from mw_lib.music.envelope import FPS
from mw_lib.music.meter import BAND, EPS, RADIUS, _local_max, onset_flux, onset_strength

# Mel bands counted as low (the first LOW_BANDS of 64 bands from 30 Hz: up to about 400 Hz).
LOW_BANDS = 16
# An onset peak: a local maximum of the onset strength (over +-PEAK_HALF frames) above PEAK_MIN
# times its mean.
PEAK_HALF = 3
PEAK_MIN = 0.5
PHASE_FEATURES = (
    "log_act",         # log mean beat activation at the positions
    "log_downbeat",    # log mean downbeat activation at the positions
    "log_onset",       # log mean onset strength (all bands)
    "log_onset_low",   # log mean onset strength of the low bands
    "onset_hit",       # fraction of positions with an onset peak within +-meter.RADIUS frames
    "note_length",     # mean length (beats: time to the next onset peak) of the notes starting at
                       # the positions, 0 where none starts
    "loudness",        # mean network input (log mel power) over the first quarter period after
)


def half_shift(beats_f: np.ndarray, n_frames: int) -> np.ndarray:
    """The grid half a beat away from beats_f (frames): the midpoints of consecutive beats, and
    half a period before the first and after the last beat where inside [0, n_frames)."""
    b = np.asarray(beats_f, float)
    if b.size < 2:
        return b.copy()
    mid = 0.5 * (b[1:] + b[:-1])
    first, last = b[0] - 0.5 * (b[1] - b[0]), b[-1] + 0.5 * (b[-1] - b[-2])
    return np.concatenate([[first] if first >= 0 else [], mid, [last] if last < n_frames else []])


def onset_peaks(onset: np.ndarray) -> np.ndarray:
    """Frames of the onset peaks of an onset-strength signal (mean 1): local maxima over
    +-PEAK_HALF frames above PEAK_MIN."""
    from scipy.ndimage import maximum_filter1d

    o = np.asarray(onset, float)
    peak = (o == maximum_filter1d(o, 2 * PEAK_HALF + 1, mode="nearest")) & (o > PEAK_MIN)
    return np.flatnonzero(peak)


@dataclasses.dataclass
class Signals:
    """What `grid_features` reads of one excerpt, all at FPS: the beat and downbeat activation,
    the onset strength of all and of the low bands (each over its mean), its peaks (frames) and
    the frame loudness (mean network input over the bands)."""

    act: np.ndarray
    downbeat: np.ndarray
    onset: np.ndarray
    onset_low: np.ndarray
    peaks: np.ndarray
    loudness: np.ndarray

    @classmethod
    def of(cls, act: np.ndarray, downbeat: np.ndarray, mel: np.ndarray) -> "Signals":
        mel = np.asarray(mel, np.float32)
        low = onset_flux(mel[:, :LOW_BANDS])
        onset = onset_strength(mel)
        return cls(_local_max(act), _local_max(downbeat), _local_max(onset),
                   _local_max(low / max(float(low.mean()), 1e-9)), onset_peaks(onset),
                   mel.mean(axis=1).astype(float))


def grid_features(sig: Signals, positions_f: np.ndarray, period_f: float) -> np.ndarray:
    """PHASE_FEATURES of a grid (positions in frames, its beat period in frames) as an array."""
    n = sig.act.size
    idx = np.round(np.asarray(positions_f, float)).astype(int)
    idx = idx[(idx >= 0) & (idx < n)]
    if idx.size < 2:
        return np.full(len(PHASE_FEATURES), np.nan)
    peaks = sig.peaks
    hit, length = np.zeros(idx.size, bool), np.zeros(idx.size)
    if peaks.size >= 2:
        # The onset peak nearest each position, and whether it is within RADIUS frames.
        j = np.clip(np.searchsorted(peaks, idx), 1, peaks.size - 1)
        near = np.where(np.abs(peaks[j - 1] - idx) <= np.abs(peaks[j] - idx), j - 1, j)
        hit = np.abs(peaks[near] - idx) <= RADIUS
        nxt = near + 1
        ok = hit & (nxt < peaks.size)
        length[ok] = (peaks[nxt[ok]] - peaks[near[ok]]) / period_f
    q = max(int(round(period_f / 4)), 1)
    loud = [sig.loudness[i:i + q].mean() for i in idx if i + q <= n]
    vals = {
        "log_act": np.log(sig.act[idx].mean() + EPS),
        "log_downbeat": np.log(sig.downbeat[idx].mean() + EPS),
        "log_onset": np.log(sig.onset[idx].mean() + EPS),
        "log_onset_low": np.log(sig.onset_low[idx].mean() + EPS),
        "onset_hit": float(hit.mean()),
        "note_length": float(length.mean()),
        "loudness": float(np.mean(loud)) if loud else 0.0,
    }
    return np.array([vals[f] for f in PHASE_FEATURES], float)


def pair_features(sig: Signals, beats_f: np.ndarray) -> np.ndarray:
    """features(half-beat shift) - features(grid) of a decoded grid (frames): the evidence that
    the shift is on the beat instead."""
    b = np.asarray(beats_f, float)
    if b.size < 3:
        return np.full(len(PHASE_FEATURES), np.nan)
    period = float(np.median(np.diff(b)))
    return grid_features(sig, half_shift(b, sig.act.size), period) - grid_features(sig, b, period)


def fit(d: np.ndarray, y: np.ndarray, l2: float, symmetric: bool) -> tuple[np.ndarray, float, np.ndarray]:
    """Logistic regression of y (1: the shift is on the beat) on pair features d (N, F) with an L2
    penalty l2 on the standardized weights. symmetric: the pairs are presented both ways
    (d, y) and (-d, 1 - y) and the model has no bias (antisymmetric). Returns (weights, bias,
    std)."""
    from scipy.optimize import minimize

    d, y = np.asarray(d, float), np.asarray(y, float)
    if symmetric:
        d, y = np.concatenate([d, -d]), np.concatenate([y, 1 - y])
    std = np.sqrt((d ** 2).mean(axis=0)) + 1e-9
    z = d / std
    nb = 0 if symmetric else 1

    def loss(w):
        s = z @ w[:z.shape[1]] + (w[-1] if nb else 0.0)
        p = 1 / (1 + np.exp(-s))
        nll = np.logaddexp(0, s) - y * s
        g = z.T @ (p - y) / y.size
        grad = np.concatenate([g + l2 * w[:z.shape[1]], [np.mean(p - y)] if nb else []])
        return nll.mean() + 0.5 * l2 * np.sum(w[:z.shape[1]] ** 2), grad

    w = minimize(loss, np.zeros(z.shape[1] + nb), jac=True, method="L-BFGS-B").x
    return w[:z.shape[1]], float(w[-1]) if nb else 0.0, std


def decode_level_with_jumps(act: np.ndarray, hmm: HMMConfig, ratio: float, bpm: float,
                            log_jump: float) -> np.ndarray:
    """A level of the offline decoder (`neural.offline_decode`'s chosen level: its ratio to the
    free decode's tempo and its tempo in BPM) decoded again in the state space it was decoded in
    (the HMM's whole tempo range for ratio 1; for another, the tempo held within meter.BAND of
    `bpm`, as `meter.candidates` holds it), with phase jumps (`beat_hmm.viterbi` with `log_jump`; -inf
    gives that level's own beats). Returns beat frames."""
    from mw_lib.music.neural import state_space

    if ratio == 1.0:
        space = state_space(hmm)
    else:
        space = BeatStateSpace(dataclasses.replace(hmm, min_bpm=bpm * (1 - BAND), max_bpm=bpm * (1 + BAND),
                                                   tempo_prior_sigma_oct=0.0))
    return viterbi(act, space, log_jump)[0]
