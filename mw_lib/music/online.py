"""The online (causal) beat tracker of the real-time controller.

Fed timestamped audio blocks in order, it computes the 100 fps envelope as soon as each frame's
window has been heard, re-estimates the tempo over a trailing window at a fixed interval, smooths
it with a median over the last 5 estimates (the paper's frequency queue), fits the beat phase on
the trailing window, announces beats as their time comes, and answers the beat phase at any time
t from the latest estimate made with audio heard up to t (extrapolation: latency compensation).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from mw_lib.errors import AudioError, TempoError
from mw_lib.music.audio import as_mono
from mw_lib.music.envelope import FLUX_LAG, FPS, EnvelopeExtractor, power_to_db, tracking_envelope
from mw_lib.music.features import BEAT_PHASE
from mw_lib.music.tempo import estimate_tempo

# Trailing window (s) over which the tempo and the phase are estimated.
WINDOW_S = 8.0
# Time between two estimates (s).
UPDATE_EVERY_S = 0.25
# Length of the median filter over tempo estimates (the paper's queue of 5).
MEDIAN_OF = 5
# Audio (s) needed before the first estimate.
WARMUP_S = 3.0
# Recency (s) of the weights in the phase fit: older beats count less.
PHASE_MEMORY_S = 3.0
# A predicted beat is announced only if it is at least this fraction of a period after the last.
MIN_SPACING = 0.6


@dataclass(frozen=True)
class Estimate:
    """One tempo/phase estimate, made with audio heard up to `heard_s`."""

    heard_s: float
    tempo_bpm: float
    beat_ref_s: float  # a beat time (absolute seconds)

    @property
    def period_s(self) -> float:
        return 60.0 / self.tempo_bpm


class OnlineBeatTracker:
    """Causal beat tracker; feed it blocks with `push(block, t_start)` in time order."""

    def __init__(self, sr: int, window_s: float = WINDOW_S, update_every_s: float = UPDATE_EVERY_S,
                 median_of: int = MEDIAN_OF, warmup_s: float = WARMUP_S):
        if not sr or sr <= 0:
            raise AudioError(f"sample rate must be positive, got {sr}")
        self.sr = int(sr)
        self.window_s, self.update_every_s, self.warmup_s = window_s, update_every_s, warmup_s
        self._ex = EnvelopeExtractor(self.sr)
        self._origin = None          # absolute time (s) of sample 0
        self._samples = np.zeros(0, np.float32)
        self._buf_start = 0          # absolute sample index of self._samples[0]
        self._n_heard = 0            # samples heard so far
        self._next_frame = 0
        self._mel_tail = np.full((FLUX_LAG, self._ex.mel.shape[0]), np.nan, np.float32)
        self._env = deque(maxlen=int(window_s * FPS) + 1)
        self._tempos = deque(maxlen=median_of)
        self._next_update_s = warmup_s
        self.estimates: list[Estimate] = []
        self.announced_beats: list[float] = []
        self.block_costs_s: list[float] = []

    # -- state -----------------------------------------------------------------------------
    @property
    def heard_s(self) -> float:
        """Absolute time up to which audio has been heard."""
        return (self._origin or 0.0) + self._n_heard / self.sr

    @property
    def tempo_bpm(self) -> float | None:
        """Median of the last estimates, or None before the warm-up is over."""
        return self.estimates[-1].tempo_bpm if self.estimates else None

    @property
    def ready(self) -> bool:
        return bool(self.estimates)

    # -- input -----------------------------------------------------------------------------
    def push(self, block, t_start: float) -> list[float]:
        """Adds a block of audio starting at absolute time t_start; returns beats announced now."""
        tic = time.perf_counter()
        block = as_mono(block, self.sr)
        if not np.isfinite(block).all():
            raise AudioError(f"audio block at t = {t_start:.3f} s has non-finite samples (NaN or inf)")
        if not np.isfinite(t_start):
            raise AudioError(f"block start time must be finite, got {t_start}")
        if self._origin is None:
            self._origin = float(t_start)
        start = int(round((t_start - self._origin) * self.sr))
        if start > self._n_heard:  # a gap: silence
            block = np.concatenate([np.zeros(start - self._n_heard, np.float32), block])
        elif start < self._n_heard:  # overlap: keep only what is new
            block = block[self._n_heard - start:]
        self._samples = np.concatenate([self._samples, block])
        self._n_heard += block.size
        self._compute_frames()
        new_beats = []
        while self.heard_s - self._origin >= self._next_update_s:
            self._update()
            self._next_update_s += self.update_every_s
        if self.estimates:
            new_beats = self._announce()
        self.block_costs_s.append(time.perf_counter() - tic)
        return new_beats

    def _compute_frames(self):
        ex = self._ex
        # Frame k needs samples up to centre(k) - half + n_win (exclusive).
        last = int(np.floor((self._n_heard - ex.n_win + ex.half) * FPS / self.sr))
        if last < self._next_frame:
            return
        ks = np.arange(self._next_frame, last + 1)
        starts = ex.centre_sample(ks) - ex.half
        idx = starts[:, None] + np.arange(ex.n_win)[None, :]
        frames = np.zeros(idx.shape, np.float32)
        local = idx - self._buf_start
        ok = local >= 0  # before sample 0 is zero padding
        frames[ok] = self._samples[local[ok]]
        self._on_mel_power(ex.mel_power(frames))
        self._next_frame = last + 1
        # Drop samples no later frame will need.
        keep_from = int(ex.centre_sample(self._next_frame)) - ex.half
        if keep_from > self._buf_start:
            self._samples = self._samples[keep_from - self._buf_start:]
            self._buf_start = keep_from

    def _on_mel_power(self, mel_power: np.ndarray) -> None:
        """Consumes the mel power of newly heard frames (n, N_MELS): here, the onset envelope."""
        mel = np.concatenate([self._mel_tail, power_to_db(mel_power, self._ex.n_win)])
        diff = mel[FLUX_LAG:] - mel[:-FLUX_LAG]
        env = np.where(np.isnan(diff), 0.0, np.maximum(diff, 0.0)).mean(axis=1)
        self._env.extend(env.tolist())
        self._mel_tail = mel[-FLUX_LAG:]

    # -- estimation ------------------------------------------------------------------------
    def _update(self):
        env = np.asarray(self._env, np.float64)
        if env.size < 2 * FPS:
            return
        x = tracking_envelope(env, causal=True)
        try:
            raw = estimate_tempo(x)["tempo_bpm"]
        except TempoError:
            return
        self._tempos.append(raw)
        tempo = float(np.median(self._tempos))
        # Time of the envelope's last frame (absolute).
        t_end = self._origin + (self._next_frame - 1) / FPS
        beat_ref = t_end - self._fit_lag(x, 60.0 / tempo)
        self.estimates.append(Estimate(self.heard_s, tempo, beat_ref))

    @staticmethod
    def _fit_lag(x: np.ndarray, period_s: float) -> float:
        """Time (s) from the window's end back to its most recent beat, by a weighted comb."""
        period = period_s * FPS
        n_beats = int(x.size // period)
        frames = np.arange(x.size)
        lags = np.arange(0.0, period, 0.5)
        k = np.arange(n_beats)
        weights = np.exp(-k * period_s / PHASE_MEMORY_S)
        pos = x.size - 1 - lags[:, None] - k[None, :] * period
        score = (np.interp(pos, frames, x, left=0.0) * weights).sum(axis=1)
        return float(lags[int(np.argmax(score))]) / FPS

    def _announce(self) -> list[float]:
        est = self.estimates[-1]
        period = est.period_s
        now = self.heard_s
        n = np.floor((now - est.beat_ref_s) / period)
        beat = est.beat_ref_s + n * period  # latest predicted beat at or before now
        last = self.announced_beats[-1] if self.announced_beats else -np.inf
        out = []
        if beat > last + MIN_SPACING * period and beat >= est.heard_s - self.update_every_s - 0.05:
            out.append(float(beat))
        self.announced_beats.extend(out)
        return out

    # -- queries ---------------------------------------------------------------------------
    def estimate_at(self, t: float) -> Estimate:
        """The latest estimate made with audio heard up to time t."""
        heard = [e.heard_s for e in self.estimates]
        i = int(np.searchsorted(heard, t + 1e-9, side="right")) - 1
        if i < 0:
            raise TempoError(f"no tempo yet at t = {t:.3f} s: the tracker needs {self.warmup_s:.1f} s "
                             "of audio before its first estimate")
        return self.estimates[i]

    def phase_at(self, t: float) -> float:
        """Music phase theta at time t (3 pi / 2 on beats), from audio heard up to t only."""
        est = self.estimate_at(t)
        return float(np.mod(BEAT_PHASE + 2 * np.pi * (t - est.beat_ref_s) / est.period_s, 2 * np.pi))

    def tempo_at(self, t: float) -> float:
        """Smoothed tempo (BPM) known at time t."""
        return self.estimate_at(t).tempo_bpm


def track_online(audio, sr, block_s: float = 0.02, tracker_class=None, **kwargs) -> OnlineBeatTracker:
    """Feeds a whole signal to a new tracker (`tracker_class`, default OnlineBeatTracker) in
    blocks of block_s seconds; returns the tracker."""
    tracker = (tracker_class or OnlineBeatTracker)(sr, **kwargs)
    n = max(1, int(round(block_s * sr)))
    for start in range(0, len(audio), n):
        tracker.push(audio[start:start + n], start / sr)
    return tracker
