"""The online tracker's metrical level from the offline tracker on the audio heard so far (v19).

Why (validation data, `results/tables/beat_online_diagnosis.md`): held at the true tempo, the
forward filter over the causal activation reaches F 0.83 on two validation sets, against the
shipped online tracker's 0.75; the online level check, a chooser over 8-s grids of the causal
activation, recovers little of that (+0.02, v11), while offline the centred network, the Viterbi
decode and its chooser over the whole file take the level right far more often. So every
`every_s` the offline tracker (centred ensemble, Viterbi, its level chooser) decodes the last
`history_s` of audio heard; its decision is applied `latency_s` later (the decode runs beside the
audio thread; up to about 2 s for 24 s of audio on one core of this machine). Until the first
decision applies, the online level check works as shipped. A decision only corrects the
metrical level: when the offline tempo is r x the filter's for a level ratio r != 1 of
`meter.RATIOS` (within `band`), the filter's belief is moved onto the offline beat grid, as the
online level check moves it; in every case the level is then held (tempi more than a quarter
octave away are penalised) and re-centred each second on the current level's grid
(`neural.LevelCorrector`, whose own level moves are then off), so a tempo change is still followed
by the filter itself. Everything at frame t comes from audio heard before t.

This module is the emulation used to measure the idea on validation data (whole examples,
frame by frame); the streaming tracker does not use it.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mw_lib.music.beat_hmm import ForwardFilter, HMMConfig
from mw_lib.music.envelope import FPS
from mw_lib.music.neural import LevelCorrector

# A frame's 64-ms window is heard 32 ms after its centre (docs/beat_tracking.md, "Frames").
_HALF_WINDOW_S = 0.032


@dataclasses.dataclass(frozen=True)
class HeardLevelConfig:
    """When the offline tracker decodes the heard audio, and how its decision is read."""

    first_s: float = 6.0
    """audio heard (s) at the first decode"""
    every_s: float = 4.0
    """seconds between two decodes"""
    latency_s: float = 2.5
    """seconds from the end of the decoded audio to the frame its decision applies at (above the
    decode's time: 24 s of audio took at most about 2 s on one core of this machine)"""
    history_s: float = 24.0
    """the decoded audio: at most this many seconds before the decode"""
    band: float = 0.08
    """relative tolerance within which the offline tempo counts as r x the filter's"""
    phase_share: float | None = None
    """None (v19, shipped): a decision at the filter's own level (r = 1) only holds it. A share of
    the beat (v20, a candidate not yet measured): such a decision also moves the filter onto the
    offline beat grid when the two grids' phases differ by more than this share of the beat"""

    def __post_init__(self):
        if not (self.first_s >= 2.0 and self.every_s > 0 and self.latency_s >= 0
                and self.history_s >= self.first_s and 0 < self.band < 0.2
                and (self.phase_share is None or 0 < self.phase_share < 0.5)):
            raise ValueError(f"HeardLevelConfig needs first_s >= 2, every_s > 0, latency_s >= 0, "
                             f"history_s >= first_s, 0 < band < 0.2 and phase_share None or in (0, 0.5), "
                             f"got {self}")


def heard_frames(t_s: float) -> int:
    """Number of frames whose window has been heard by time t_s (s)."""
    return max(0, int(np.floor((t_s - _HALF_WINDOW_S) * FPS)) + 1)


def decide(features: np.ndarray, lo: int, apply_frame: int, model, hmm: HMMConfig, chooser) -> dict | None:
    """One decision of the offline tracker over the heard frames `features` (the frames lo, lo+1,
    ... of the stream): {'apply_frame', 'bpm' (the chosen level's tempo), 'last_beat_frame'
    (absolute), 'heard_frames'}, or None when it placed fewer than 3 beats."""
    from mw_lib.music.neural import offline_decode

    act2 = model.activations(features)
    beats, levels = offline_decode(act2, features, hmm, chooser)
    if beats.size < 3:
        return None
    chosen = [x for x in levels if x["chosen"]]
    bpm = chosen[0]["bpm"] if chosen else 60.0 / float(np.median(np.diff(beats)))
    return {"apply_frame": int(apply_frame), "bpm": float(bpm),
            "last_beat_frame": lo + int(round((beats[-1] - hmm.beat_offset_s) * FPS)),
            "heard_frames": lo + features.shape[0]}


def decode_points(cfg: HeardLevelConfig):
    """(heard frames, first frame decoded, frame the decision applies at) of every decode, in order
    (an endless generator)."""
    t = cfg.first_s
    while True:
        hi = heard_frames(t)
        yield hi, max(0, hi - int(round(cfg.history_s * FPS))), int(round((t + cfg.latency_s) * FPS))
        t += cfg.every_s


def offline_decisions(features: np.ndarray, model, hmm: HMMConfig, chooser,
                      cfg: HeardLevelConfig = HeardLevelConfig()) -> list[dict]:
    """The offline tracker's decisions (`decide`) over an example's network input features
    (T, N_MELS) whose frame of application lies inside it, each from the features of the frames
    heard by its decode time only (causal)."""
    n = features.shape[0]
    out = []
    for hi, lo, apply in decode_points(cfg):
        if apply >= n:
            break
        d = decide(features[lo:min(hi, n)], lo, apply, model, hmm, chooser)
        if d is not None:
            out.append(d)
    return out


def apply_decision(filt: ForwardFilter, level: "RecentreOnly", d: dict, t: int,
                   band: float = HeardLevelConfig.band, phase_share: float | None = None) -> float | None:
    """Applies one decision at frame t: turns the online chooser's own moves off, moves the filter
    onto the offline grid when the offline tempo is another level of the filter's (returns that
    ratio; None when nothing moved) or, with `phase_share` (v20), when it is the filter's own level
    and the grids' phases differ by more than that share of the filter's beat (returns 1.0), then
    holds the filter's level."""
    sp = level.space
    level.allow_moves = False
    s = filt.map_state()
    tau = int(sp.state_interval[s])
    bpm0 = 60.0 * FPS / tau
    r = level_ratio(d["bpm"], bpm0, band)
    since = t - d["last_beat_frame"]  # frames from the offline grid's last beat to now
    moved = None
    if r is not None and r != 1.0 and level.move_onto_grid(filt, 60.0 * FPS / d["bpm"], since):
        moved = r
    elif r == 1.0 and phase_share is not None:
        off = (int(sp.state_position[s]) - int(round(since))) % tau
        if min(off, tau - off) > phase_share * tau and level.move_onto_grid(filt, float(tau), since):
            moved = 1.0
    level._hold(60.0 * FPS / sp.state_interval[filt.map_state()])
    return moved


def level_ratio(bpm_offline: float, bpm_filter: float, band: float) -> float | None:
    """The level ratio r of `meter.RATIOS` with bpm_offline within `band` of r x bpm_filter (the
    closest), or None when none is."""
    from mw_lib.music.meter import RATIOS

    q = bpm_offline / bpm_filter
    err = [abs(np.log(q / r)) for r in RATIOS]
    i = int(np.argmin(err))
    return float(RATIOS[i]) if err[i] <= np.log1p(band) else None


def filter_track_heard(act: np.ndarray, cfg: HMMConfig, chooser, downbeat: np.ndarray,
                       features: np.ndarray, decisions: list[dict],
                       band: float = HeardLevelConfig.band, phase_share: float | None = None) -> dict:
    """`neural.filter_track` with the level from `decisions` (`offline_decisions`): until the first
    decision applies, the online level check as shipped; from then on the online chooser only
    re-centres the held level (its own moves are off), and each decision moves the filter when
    the offline tempo is another level of the filter's, then holds that level. Returns the
    announced beats (s) and the moves the decisions made [(frame, ratio)]."""
    from mw_lib.music.neural import filter_track

    out = filter_track(act, cfg, chooser, downbeat, features, decisions=decisions, band=band,
                       phase_share=phase_share)
    return {"beats": out["beats"], "moves": out["moves"]}


class RecentreOnly(LevelCorrector):
    """A `neural.LevelCorrector` that, once `allow_moves` is False, only re-centres a held level
    (no moves of its own)."""

    allow_moves = True

    def _pick(self, cands, bpm0):
        if self.allow_moves:
            return super()._pick(cands, bpm0)
        return None, next((c for c in cands if c["ratio"] == 1.0), None)


class HeardLevelStream:
    """v19 in a stream (`neural.OnlineNeuralTracker(heard=...)`): `push` each frame's network input
    features with the tracker's filter and its `RecentreOnly` level check; a decode starts as soon
    as its audio has been heard, in a worker thread (`asynchronous`) or at its frame of
    application, and its decision is applied at that frame, waiting for the worker if it is late
    (one worker thread per process, shared by its streams).
    The beats are therefore those of `filter_track_heard`, whatever the worker's speed."""

    def __init__(self, cfg: HeardLevelConfig = HeardLevelConfig(), model=None, hmm=None, chooser="shipped",
                 asynchronous: bool = True):
        from mw_lib.music.neural import hmm_config, load_meter, load_model

        self.cfg = cfg
        self.model = model or load_model("offline")
        self.hmm = hmm or hmm_config("offline")
        self.chooser = load_meter("offline") if isinstance(chooser, str) else chooser
        self._points = decode_points(cfg)
        self._next = next(self._points)
        self._feats: list[np.ndarray] = []
        self._base = 0        # stream frame of self._feats[0]
        self._pending = []    # (apply frame, future or decision)
        self._pool = _worker() if asynchronous else None
        self.decisions: list[dict] = []  # every decision applied
        self.moves: list[tuple[int, float]] = []
        self.wait_s = 0.0  # wall time spent waiting for late decodes (fed faster than real time, most)

    def push(self, features: np.ndarray, filt: ForwardFilter, level: "RecentreOnly") -> bool:
        """Records one frame (after the filter's and the level check's step); True when a decision
        moved the filter."""
        self._feats.append(np.asarray(features, np.float32))
        t = self._base + len(self._feats) - 1  # this frame's index in the stream
        hi, lo, apply = self._next
        if t + 1 >= hi:
            chunk = np.stack(self._feats[lo - self._base:hi - self._base])
            job = (chunk, lo, apply, self.model, self.hmm, self.chooser)
            self._pending.append((apply, self._pool.submit(decide, *job) if self._pool else job))
            self._next = next(self._points)
            keep = self._base + len(self._feats) - int(round(self.cfg.history_s * FPS)) - 1
            if keep > self._base:  # only the last history_s of frames is ever decoded again
                del self._feats[:keep - self._base]
                self._base = keep
        moved = False
        while self._pending and self._pending[0][0] <= t:
            _, job = self._pending.pop(0)
            tic = time.perf_counter()
            d = job.result() if hasattr(job, "result") else decide(*job)
            if hasattr(job, "result"):
                self.wait_s += time.perf_counter() - tic
            if d is None:
                continue
            self.decisions.append(d)
            r = apply_decision(filt, level, d, t, self.cfg.band, self.cfg.phase_share)
            if r is not None:
                moved = True
                self.moves.append((t, r))
        return moved

    def close(self) -> None:
        """Drops the decodes not yet applied (the shared worker thread stays)."""
        for _, job in self._pending:
            if hasattr(job, "cancel"):
                job.cancel()
        self._pending = []


_WORKER = None


def _worker():
    """The one worker thread of every stream in this process (created on first use): streams in
    one process queue their decodes, each awaiting only its own."""
    global _WORKER
    if _WORKER is None:
        from concurrent.futures import ThreadPoolExecutor

        _WORKER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="heard-level")
    return _WORKER
