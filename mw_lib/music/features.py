"""The music features at 100 fps (envelope, beats, smoothed beat train, phase, tempo) and the
offline analysis that computes them from an audio file or array."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mw_lib.errors import TempoError
from mw_lib.music.audio import get_audio
from mw_lib.music.envelope import FPS, onset_envelope
from mw_lib.music.tracker import track_beats

# Music phase at a beat (docs/conventions.md, phase).
from mw_lib.conventions import BEAT_PHASE  # noqa: E402
# Standard deviation (s) of the Gaussian that smooths the beat train.
BEAT_SMOOTH_SIGMA_S = 0.05


def beat_phase(beat_times, times) -> np.ndarray:
    """Music phase theta at `times`: 3 pi / 2 at each beat, linear between, wrapped to [0, 2 pi).

    Before the first and after the last beat the nearest inter-beat interval is extrapolated.
    """
    beats = np.asarray(beat_times, np.float64)
    times = np.asarray(times, np.float64)
    if beats.ndim != 1 or beats.size < 2:
        raise TempoError(f"a beat phase needs at least 2 beats, got {beats.size}")
    if np.any(np.diff(beats) <= 0):
        raise TempoError("beat times must be strictly increasing")
    i = np.clip(np.searchsorted(beats, times, side="right") - 1, 0, beats.size - 2)
    frac = (times - beats[i]) / (beats[i + 1] - beats[i])
    return np.mod(BEAT_PHASE + 2.0 * np.pi * frac, 2.0 * np.pi)


def smoothed_beat_train(beat_times, n_frames: int, sigma_s: float = BEAT_SMOOTH_SIGMA_S) -> np.ndarray:
    """Unit impulses at the beats' nearest frames convolved (1-D) with a Gaussian of peak 1."""
    train = np.zeros(n_frames)
    idx = np.round(np.asarray(beat_times) * FPS).astype(int)
    idx = idx[(idx >= 0) & (idx < n_frames)]
    np.add.at(train, idx, 1.0)
    sigma = sigma_s * FPS
    half = int(np.ceil(4 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    return np.convolve(train, kernel, mode="same")


def tempo_curve(beat_times, times) -> np.ndarray:
    """Local tempo (BPM) at `times` from the inter-beat interval around each time."""
    beats = np.asarray(beat_times, np.float64)
    ibi = np.diff(beats)
    mids = 0.5 * (beats[1:] + beats[:-1])
    return 60.0 / np.interp(times, mids, ibi)


@dataclass
class MusicFeatures:
    """Features at FPS frames per second; frame k is at times[k] = k / FPS seconds."""

    times: np.ndarray
    envelope: np.ndarray
    beat_times: np.ndarray
    beat_train_smoothed: np.ndarray
    phase: np.ndarray
    tempo_bpm: float
    tempo_curve_bpm: np.ndarray
    steady: bool = True
    meta: dict = field(default_factory=dict)

    @property
    def theta(self) -> np.ndarray:
        """Alias of `phase` (the paper's theta)."""
        return self.phase

    @classmethod
    def from_beats(cls, envelope, beat_times, **meta) -> "MusicFeatures":
        """Features from an envelope and known beats (ground truth or tracked)."""
        envelope = np.asarray(envelope, np.float32)
        beats = np.asarray(beat_times, np.float64)
        times = np.arange(envelope.size) / FPS
        tempo = 60.0 / float(np.median(np.diff(beats)))
        steady = meta.pop("steady", True)
        return cls(times=times, envelope=envelope, beat_times=beats,
                   beat_train_smoothed=smoothed_beat_train(beats, envelope.size),
                   phase=beat_phase(beats, times), tempo_bpm=tempo,
                   tempo_curve_bpm=tempo_curve(beats, times), steady=steady, meta=meta)

    def to_frame(self):
        """A pandas DataFrame, one row per frame."""
        import pandas as pd

        is_beat = np.zeros(self.times.size, bool)
        idx = np.round(self.beat_times * FPS).astype(int)
        is_beat[idx[(idx >= 0) & (idx < is_beat.size)]] = True
        return pd.DataFrame({"time_s": self.times, "envelope": self.envelope,
                             "beat": is_beat, "beat_train_smoothed": self.beat_train_smoothed,
                             "theta": self.phase, "tempo_bpm": self.tempo_curve_bpm})

    def plot(self, ax=None, start_s: float = 0.0, seconds: float | None = None):
        """The paper's Fig. 2: envelope, beats (dash-dotted), smoothed beats and phase."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(9, 3.2))
        end_s = self.times[-1] if seconds is None else start_s + seconds
        sel = (self.times >= start_s) & (self.times <= end_s)
        t = self.times[sel]
        env = self.envelope[sel]
        ax.plot(t, env / max(env.max(), 1e-9), color="0.55", lw=0.9, label="envelope (intensity)")
        ax.plot(t, self.beat_train_smoothed[sel], color="tab:green", lw=1.6, label="smoothed beats")
        ax.plot(t, self.phase[sel] / (2 * np.pi), color="tab:blue", lw=1.2,
                label=r"phase $\theta / 2\pi$")
        for b in self.beat_times[(self.beat_times >= start_s) & (self.beat_times <= end_s)]:
            ax.axvline(b, color="tab:green", ls="-.", lw=0.9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("normalized value")
        ax.set_xlim(t[0], t[-1])
        ax.set_title(f"music features at {FPS} Hz, {self.tempo_bpm:.1f} BPM")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)  # off the peaks
        return ax


# Offline trackers `analyze` can use: the neural one (default) and the earlier envelope tracker.
TRACKERS = ("neural", "classic")
# The neural tracker reports no beat at all when the activation is both aperiodic at the decoded
# period and weak at the decoded beats (both below); white and brown noise meet both. Set when no
# validation example of its day met both; re-checked on today's four validation sets
# (tools/no_beat_gate.py, results/tables/beat_no_beat_gate.md): 2 of 400 meet both, with the v8
# and the v9 level chooser alike, and the tracker has both at a wrong tempo (F 0.18-0.32).
NO_BEAT_PERIODICITY = 0.1
NO_BEAT_CONFIDENCE = 0.3


def no_beat(periodicity, confidence):
    """Whether the neural tracker's result is refused as no beat: both below their thresholds
    (scalars, or arrays elementwise)."""
    return (np.asarray(periodicity) < NO_BEAT_PERIODICITY) & (np.asarray(confidence) < NO_BEAT_CONFIDENCE)
# Inter-beat-interval spread (std / mean) under which a tracked beat counts as steady.
STEADY_IBI_CV = 0.03


def analyze(audio_or_path, sr=None, prior: bool = True, octave: bool = True,
            grid: bool = True, tracker: str = "neural", for_dance: bool = False) -> MusicFeatures:
    """Offline analysis of a whole file or array (any sample rate, mono or multi-channel).

    tracker: 'neural' (the TCN + HMM of mw_lib.music.neural; `meta` holds its confidence and
    tempo candidates) or 'classic' (the envelope tracker of tracker.py, whose improvements
    prior / octave / grid can be switched off for the ablation table). for_dance (neural only):
    the metrical level `dance` steps to (`mw_lib.music.dance_level`) instead of the level chooser's.
    """
    if tracker not in TRACKERS:
        raise TempoError(f"unknown tracker {tracker!r}; one of {TRACKERS}")
    audio, sr = get_audio(audio_or_path, sr)
    env = onset_envelope(audio, sr)
    if tracker == "classic":
        result = track_beats(env, audio.size / sr, prior=prior, octave=octave, grid=grid)
        feats = MusicFeatures.from_beats(env, result["beat_times"], steady=result["steady"],
                                         sr=sr, octave_moves=result["octave_moves"], tracker=tracker)
        feats.tempo_bpm = result["tempo_bpm"]
        return feats
    from mw_lib.music.neural import track_offline

    result = track_offline(audio, sr, for_dance=for_dance)
    if no_beat(result.periodicity, result.confidence):
        raise TempoError(f"no periodic beat found in the audio (the beat network's activation has "
                         f"periodicity {result.periodicity:.2f} < {NO_BEAT_PERIODICITY} and confidence "
                         f"{result.confidence:.2f} < {NO_BEAT_CONFIDENCE})")
    ibi = np.diff(result.beat_times)
    steady = bool(np.std(ibi) / np.mean(ibi) < STEADY_IBI_CV)
    feats = MusicFeatures.from_beats(env, result.beat_times, steady=steady, sr=sr, tracker=tracker,
                                     confidence=result.confidence,
                                     low_confidence=result.low_confidence,
                                     tempo_candidates=result.tempo_candidates,
                                     periodicity=result.periodicity, metrical_levels=result.levels,
                                     segments_s=result.segments_s)
    # The neural tracker's tempo (docs/beat_tracking.md): the mean inter-beat interval within 5 %
    # of the median, not the median alone (frame-quantized intervals average out).
    feats.tempo_bpm = result.tempo_bpm
    return feats
