"""Rhythm synchronization: the modulator's music, its policies, and walking to a track (Table I).

- `training_tracks()` / `training_bank()`: what the high level trains on: synthetic beat tracks
  over the whole trained frequency range (with tempo drift and tempo changes) and the stand-in
  AIST library, keeping the three Table I stand-ins (`TABLE1_IDS`) and the real-music set out.
- `HighLevelPolicy`, `load_high_level(reward)`, `ZeroModulator`, `seed_dir`: re-exported from
  their home, `mw_lib.policies.high_level`; the music bank they walk on is
  `mw_lib.music.bank.MusicBank`.
- `evaluate_policies(...)`, `summarize_over_seeds(...)`, `start_phase_summary(...)`: the
  experiment loops of notebook 07 (both arms, every seed), also from mw_lib.evaluation.rhythm.
- `walk_to_music(...)`, `rhythm_metrics(...)`, `score_against_truth(...)`: re-exported from their
  home, `mw_lib.evaluation.rhythm`;
  `dance(audio)`: analysis, fold, rollout and metrics of one audio file (the `dance` command).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mw_lib.errors import MwError, TempoError
from mw_lib.evaluation import metrics as analysis
from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq
from mw_lib.tasks import phase_modulation as pm
# The modulator policies and their checkpoint folders (re-exported here for old callers).
from mw_lib.policies.high_level import (HIGH_LEVEL_DIRS, PAPER_SEED_DIR, SEED_DIR,  # noqa: F401
                                        HighLevelPolicy, ZeroModulator, load_high_level,
                                        modulation_config_for, seed_dir)
# Walking to music and its metrics (re-exported here for old callers): mw_lib.evaluation.rhythm.
from mw_lib.evaluation.rhythm import (METRIC_KEYS, N_PER_CONTROL, TRUTH_WARMUP_S,  # noqa: F401
                                      WARMUP_S, evaluate_bank, evaluate_policies, rhythm_metrics,
                                      score_against_truth, seed_policies, split_start_column,
                                      start_phase_summary, summarize_over_seeds, walk_to_music)

# The paper's three tracks (Table I, Fig. 8): their stand-ins are held out of training.
TABLE1_IDS = ("mLO1", "mJS4", "mJB1")
# Synthetic training tracks: count, length (s) and tempo range (BPM, 1.05-3.9 Hz at fold 1).
N_SYNTHETIC = 60
SYNTHETIC_SECONDS = 30.0
SYNTHETIC_BPM = (63.0, 234.0)
# Largest relative tempo drift and tempo step of a synthetic track.
SYNTHETIC_DRIFT = 0.02
SYNTHETIC_TEMPO_STEP = 0.15


# ---------------------------------------------------------------------------------------------
# Training music.
# ---------------------------------------------------------------------------------------------

def synthetic_beats(tempo_bpm, seconds, seed, drift=0.0, tempo_changes=None) -> np.ndarray:
    """Returns the beat times (s) of a synthesized track (`mw_lib.music.synth`'s beat clock; the
    audio is not needed: the modulator observes only tempo and phase)."""
    from mw_lib.music.synth import SR, beat_clock

    rng = np.random.default_rng(seed)
    first_beat = 0.1 + 0.4 * rng.random()
    t_grid, pos = beat_clock(tempo_bpm, seconds, first_beat, drift, tempo_changes, rng, SR)
    n_beats = int(np.floor(np.interp(seconds, t_grid, pos))) + 1
    beats = np.interp(np.arange(n_beats), pos, t_grid)
    return beats[(beats >= 0) & (beats < seconds)]


def training_tracks(n_synthetic: int = N_SYNTHETIC, n_standins: int | None = None, seed: int = 0):
    """Returns the training tracks [(name, beat_times_s, seconds)].

    n_synthetic synthetic tracks, tempos log-uniform over SYNTHETIC_BPM, each with a slow drift
    (up to 2 %) and every second one with a tempo step (up to 15 %) at a random time; then the
    stand-in AIST library (all 60 ids but TABLE1_IDS; n_standins limits it, None: all).
    """
    from mw_lib.music.standins import STANDIN_SECONDS, aist_ids, standin_track

    rng = np.random.default_rng(seed)
    lo, hi = np.log(SYNTHETIC_BPM[0]), np.log(SYNTHETIC_BPM[1])
    tracks = []
    for i in range(n_synthetic):
        tempo = float(np.exp(rng.uniform(lo, hi)))
        drift = float(rng.uniform(0, SYNTHETIC_DRIFT))
        changes = None
        if i % 2 == 1:
            new = tempo * (1 + rng.uniform(-SYNTHETIC_TEMPO_STEP, SYNTHETIC_TEMPO_STEP))
            changes = [(float(rng.uniform(5, SYNTHETIC_SECONDS - 5)),
                        float(np.clip(new, *SYNTHETIC_BPM)))]
        beats = synthetic_beats(tempo, SYNTHETIC_SECONDS, seed=1000 + 7919 * seed + i, drift=drift,
                                tempo_changes=changes)
        tracks.append((f"synth{i:02d}_{tempo:.0f}bpm", beats, SYNTHETIC_SECONDS))
    ids = [a for a in aist_ids() if a not in TABLE1_IDS]
    for aist_id in ids[:n_standins] if n_standins is not None else ids:
        _, _, beats = standin_track(aist_id)
        tracks.append((f"standin_{aist_id}", beats, STANDIN_SECONDS))
    return tracks


# Validation tracks for choosing training settings: steady synthetic tempos across the folded range
# (1.4-2.9 Hz steps), beat clocks seeded apart from the training tracks' (seeds 1000 + ...), 20 s
# each. Neither the Table I stand-ins nor the real-music set is used to choose anything.
VALIDATION_BPM = (84.0, 100.0, 126.0, 150.0, 176.0)
VALIDATION_SECONDS = 20.0
_VALIDATION_SEED = 50_000


def start_phase_tracks(tracks, n_offsets: int, step_bpm=None) -> list:
    """Returns each track of [(name, beat_times_s, seconds)] n_offsets times, its beats delayed by
    k / n_offsets of a step period (k = 0 .. n_offsets - 1; beats past `seconds` dropped), named
    <name>_o<k>: the robot then starts at evenly spread phase errors, antiphase included, instead
    of the one the track's first beat happens to give. The step period is that of the folded tempo
    (`mw_lib.music.tempo_to_step_freq`) of the median beat interval, the one the RF foot steps at,
    unless the step rates `step_bpm` (steps per minute, one per track) are given. With
    n_offsets = 1 the tracks keep their names and beats (those before `seconds`)."""
    from mw_lib.music import tempo_to_step_freq

    if n_offsets < 1:
        raise ValueError(f"n_offsets must be at least 1, got {n_offsets}")
    if n_offsets == 1:
        return [(name, np.asarray(beats, dtype=float)[np.asarray(beats) < seconds], seconds)
                for name, beats, seconds in tracks]
    out = []
    for i, (name, beats, seconds) in enumerate(tracks):
        beats = np.asarray(beats, dtype=float)
        if step_bpm is not None:
            rate = float(step_bpm[i])
        else:
            tempo = 60.0 / float(np.median(np.diff(beats)))
            rate = tempo * tempo_to_step_freq(tempo)[1]
        for k in range(n_offsets):
            shifted = beats + k / n_offsets * 60.0 / rate
            out.append((f"{name}_o{k}", shifted[shifted < seconds], seconds))
    return out


def validation_bank(n_offsets: int = 1) -> pm.MusicBank:
    """Returns the validation tracks (VALIDATION_BPM) as a `MusicBank` with their true beats; with
    n_offsets > 1 each from n_offsets start phases (`start_phase_tracks`)."""
    tracks = []
    for i, bpm in enumerate(VALIDATION_BPM):
        beats = synthetic_beats(bpm, VALIDATION_SECONDS, seed=_VALIDATION_SEED + i)
        tracks.append((f"val_{bpm:.0f}", beats, VALIDATION_SECONDS))
    # Shifted by fractions of the nominal beat period (every validation tempo steps at fold 1).
    return pm.MusicBank.from_tracks(start_phase_tracks(tracks, n_offsets, VALIDATION_BPM))


def training_bank(n_synthetic: int = N_SYNTHETIC, n_standins: int | None = None,
                  seed: int = 0) -> pm.MusicBank:
    """Returns the training tracks as a `MusicBank` (each folded by its median tempo)."""
    return pm.MusicBank.from_tracks(training_tracks(n_synthetic, n_standins, seed))


# ---------------------------------------------------------------------------------------------
# Policies.
# ---------------------------------------------------------------------------------------------

def low_level_for(high_policy):
    """Returns the low-level policy a modulator was trained with (its sidecar's folder when that
    still exists, else the shipped one)."""
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import load_low_level
    from mw_lib.tasks.phase_tracking import TaskConfig

    folder = (getattr(high_policy, "sidecar", None) or {}).get("low_level", {}).get("folder")
    if folder:
        path = Path(folder)
        if not path.is_absolute():
            from mw_lib import REPO_ROOT

            path = REPO_ROOT / path
        from mw_lib.policies.registry import low_level_dir

        if path.resolve() == low_level_dir("sim").resolve():
            return load_low_level("sim")
        if (path / "policy.zip").exists():
            has_sidecar = (path / "policy.json").exists()
            return LowLevelPolicy.load(path, task_config=None if has_sidecar else TaskConfig())
    return load_low_level("sim")


# ---------------------------------------------------------------------------------------------
# Walking to music.
# ---------------------------------------------------------------------------------------------

def calibrate_kinematic_phase(low_policy, freqs_hz=(1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0),
                              seconds: float = 10.0, warmup_s: float = WARMUP_S, seed: int = 0):
    """Measures where the low level's kinematic beat falls in the RF oscillator's cycle.

    Walks one robot per frequency with delta_omega = 0 (no randomization) and returns
    (freqs_hz, phases_rad): the circular mean of phi_RF at the kinematic beats after `warmup_s`,
    for every frequency at which the robot stepped without falling (MwError if at none).
    """
    tracks = [(f"{f:g}Hz", np.arange(0.25, seconds + 1, 1.0 / f), seconds + 1) for f in freqs_hz]
    bank = pm.MusicBank.from_tracks(tracks, fold=1.0)
    tr = walk_to_music(ZeroModulator(), low_policy, bank, seconds, seed=seed)
    hz, phases = [], []
    for i, f in enumerate(freqs_hz):
        kin = analysis.kinematic_beats(tr["grf"][i, :, pm.RF], tr["dt"])
        idx = np.round(kin[kin >= warmup_s] / tr["dt"]).astype(int)
        idx = idx[idx < tr["phi"].shape[1]]
        if tr["fell"][i] or idx.size < 2:
            continue
        phi = tr["phi"][i, idx, pm.RF]
        hz.append(float(f))
        phases.append(float(np.mod(np.angle(np.mean(np.exp(1j * phi))), 2 * np.pi)))
    if not hz:
        raise MwError(f"the low level fell or made no footfall at every one of {list(freqs_hz)} Hz: "
                      "cannot calibrate its footfall phase")
    return tuple(hz), tuple(phases)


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
                "window_s": m["window_s"], "seconds": self.seconds, "reward": self.reward}


def dance(audio_or_path, sr=None, seconds: float = 20.0, reward: str = "rhythm",
          high_policy=None, low_policy=None, warmup_s: float = WARMUP_S, seed: int = 0,
          record_qpos: bool = False, tracker: str = "ours", truth_beats=None,
          truth_warmup_s: float | None = None) -> DanceResult:
    """Analyses the music, folds its tempo into [DANCE_FMIN_HZ, 4] Hz (`mw_lib.music.tempo`), walks the robot to it for `seconds`
    (at most the audio's length) and scores the footfalls against the (folded) beats.

    tracker: 'ours' (the neural offline tracker) or 'classic' (the envelope tracker).
    truth_beats: the music's true beat times (s), when known: the footfalls are then also scored
    against them (`truth_metrics`, window truth_warmup_s (default TRUTH_WARMUP_S) to `seconds`).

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
    feats = analyze(audio, sr, tracker="neural" if tracker == "ours" else "classic")
    freq_hz, fold = tempo_to_step_freq(feats.tempo_bpm, fmin=DANCE_FMIN_HZ)
    if feats.beat_times.size < 2:
        raise TempoError("the analysis found fewer than two beats")
    high_policy = high_policy if high_policy is not None else load_high_level(reward)
    low_policy = low_policy if low_policy is not None else low_level_for(high_policy)
    bank = pm.MusicBank.from_tracks([("audio", feats.beat_times, duration)], fold=fold)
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
    return DanceResult(tempo_bpm=float(feats.tempo_bpm), freq_hz=float(freq_hz), fold=float(fold),
                       metrics=metrics, music_beats=music, step_beats=steps, traces=traces,
                       seconds=seconds, reward=reward, tracker=tracker,
                       confidence=feats.meta.get("confidence"),
                       tempo_candidates=feats.meta.get("tempo_candidates"),
                       low_confidence=bool(feats.meta.get("low_confidence", False)),
                       truth_metrics=truth)


def dance_against_truth(tracks, seconds: float = 20.0, reward: str = "rhythm", tracker: str = "ours",
                        high_policy=None, low_policy=None, warmup_s: float = WARMUP_S,
                        truth_warmup_s: float = TRUTH_WARMUP_S, seed: int = 0, progress: bool = True):
    """The whole loop on recordings with known beats: each track's beats are tracked from its
    audio (offline, `tracker` 'ours' or 'classic'), the robots walk to the tracked beats (all at
    once, one robot a track) and their footfalls are scored against the true beats from
    `truth_warmup_s` to `seconds`.

    tracks: iterable of (track_id, audio, sr, true_beat_times). Returns a DataFrame, one row per
    track: true and tracked tempo, fold, confidence, the metrics against the truth (dt_max_s,
    dt_mean_s, beat_f_measure) and against the tracker's own beats (own_dt_max_s), and `fell`.
    A track on which the tracker finds no beat gets a row with dt_max_s NaN and its `error`
    (it counts as a failure: the robot cannot dance to it).
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.music import analyze

    tracks = list(tracks)
    analysed, refused = [], []
    for track_id, audio, sr, truth in tqdm(tracks, desc=f"tracking beats ({tracker})",
                                           disable=not progress):
        try:
            feats = analyze(audio, sr, tracker="neural" if tracker == "ours" else "classic")
        except TempoError as err:  # the tracker found no beat: the robot cannot dance to it
            refused.append({"track": track_id, "tracker": tracker, "reward": reward,
                            "true_tempo_bpm": 60.0 / float(np.median(np.diff(truth))),
                            "dt_max_s": np.nan, "error": str(err), "fell": False})
            continue
        analysed.append((track_id, feats, audio.size / sr, np.asarray(truth, float)))
    if not analysed:
        import pandas as pd

        return pd.DataFrame(refused)
    high_policy = high_policy if high_policy is not None else load_high_level(reward)
    low_policy = low_policy if low_policy is not None else low_level_for(high_policy)
    # The same tempo fold as `dance` (double time under DANCE_FMIN_HZ), from the tracked tempo.
    bank = pm.MusicBank.from_tracks([(tid, f.beat_times, min(d, seconds + 1.0))
                                     for tid, f, d, _ in analysed],
                                    fold=[tempo_to_step_freq(f.tempo_bpm, fmin=DANCE_FMIN_HZ)[1]
                                          for _, f, _, _ in analysed])
    traces = walk_to_music(high_policy, low_policy, bank, seconds, seed=seed)
    rows = []
    for i, (tid, feats, _, truth) in enumerate(analysed):
        grf = traces["grf"][i, :, pm.RF]
        own = rhythm_metrics(grf, traces["dt"], traces["step_beats"][i], traces["omega_tilde"][i],
                             seconds, warmup_s)
        vs = score_against_truth(grf, traces["dt"], truth, traces["omega_tilde"][i], seconds,
                                 truth_warmup_s)
        true_tempo = 60.0 / float(np.median(np.diff(truth)))
        rows.append({"track": tid, "tracker": tracker, "reward": reward,
                     "true_tempo_bpm": true_tempo, "tempo_bpm": float(feats.tempo_bpm),
                     "tempo_ratio": float(feats.tempo_bpm) / true_tempo,
                     "fold": float(bank.folds[i]), "confidence": feats.meta.get("confidence"),
                     "dt_max_s": vs["dt_max_s"], "dt_mean_s": vs["dt_mean_s"],
                     "beat_f_measure": vs["beat_f_measure"], "own_dt_max_s": own["dt_max_s"],
                     "fell": bool(traces["fell"][i]), "error": None})
    return pd.DataFrame(rows + refused)
