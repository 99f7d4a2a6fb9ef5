"""Training segments for the high-level modulator: tracks concatenated, N random 10-s segments
drawn, their 100 Hz features computed once and cached on disk (npz). The paper drew 50,000."""

from __future__ import annotations

import hashlib
import json

import numpy as np

from mw_lib import DATA_DIR
from mw_lib.music.envelope import FPS, onset_envelope
from mw_lib.music.features import MusicFeatures, analyze

CACHE_DIR = DATA_DIR / "cache" / "segments"
SEGMENT_S = 10.0


def concatenated_features(tracks) -> MusicFeatures:
    """Features of tracks played one after another; tracks: [(id, audio, sr, beat_times or None)].

    Known beats (stand-ins, real-music set) are used as they are; unknown ones (AIST++) tracked.
    """
    envs, beats, offset = [], [], 0.0
    for _, audio, sr, truth in tracks:
        env = onset_envelope(audio, sr)
        b = np.asarray(truth) if truth is not None else analyze(audio, sr).beat_times
        envs.append(env)
        beats.append(b + offset)
        offset += env.size / FPS
    return MusicFeatures.from_beats(np.concatenate(envs), np.concatenate(beats))


class SegmentSampler:
    """N random segments of SEGMENT_S seconds of the concatenated tracks, cached as one npz.

    `sampler[i]` is a dict of per-frame arrays (100 fps): theta, beat_train_smoothed,
    tempo_bpm, envelope, and beat_times (s, from the segment start).
    """

    def __init__(self, tracks, n: int, seed: int = 0, seconds: float = SEGMENT_S, cache: bool = True):
        ids = [t[0] for t in tracks]
        key = hashlib.sha1(json.dumps([ids, n, seed, seconds]).encode()).hexdigest()[:12]
        self.path = CACHE_DIR / f"segments_{key}.npz"
        self.seconds, self.n = seconds, n
        if cache and self.path.exists():
            data = np.load(self.path)
            self._arrays = {k: data[k] for k in data.files}
        else:
            feats = concatenated_features(tracks)
            length = int(round(seconds * FPS))
            rng = np.random.default_rng(seed)
            starts = rng.integers(0, feats.times.size - length, size=n)
            self._arrays = {"starts": starts, "theta": feats.phase.astype(np.float32),
                            "beat_train_smoothed": feats.beat_train_smoothed.astype(np.float32),
                            "tempo_bpm": feats.tempo_curve_bpm.astype(np.float32),
                            "envelope": feats.envelope.astype(np.float32),
                            "beat_times": feats.beat_times}
            if cache:
                CACHE_DIR.mkdir(parents=True, exist_ok=True)
                np.savez_compressed(self.path, **self._arrays)
        self.length = int(round(seconds * FPS))

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        s = int(self._arrays["starts"][i])
        sl = slice(s, s + self.length)
        t0, t1 = s / FPS, (s + self.length) / FPS
        bt = self._arrays["beat_times"]
        return {"theta": self._arrays["theta"][sl], "beat_train_smoothed": self._arrays["beat_train_smoothed"][sl],
                "tempo_bpm": self._arrays["tempo_bpm"][sl], "envelope": self._arrays["envelope"][sl],
                "beat_times": bt[(bt >= t0) & (bt < t1)] - t0, "start_s": t0}

    def batch(self, idx) -> dict:
        """Stacked per-frame arrays of several segments, shape (len(idx), frames)."""
        items = [self[i] for i in idx]
        return {k: np.stack([it[k] for it in items]) for k in ("theta", "beat_train_smoothed",
                                                                "tempo_bpm", "envelope")}


def sample_segments(n: int, seed: int = 0, tracks=None, seconds: float = SEGMENT_S) -> SegmentSampler:
    """Segments of the AIST++ library (user folder) or, by default, its stand-ins."""
    if tracks is None:
        from mw_lib.music.standins import aist_ids, music_track

        tracks = []
        for aist_id in aist_ids():
            audio, sr, beats, _ = music_track(aist_id)
            tracks.append((aist_id, audio, sr, beats))
    return SegmentSampler(tracks, n, seed=seed, seconds=seconds)
