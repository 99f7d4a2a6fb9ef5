"""Tempo-and-phase hidden Markov model over a beat activation (Krebs, Boeck and Widmer 2015,
"An efficient state-space model for joint tempo and meter tracking"; the beat-only form that
madmom's DBNBeatTrackingProcessor uses).

The hidden state is (interval tau in frames, position p in 0 .. tau - 1), p = 0 on a beat. The
position advances by one frame per frame; only when a beat period ends (p = tau - 1 -> p = 0)
may the interval change, to tau' with probability proportional to exp(-lambda |tau' / tau - 1|).
The activation a_t is the observation: a beat-region state (|p| <= region_half_frames, mod tau)
emits with likelihood a_t, any other with (1 - a_t) / (obs_lambda - 1).

Offline: Viterbi (the most likely state sequence; beats where it passes p = 0). Online: forward
filtering (the posterior given frames up to now), from which the tracker reads the most likely
(tau, p) at each frame; a small `reset` probability of jumping to any state keeps the filter able
to re-lock after a phase jump or a wrong lock.

Every sum and maximum over the transitions uses the structure (a shift within each tempo plus a
tau x tau matrix at beat ends), so one frame costs O(states + tempi^2).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.music.envelope import FPS


@dataclasses.dataclass(frozen=True)
class HMMConfig:
    """Parameters of the beat HMM (chosen on the validation split)."""

    min_bpm: float = 55.0
    """slowest tempo the model can hold"""
    max_bpm: float = 215.0
    """fastest tempo the model can hold"""
    transition_lambda: float = 100.0
    """how strongly the interval resists change at a beat (larger: steadier tempo)"""
    obs_lambda: int = 16
    """a non-beat state emits (1 - a) / (obs_lambda - 1): larger, a low activation between beats
    costs the beat states less against the others"""
    region_half_frames: int = 1
    """beat-region states: positions within this many frames of the beat (both sides)"""
    reset: float = 1e-5
    """online: probability per frame of jumping to a uniformly drawn state (re-locking)"""
    tempo_prior_sigma_oct: float = 0.0
    """> 0: initial log-normal tempo prior around prior_bpm (octaves); 0: uniform"""
    prior_bpm: float = 120.0
    """centre of the initial tempo prior"""
    beat_offset_s: float = 0.0
    """added to every decoded beat time (s): minus the median timing error of the decoded beats
    on the validation split (a frame's 64-ms window hears an onset up to 32 ms before the frame's
    centre, so activations can lead the beat); chosen by `train_beats.select_decoder`"""


class BeatStateSpace:
    """States ordered tempo by tempo: for interval tau, positions 0 .. tau - 1 are contiguous."""

    def __init__(self, cfg: HMMConfig = HMMConfig(), fps: int = FPS):
        self.cfg = cfg
        lo = int(np.floor(60.0 * fps / cfg.max_bpm))
        hi = int(np.ceil(60.0 * fps / cfg.min_bpm))
        self.intervals = np.arange(lo, hi + 1)
        self.fps = fps
        self.first = np.concatenate([[0], np.cumsum(self.intervals)[:-1]])
        self.last = self.first + self.intervals - 1
        self.n_states = int(self.intervals.sum())
        self.state_interval = np.repeat(self.intervals, self.intervals)
        self.state_tempo_index = np.repeat(np.arange(self.intervals.size), self.intervals)
        self.state_position = np.arange(self.n_states) - np.repeat(self.first, self.intervals)
        # The beat region is centred on p = 0 (the beat), so that the decoded beat sits in the
        # middle of the activation's peak rather than at its start, and it is as wide in frames
        # at every tempo (the network's peaks are: a region growing with the period, as in
        # madmom, makes slow tempi pay for empty region frames and favours double tempo).
        half = cfg.region_half_frames
        pos = self.state_position
        self.beat_region = (pos <= half) | (self.state_interval - pos <= half)
        ratio = self.intervals[None, :] / self.intervals[:, None]
        trans = np.exp(-cfg.transition_lambda * np.abs(ratio - 1.0))
        self.trans = trans / trans.sum(axis=1, keepdims=True)   # [from tau, to tau]
        with np.errstate(divide="ignore"):
            self.log_trans = np.log(self.trans)
        not_first = np.ones(self.n_states, bool)
        not_first[self.first] = False
        self.not_first = np.flatnonzero(not_first)
        prior = np.ones(self.intervals.size)
        if cfg.tempo_prior_sigma_oct > 0:
            bpm = 60.0 * fps / self.intervals
            prior = np.exp(-0.5 * (np.log2(bpm / cfg.prior_bpm) / cfg.tempo_prior_sigma_oct) ** 2)
        # Initial distribution: each tempo weighted by its prior, uniform over its positions.
        init = np.repeat(prior / self.intervals, self.intervals)
        self.init = init / init.sum()

    def bpm_of(self, state) -> np.ndarray:
        return 60.0 * self.fps / self.state_interval[state]

    def log_obs(self, act: float) -> np.ndarray:
        a = float(np.clip(act, 1e-6, 1 - 1e-6))
        return np.where(self.beat_region, np.log(a), np.log((1 - a) / (self.cfg.obs_lambda - 1)))


def viterbi(act: np.ndarray, space: BeatStateSpace,
            log_jump: float = -np.inf) -> tuple[np.ndarray, float]:
    """Most likely state path of a beat activation (T,); returns (beat frames, each moved to the
    activation peak of its beat region, and the path's log probability). log_jump (finite): one
    more transition, from the previous frame's best state to any state with log probability
    log_jump + the state's initial log probability (a jump of the phase or the tempo at any
    frame; `phase.decode_level_with_jumps`); -inf, the default, is the model above."""
    act = np.clip(np.asarray(act, np.float64), 1e-6, 1 - 1e-6)
    T = act.size
    if T == 0:
        return np.zeros(0, int), -np.inf
    log_a, log_na = np.log(act), np.log((1 - act) / (space.cfg.obs_lambda - 1))
    region = space.beat_region
    log_init = np.log(space.init)
    delta = log_init + np.where(region, log_a[0], log_na[0])
    n_tau = space.intervals.size
    back = np.empty((T, n_tau), np.int32)  # best previous tempo index for each tempo's p = 0
    jumps = np.isfinite(log_jump)
    if jumps:
        jumped = np.zeros((T, space.n_states), bool)
        jump_from = np.zeros(T, np.int64)
    prev_nf = space.not_first - 1
    cols = np.arange(n_tau)
    for t in range(1, T):
        new = np.empty_like(delta)
        new[space.not_first] = delta[prev_nf]
        cand = delta[space.last][:, None] + space.log_trans
        best = np.argmax(cand, axis=0)
        back[t] = best
        new[space.first] = cand[best, cols]
        if jumps:
            jump_from[t] = int(np.argmax(delta))
            via_jump = delta[jump_from[t]] + log_jump + log_init
            jumped[t] = via_jump > new
            new = np.where(jumped[t], via_jump, new)
        delta = new + np.where(region, log_a[t], log_na[t])
    state = int(np.argmax(delta))
    logp = float(delta[state])
    path = np.empty(T, np.int64)
    path[-1] = state
    tau_index = space.state_tempo_index
    for t in range(T - 1, 0, -1):
        s = path[t]
        if jumps and jumped[t, s]:
            path[t - 1] = jump_from[t]
        elif s == space.first[tau_index[s]]:
            path[t - 1] = space.last[back[t, tau_index[s]]]
        else:
            path[t - 1] = s - 1
    beats = np.flatnonzero(space.state_position[path] == 0)
    beats = correct_to_peaks(beats, act, space)
    return beats, logp


def correct_to_peaks(frames: np.ndarray, act: np.ndarray, space: BeatStateSpace) -> np.ndarray:
    """Moves each decoded beat to the activation's maximum inside its beat region (every state
    of the region explains the activation equally well, so the path may sit a frame off the
    peak; madmom's `correct=True` does the same)."""
    out = np.asarray(frames, int).copy()
    act = np.asarray(act)
    half = space.cfg.region_half_frames
    for i, f in enumerate(out):
        lo, hi = max(f - half, 0), min(f + half + 1, act.size)
        if hi > lo:
            out[i] = lo + int(np.argmax(act[lo:hi]))
    return out


class ForwardFilter:
    """Online posterior over (tau, p) given the activations so far; one `step` per frame."""

    def __init__(self, space: BeatStateSpace):
        self.space = space
        self.alpha = space.init.copy()
        self._prev_nf = space.not_first - 1
        self.frames = 0

    def step(self, act: float) -> np.ndarray:
        sp = self.space
        a = self.alpha
        new = np.empty_like(a)
        if self.frames > 0:
            new[sp.not_first] = a[self._prev_nf]
            new[sp.first] = a[sp.last] @ sp.trans
            if sp.cfg.reset > 0:
                new = (1 - sp.cfg.reset) * new + sp.cfg.reset * sp.init
        else:
            new[:] = a
        act = float(np.clip(act, 1e-6, 1 - 1e-6))
        new *= np.where(sp.beat_region, act, (1 - act) / (sp.cfg.obs_lambda - 1))
        total = new.sum()
        self.alpha = new / total if total > 0 and np.isfinite(total) else sp.init.copy()
        self.frames += 1
        return self.alpha

    def map_state(self) -> int:
        return int(np.argmax(self.alpha))

    def tempo_posterior(self) -> np.ndarray:
        """Posterior probability of each interval (space.intervals order)."""
        return np.bincount(self.space.state_tempo_index, weights=self.alpha,
                           minlength=self.space.intervals.size)


def tempo_candidates(weights: np.ndarray, space: BeatStateSpace, n: int = 3,
                     min_ratio_apart: float = 0.08, width: float = 0.03) -> list[dict]:
    """The n largest local maxima of a distribution over intervals as [{'bpm', 'weight'}]."""
    w = np.asarray(weights, float)
    w = w / w.sum() if w.sum() > 0 else w
    order = np.argsort(w)[::-1]
    out = []
    bpm = 60.0 * space.fps / space.intervals
    for i in order:
        if len(out) >= n:
            break
        if any(abs(bpm[i] / c["bpm"] - 1) < min_ratio_apart for c in out):
            continue
        # Sum the weight of the peak's neighbourhood (integer intervals split a tempo).
        near = np.abs(bpm / bpm[i] - 1) <= width
        out.append({"bpm": float(bpm[i]), "weight": float(w[near].sum())})
    return out
