"""One piece of music end to end, the `dance` command's pipeline: analysis of the audio (offline
beat tracking), tempo fold into [DANCE_FMIN_HZ, 4] Hz (`mw_lib.music.tempo`), the walk
(`mw_lib.evaluation.rhythm.walk_to_music`) and its rhythm metrics.

- `dance(audio)` -> `DanceResult` (`as_dict()`: the `dance` command's keys), optionally also
  scored against the music's true beats.
- `dance_against_truth(tracks)`: the same loop on recordings with known beats, one robot a track,
  scored against the truth (notebook 07's real-music evaluation), as a DataFrame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mw_lib.errors import MwError, TempoError
from mw_lib.evaluation.rhythm import (TRUTH_WARMUP_S, WARMUP_S, rhythm_metrics,
                                      score_against_truth, walk_to_music)
from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq
from mw_lib.policies.high_level import load_high_level
from mw_lib.policies.registry import low_level_for
from mw_lib.tasks import phase_modulation as pm

# A true beat counts as danced when an RF footfall is this close (s): the dance goal's bound.
COVER_TOL_S = 0.06


@dataclasses.dataclass
class DanceResult:
    """What `dance` found and did (see `as_dict` for the `dance` command's keys)."""

    tempo_bpm: float
    freq_hz: float
    fold: float
    metrics: dict
    music_beats: np.ndarray
    step_beats: np.ndarray
    traces: dict
    seconds: float
    reward: str
    tracker: str = "ours"
    confidence: float | None = None
    tempo_candidates: list | None = None
    low_confidence: bool = False
    truth_metrics: dict | None = None
    segments: list | None = None
    """a long file cut at its tempo changes (`sections`, v14b): [{'start_s', 'end_s', 'tempo_bpm',
    'freq_hz', 'fold'}], each segment folded by its own tempo (`bank.fold_by_segments`); then
    tempo_bpm, freq_hz and fold are those of the segment the dance spends most time in
    (`danced_segment`). None when the file is danced whole."""

    def as_dict(self) -> dict:
        m = self.metrics
        truth = None
        if self.truth_metrics is not None:
            truth = {k: v for k, v in self.truth_metrics.items() if k != "kinematic_beats"}
        return {"tracker": self.tracker, "confidence": self.confidence,
                "low_confidence": self.low_confidence, "tempo_candidates": self.tempo_candidates,
                "against_truth": truth, "tempo_bpm": self.tempo_bpm, "freq_hz": self.freq_hz, "fold": self.fold,
                "dt_max_s": m["dt_max_s"], "dt_mean_s": m["dt_mean_s"],
                "beat_f_measure": m["beat_f_measure"], "omega_std": m["omega_std"],
                "fell": bool(self.traces["fell"][0]), "music_beats": np.round(self.music_beats, 4),
                "kinematic_beats": np.round(m["kinematic_beats"], 4),
                "step_beats": np.round(self.step_beats, 4), "n_beats_scored": m["n_beats"],
                "window_s": m["window_s"], "seconds": self.seconds, "reward": self.reward,
                "segments": self.segments}


def dance(audio_or_path, sr=None, seconds: float = 20.0, reward: str = "rhythm",
          high_policy=None, low_policy=None, warmup_s: float = WARMUP_S, seed: int = 0,
          record_qpos: bool = False, tracker: str = "ours", truth_beats=None,
          truth_warmup_s: float | None = None, fold_segments: bool = True) -> DanceResult:
    """Analyses the music, folds its tempo into [DANCE_FMIN_HZ, 4] Hz (`mw_lib.music.tempo`), walks the robot to it for `seconds`
    (at most the audio's length) and scores the footfalls against the (folded) beats.

    tracker: 'ours' (the neural offline tracker) or 'classic' (the envelope tracker).
    truth_beats: the music's true beat times (s), when known: the footfalls are then also scored
    against them (`truth_metrics`, window truth_warmup_s (default TRUTH_WARMUP_S) to `seconds`).
    fold_segments (the default since v14d): a long file cut at its tempo changes has each segment
    folded by its own tempo (`dance_steps`, docs/beat_tracking.md); False folds it by one tempo.

    Raises AudioError (bad audio), TempoError (no tempo, or one that cannot be folded), MwError
    (too short to score after the warm-up), CheckpointError (no modulator shipped).
    """
    from mw_lib.music import analyze
    from mw_lib.music.audio import get_audio

    audio, sr = get_audio(audio_or_path, sr)
    duration = audio.size / sr
    seconds = min(float(seconds), duration)
    if seconds < warmup_s + 2.0:
        raise MwError(f"{seconds:.1f} s of music leave under 2 s to score after the {warmup_s}-s "
                      "warm-up; pass a longer --seconds or a longer track")
    if tracker not in ("ours", "classic"):
        raise MwError(f"tracker must be 'ours' or 'classic', got {tracker!r}")
    feats = analyze(audio, sr, tracker="neural" if tracker == "ours" else "classic",
                          for_dance=tracker == "ours")
    if feats.beat_times.size < 2:
        raise TempoError("the analysis found fewer than two beats")
    tempo_bpm = float(feats.tempo_bpm)
    steps, fold, segments = dance_steps(feats, fold_segments, seconds)
    freq_hz = tempo_to_step_freq(tempo_bpm, fmin=DANCE_FMIN_HZ)[0]
    if segments:
        danced = danced_segment(segments, seconds)
        tempo_bpm, freq_hz = danced["tempo_bpm"], danced["freq_hz"]
    high_policy = high_policy if high_policy is not None else load_high_level(reward)
    low_policy = low_policy if low_policy is not None else low_level_for(high_policy)
    bank = pm.MusicBank.from_tracks([("audio", steps, duration)], fold=1.0 if segments else fold)
    traces = walk_to_music(high_policy, low_policy, bank, seconds, seed=seed, record_qpos=record_qpos)
    steps = traces["step_beats"][0]
    metrics = rhythm_metrics(traces["grf"][0, :, pm.RF], traces["dt"], steps,
                             traces["omega_tilde"][0], seconds, warmup_s)
    truth = None
    if truth_beats is not None:
        truth = score_against_truth(traces["grf"][0, :, pm.RF], traces["dt"], truth_beats,
                                    traces["omega_tilde"][0], seconds,
                                    TRUTH_WARMUP_S if truth_warmup_s is None else truth_warmup_s)
    music = feats.beat_times[feats.beat_times < seconds]
    return DanceResult(tempo_bpm=tempo_bpm, freq_hz=float(freq_hz), fold=float(fold),
                       metrics=metrics, music_beats=music, step_beats=steps, traces=traces,
                       seconds=seconds, reward=reward, tracker=tracker,
                       confidence=feats.meta.get("confidence"),
                       tempo_candidates=feats.meta.get("tempo_candidates"),
                       low_confidence=bool(feats.meta.get("low_confidence", False)),
                       truth_metrics=truth, segments=segments or None)


def danced_segment(segments: list, seconds: float | None = None) -> dict:
    """The segment a dance of the first `seconds` (None: the whole file) spends most time in: the
    one of `dance_steps`' segments with the longest overlap with [0, seconds] (the earliest on a
    tie). Its tempo, step frequency and fold are the ones `dance` reports."""
    if not segments:
        raise ValueError("danced_segment needs at least one segment")
    end = np.inf if seconds is None else float(seconds)
    overlap = [min(g["end_s"], end) - max(g["start_s"], 0.0) for g in segments]
    return segments[int(np.argmax(overlap))]


def dance_steps(feats, fold_segments: bool = True,
                seconds: float | None = None) -> tuple[np.ndarray, float, list]:
    """What the robot steps on for analysed music (`MusicFeatures`): (beats, or steps when cut,
    fold, segments). A file decoded whole is folded by its tempo into [DANCE_FMIN_HZ, 4] Hz, and the
    bank folds its beats (the steps returned are the beats, the fold that one); a file cut at its
    tempo changes (`feats.meta['segments_s']`, v14b) has each segment folded by its own tempo
    (`bank.fold_by_segments`): the steps returned are folded already (the bank then takes fold 1)
    and the fold is that of the segment the first `seconds` are danced in most (`danced_segment`;
    None: the whole file). fold_segments False folds a cut file by one tempo too (the dance before
    v14d, docs/beat_tracking.md)."""
    from mw_lib.music.bank import fold_by_segments

    segments_s = (feats.meta.get("segments_s") or []) if fold_segments else []
    fold = tempo_to_step_freq(feats.tempo_bpm, fmin=DANCE_FMIN_HZ)[1]
    if not segments_s:
        return np.asarray(feats.beat_times, float), float(fold), []
    steps, segments = fold_by_segments(feats.beat_times, segments_s, DANCE_FMIN_HZ)
    if not segments:
        return np.asarray(feats.beat_times, float), float(fold), []
    return steps, danced_segment(segments, seconds)["fold"], segments


def dance_against_truth(tracks, seconds: float = 20.0, reward: str = "rhythm", tracker: str = "ours",
                        high_policy=None, low_policy=None, warmup_s: float = WARMUP_S,
                        truth_warmup_s: float = TRUTH_WARMUP_S, seed: int = 0, progress: bool = True,
                        fold_segments: bool = True):
    """The whole loop on recordings with known beats: each track's beats are tracked from its
    audio (offline, `tracker` 'ours' or 'classic'), the robots walk to the tracked beats (all at
    once, one robot a track) and their footfalls are scored against the true beats from
    `truth_warmup_s` to `seconds`.

    tracks: iterable of (track_id, audio, sr, true_beat_times). Returns a DataFrame, one row per
    track: true and tracked tempo, fold, confidence, the metrics against the truth (dt_max_s,
    dt_mean_s, beat_f_measure, and truth_coverage: the share of the true beats in the window with
    an RF footfall within COVER_TOL_S) and against the tracker's own beats (own_dt_max_s), and
    `fell`.
    A track on which the tracker finds no beat gets a row with dt_max_s NaN and its `error`
    (it counts as a failure: the robot cannot dance to it). fold_segments (the default since v14d):
    a long file cut at its tempo changes has each segment folded by its own tempo (False: by one
    tempo, the dance before v14d); `n_segments` says into how many segments each file was cut (1:
    decoded whole).
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.music import analyze

    tracks = list(tracks)
    analysed, refused = [], []
    for track_id, audio, sr, truth in tqdm(tracks, desc=f"tracking beats ({tracker})",
                                           disable=not progress):
        try:
            feats = analyze(audio, sr, tracker="neural" if tracker == "ours" else "classic",
                          for_dance=tracker == "ours")
        except TempoError as err:  # the tracker found no beat: the robot cannot dance to it
            refused.append({"track": track_id, "tracker": tracker, "reward": reward,
                            "true_tempo_bpm": 60.0 / float(np.median(np.diff(truth))),
                            "dt_max_s": np.nan, "error": str(err), "fell": False})
            continue
        analysed.append((track_id, feats, audio.size / sr, np.asarray(truth, float)))
    if not analysed:
        return pd.DataFrame(refused)
    high_policy = high_policy if high_policy is not None else load_high_level(reward)
    low_policy = low_policy if low_policy is not None else low_level_for(high_policy)
    # The same tempo fold as `dance` (double time under DANCE_FMIN_HZ), from the tracked tempo
    # (each segment's own when a long file was cut at its tempo changes).
    danced = [dance_steps(f, fold_segments, seconds) for _, f, _, _ in analysed]
    bank = pm.MusicBank.from_tracks([(tid, st, min(d, seconds + 1.0))
                                     for (tid, _, d, _), (st, _, _) in zip(analysed, danced)],
                                    fold=[1.0 if seg else k for st, k, seg in danced])
    traces = walk_to_music(high_policy, low_policy, bank, seconds, seed=seed)
    rows = []
    for i, (tid, feats, _, truth) in enumerate(analysed):
        grf = traces["grf"][i, :, pm.RF]
        own = rhythm_metrics(grf, traces["dt"], traces["step_beats"][i], traces["omega_tilde"][i],
                             seconds, warmup_s)
        vs = score_against_truth(grf, traces["dt"], truth, traces["omega_tilde"][i], seconds,
                                 truth_warmup_s)
        true_tempo = 60.0 / float(np.median(np.diff(truth)))
        scored = truth[(truth >= truth_warmup_s) & (truth <= seconds)]
        kin = np.asarray(vs["kinematic_beats"], float)
        near = (np.min(np.abs(scored[:, None] - kin[None, :]), axis=1) <= COVER_TOL_S) if kin.size \
            else np.zeros(scored.size, bool)
        rows.append({"track": tid, "tracker": tracker, "reward": reward,
                     "true_tempo_bpm": true_tempo, "tempo_bpm": float(feats.tempo_bpm),
                     "tempo_ratio": float(feats.tempo_bpm) / true_tempo,
                     "fold": float(danced[i][1]), "confidence": feats.meta.get("confidence"),
                     "dt_max_s": vs["dt_max_s"], "dt_mean_s": vs["dt_mean_s"],
                     "beat_f_measure": vs["beat_f_measure"], "own_dt_max_s": own["dt_max_s"],
                     "truth_coverage": float(near.mean()) if scored.size else float("nan"),
                     "fell": bool(traces["fell"][i]), "error": None,
                     "n_segments": max(len(feats.meta.get("segments_s") or []), 1)})
    return pd.DataFrame(rows + refused)
