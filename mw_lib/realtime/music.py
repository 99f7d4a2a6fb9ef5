"""The music side of the real-time controller: the online beat tracker behind a stream watchdog,
with latency compensation and the tempo fold.

`MusicFollower` feeds the timestamped blocks to the online tracker: by default the shipped one,
`mw_lib.music.neural.online_tracker` (what its record names: the causal TCN with the filter on the
frame just heard, `OnlineNeuralTracker`, its metrical level from the offline tracker on the audio
heard so far, decoded in a worker thread, v19 `mw_lib.music.heard_level`), 'ours-causal' (the
causal tracker with the online level check alone, whatever the record says),
'ours-lookback' (`neural.lookback_tracker`: the centred TCN over the heard past, the HMM forward
filter 0.3 s behind; not shipped, it failed the regression gates), or the classic
`mw_lib.music.OnlineBeatTracker` (tempo re-estimated every 0.25 s); either
way the tempo is median-filtered over the last `median_of` = 5 estimates (the paper's frequency
queue) and answers, just before each high-level inference, the music phase for
the current time: `query(now)` asks for `now + latency_s` when `compensate` is on (the tracker's
time axis runs `latency_s` behind the music, see `mw_lib.realtime.audio`), else for `now`.

The phase it returns is the *step* phase of the folded tempo: with fold k (a power of two,
`tempo_to_step_freq`), theta = 3 pi / 2 + 2 pi k (beats since a reference beat), so that the RF
foot steps k times per beat; for k < 1 the reference is a fixed beat (beats are counted from the
first estimate) so that every 1/k-th beat is kept through re-estimates.

What happens when the music goes away (the documented behaviour, states in `STATES`):

- 'waiting': no tempo yet (the tracker needs `WARMUP_S` of audio, or the stream is silent or
  stalled from the start): the robot stands (v_x = 0, the oscillators' stand mode).
- 'ok': music heard and a tempo known: the robot walks to it.
- 'hold': no block for `underrun_s` (an underrun) or blocks quieter than `silence_rms` for
  `silence_s` (silence): the robot keeps walking at the last tempo, the phase extrapolated from the
  last estimate made with music, for `hold_s`; a warning is logged and an event recorded.
- 'lost': still no music after `hold_s`: the robot stands. It walks again ('ok') once music
  is back and the tracker has an estimate made with audio heard since its return.

Every transition is a `MusicEvent` (time, kind, message), logged on the `mw_lib.realtime` logger
(warnings for 'underrun', 'silence' and 'stand').
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from mw_lib.errors import TempoError
from mw_lib.music.features import BEAT_PHASE
from mw_lib.music.online import MEDIAN_OF, OnlineBeatTracker
from mw_lib.music.tempo import tempo_to_step_freq

LOG = logging.getLogger("mw_lib.realtime")

# Seconds without a new block after which the stream counts as underrun.
UNDERRUN_S = 0.2
# Block RMS (full scale 1) below which a block counts as silent (-60 dBFS), and the seconds of
# silent blocks after which the stream counts as silent.
SILENCE_RMS = 1e-3
SILENCE_S = 1.0
# Seconds the robot keeps walking at the last tempo once the music is lost, before it stands.
HOLD_S = 2.0
STATES = ("waiting", "ok", "hold", "lost")
WALKING_STATES = ("ok", "hold")


@dataclasses.dataclass(frozen=True)
class MusicEvent:
    """A change of the music state, with the message that was logged."""

    t_s: float
    """controller-clock time (s)"""
    kind: str
    """'walk', 'underrun', 'silence', 'resumed', 'stand'"""
    state: str
    """the state entered (one of STATES)"""
    message: str
    """what happened and what the robot does"""


@dataclasses.dataclass(frozen=True)
class MusicQuery:
    """What the high level observes of the music at one inference."""

    t_s: float
    """the time the phase is for (s): now, plus the latency when compensating"""
    tempo_bpm: float
    """median-filtered tempo of the estimate used"""
    fold: float
    """tempo fold (power of two) into the trained stepping range"""
    step_freq_hz: float
    """f_m = fold * tempo / 60 (Hz)"""
    theta: float
    """step phase (rad), 3 pi / 2 on every (folded) beat"""
    estimate_heard_s: float
    """tracker time up to which the estimate had heard audio"""


class MusicFollower:
    """The online tracker with latency compensation, tempo fold and the stream watchdog."""

    def __init__(self, sr: int, latency_s: float = 0.0, compensate: bool = True,
                 median_of: int = MEDIAN_OF, underrun_s: float = UNDERRUN_S,
                 silence_s: float = SILENCE_S, silence_rms: float = SILENCE_RMS,
                 hold_s: float = HOLD_S, block_s: float = 0.02, tracker: str = "ours",
                 piece_s: float | None = None, **tracker_kwargs):
        if tracker in ("ours", "ours-causal", "ours-lookback"):
            from mw_lib.music.neural import OnlineNeuralTracker, lookback_tracker, online_tracker

            tracker_kwargs.pop("window_s", None)  # the neural trackers have no trailing window
            make = {"ours": online_tracker, "ours-causal": OnlineNeuralTracker,
                    "ours-lookback": lookback_tracker}[tracker]
            self.tracker = make(sr, median_of=median_of, **tracker_kwargs)
        elif tracker == "classic":
            self.tracker = OnlineBeatTracker(sr, median_of=median_of, **tracker_kwargs)
        else:
            raise TempoError(f"unknown online tracker {tracker!r}: 'ours', 'ours-causal', "
                             "'ours-lookback' or 'classic'")
        if piece_s is not None and not (np.isfinite(piece_s) and piece_s > 0):
            raise TempoError(f"piece_s must be a positive number of seconds or None, got {piece_s}")
        self.sr = int(sr)
        self.piece_s = piece_s
        # Arrived audio not yet pushed into the tracker: [(samples, t_start_s), ...] (piece_s).
        self._pending: list[tuple[np.ndarray, float]] = []
        self.latency_s = float(latency_s)
        self.compensate = bool(compensate)
        self.underrun_s, self.silence_s, self.silence_rms = underrun_s, silence_s, silence_rms
        self.hold_s = hold_s
        self.state = "waiting"
        self.events: list[MusicEvent] = []
        self.block_costs_s: list[float] = []
        # The first block is due at one block length plus the latency.
        self._last_arrival = block_s + self.latency_s
        self._last_loud_arrival = None
        self._last_loud_end_stamp = None
        self._lost_at = None
        self._lost_kind = None
        self._frozen = None
        self._return_stamp = None
        self._reported = set()
        self._heard = []       # heard_s of each tracker estimate (searchable)
        self._beat_counts = []  # beats from the first estimate's reference to each estimate's

    # -- input -----------------------------------------------------------------------------
    def ingest(self, blocks, now: float) -> None:
        """Takes the blocks that arrived by `now` (possibly none) and pushes audio into the
        tracker (the cost of each push is kept in `block_costs_s`).

        With `piece_s` None every block is pushed whole as it arrives. With `piece_s` set (the
        real-time loop uses its tick, 10 ms), each block is cut into pieces of that length and
        each call pushes one piece, more only to work off a backlog (at most one piece stays
        pending): a 20-ms block's two frames are then computed in the two ticks the block spans
        instead of both in the tick it arrives in, which halves the tracker's worst per-tick
        cost. The second piece's frame reaches the tracker one tick later; the estimates carry
        the time of the frames they were made from, so the phase asked for is unchanged.
        """
        for block in blocks:
            self._queue(block)
            self._last_arrival = now
            if block.rms >= self.silence_rms:
                self._last_loud_arrival = now
                self._last_loud_end_stamp = block.t_start_s + block.duration_s
                if self.state in ("hold", "lost") and self._return_stamp is None:
                    self._return_stamp = block.t_start_s
            elif self.state in ("hold", "lost") and self._lost_kind == "underrun" \
                    and self._return_stamp is None:
                self._return_stamp = block.t_start_s
        n_push = len(self._pending) if self.piece_s is None else max(1, len(self._pending) - 1)
        for samples, t_start in self._pending[:n_push]:
            n_before = len(self.tracker.block_costs_s)
            self.tracker.push(samples, t_start)
            self.block_costs_s.extend(self.tracker.block_costs_s[n_before:])
        del self._pending[:n_push]
        self._sync_estimates()

    def _queue(self, block) -> None:
        """Appends a block's audio to the pending pieces (whole, or cut into `piece_s`)."""
        samples = np.asarray(block.samples)
        if self.piece_s is None:
            self._pending.append((samples, block.t_start_s))
            return
        # As many pieces as piece_s goes into the block (a 441-sample block at 22,050 Hz is two
        # pieces of 220 and 221 samples, not three), cut at whole samples.
        n = samples.shape[0]
        k = max(1, int(round(n / (self.piece_s * self.sr))))
        cuts = np.round(np.linspace(0, n, k + 1)).astype(int)
        for a, b in zip(cuts[:-1], cuts[1:]):
            self._pending.append((samples[a:b], block.t_start_s + a / self.sr))

    @property
    def pending_s(self) -> float:
        """Seconds of arrived audio not yet pushed into the tracker."""
        return sum(p[0].shape[0] for p in self._pending) / self.sr

    def _sync_estimates(self) -> None:
        est = self.tracker.estimates
        for i in range(len(self._heard), len(est)):
            self._heard.append(est[i].heard_s)
            if i == 0:
                self._beat_counts.append(0)
            else:
                step = (est[i].beat_ref_s - est[i - 1].beat_ref_s) / est[i].period_s
                self._beat_counts.append(self._beat_counts[-1] + int(round(step)))

    # -- watchdog --------------------------------------------------------------------------
    def underrun(self, now: float) -> bool:
        """True when no block has arrived for more than `underrun_s`."""
        return now - self._last_arrival > self.underrun_s

    def silent(self, now: float) -> bool:
        """True when no block louder than `silence_rms` has arrived for more than `silence_s`."""
        since = self._last_loud_arrival if self._last_loud_arrival is not None else 0.0
        return now - since > self.silence_s

    @property
    def walking(self) -> bool:
        """True in the states in which the robot walks ('ok', 'hold')."""
        return self.state in WALKING_STATES

    def _event(self, now, kind, state, message, level=logging.INFO):
        self.state = state
        self.events.append(MusicEvent(float(now), kind, state, message))
        LOG.log(level, "t = %.2f s: %s", now, message)

    def update(self, now: float) -> str:
        """Advances the state machine to time `now`; returns the state."""
        underrun, silent = self.underrun(now), self.silent(now)
        ok = not (underrun or silent)
        tr = self.tracker
        if self.state == "waiting":
            if tr.ready and ok:
                self._event(now, "walk", "ok", f"tempo {tr.tempo_bpm:.1f} BPM after "
                            f"{tr.heard_s - self.latency_s:.2f} s of music: walking")
            elif silent and "silence" not in self._reported:
                self._reported.add("silence")
                self._event(now, "silence", "waiting",
                            f"the audio stream is silent (no block louder than RMS "
                            f"{self.silence_rms:g} for {self.silence_s:g} s): no tempo, the robot "
                            "stands until music is heard", logging.WARNING)
            elif underrun and "underrun" not in self._reported:
                self._reported.add("underrun")
                self._event(now, "underrun", "waiting",
                            f"audio underrun: no block for {now - self._last_arrival:.2f} s before "
                            "any tempo was found: the robot stands until music arrives",
                            logging.WARNING)
        elif self.state == "ok":
            if not ok:
                kind = "underrun" if underrun else "silence"
                self._lost_at, self._lost_kind, self._return_stamp = now, kind, None
                # Walk on with the last estimate made with music (before a silence began).
                cut = self._last_loud_end_stamp if kind == "silence" else tr.heard_s
                try:
                    self._frozen = self._estimate_index(cut if cut is not None else tr.heard_s)
                except TempoError:
                    self._frozen = len(self._heard) - 1
                what = (f"audio underrun: no block for {now - self._last_arrival:.2f} s"
                        if kind == "underrun" else
                        f"silence: no block louder than RMS {self.silence_rms:g} for "
                        f"{self.silence_s:g} s")
                tempo = tr.estimates[self._frozen].tempo_bpm
                self._event(now, kind, "hold", f"{what}; walking on at the last tempo "
                            f"{tempo:.1f} BPM for {self.hold_s:g} s, then standing",
                            logging.WARNING)
        elif self.state == "hold":
            if ok:
                self._frozen = None
                self._event(now, "resumed", "ok", f"music back after {now - self._lost_at:.2f} s "
                            "of hold: walking to the tracker again")
            elif now - self._lost_at >= self.hold_s - 1e-9:
                self._event(now, "stand", "lost", f"no music for {self.hold_s:g} s after the "
                            f"{self._lost_kind}: the robot stands (v_x = 0)", logging.WARNING)
        elif self.state == "lost":
            fresh = (self._return_stamp is not None and tr.ready
                     and tr.estimates[-1].heard_s > self._return_stamp)
            if ok and fresh:
                self._frozen = None
                self._event(now, "walk", "ok", f"music back, tempo {tr.tempo_bpm:.1f} BPM: "
                            "walking again")
        return self.state

    # -- queries ---------------------------------------------------------------------------
    def _estimate_index(self, t: float) -> int:
        i = int(np.searchsorted(self._heard, t + 1e-9, side="right")) - 1
        if i < 0:
            raise TempoError(f"no tempo yet at t = {t:.3f} s")
        return i

    def query_time(self, now: float) -> float:
        """The time the phase is asked for: now, plus the known latency when compensating."""
        return now + (self.latency_s if self.compensate else 0.0)

    def query(self, now: float) -> MusicQuery | None:
        """Returns the music as the high level observes it at `now`, or None when not walking."""
        if not self.walking or not self._heard:
            return None
        t = self.query_time(now)
        i = self._frozen if (self.state == "hold" and self._frozen is not None) \
            else self._estimate_index(t)
        return self.query_estimate(i, t)

    def query_estimate(self, i: int, t: float) -> MusicQuery:
        """Returns the step phase at time t extrapolated from the tracker's i-th estimate."""
        est = self.tracker.estimates[i]
        freq, fold = tempo_to_step_freq(est.tempo_bpm)
        beats = (t - est.beat_ref_s) / est.period_s
        if fold < 1:  # keep the same every-1/fold-th beat through re-estimates
            beats += self._beat_counts[i]
        theta = float(np.mod(BEAT_PHASE + 2 * np.pi * fold * beats, 2 * np.pi))
        return MusicQuery(float(t), float(est.tempo_bpm), float(fold), float(freq), theta,
                          float(est.heard_s))

    def summary(self) -> dict:
        """Returns the stream's state, its events and their messages (for the result dict)."""
        return {"state": self.state,
                "events": [dataclasses.asdict(e) for e in self.events],
                "messages": [e.message for e in self.events],
                "n_estimates": len(self._heard)}


def follow(audio, sr: int, seconds: float | None = None, latency_s: float = 0.0,
           compensate: bool = True, block_s: float = 0.02, dropouts=(), tick_s: float = 0.01,
           query_every: int = 5, **follower_kwargs):
    """Runs a `MusicFollower` alone (no robot) on a `FileStream` on the simulated clock, ticking
    every `tick_s` and querying every `query_every` ticks (20 Hz) like the controller.

    Returns (follower, [(now, MusicQuery), ...]) for the queries made while walking.
    """
    from mw_lib.realtime.audio import FileStream
    from mw_lib.realtime.clock import SimClock

    stream = FileStream(audio, sr, block_s=block_s, latency_s=latency_s, dropouts=dropouts)
    stream.start(SimClock())
    follower = MusicFollower(sr, latency_s=latency_s, compensate=compensate, block_s=block_s,
                             **follower_kwargs)
    seconds = stream.audio.size / stream.sr if seconds is None else seconds
    queries = []
    for k in range(int(round(seconds / tick_s))):
        now = k * tick_s
        follower.ingest(stream.poll(now), now)
        follower.update(now)
        if k % query_every == 0 and follower.walking:
            queries.append((now, follower.query(now)))
    return follower, queries
