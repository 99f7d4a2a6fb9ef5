"""Rhythm synchronization, one import away: a facade that re-exports the names this module held
before its concerns moved to the packages that own them (notebooks and older callers use
`from mw_lib import rhythm; rhythm.X`; each name here is the very object of its home). New code
imports from the home:

- `mw_lib.music.training_music`: the modulator's training and validation music
  (`training_tracks`, `training_bank`, `validation_bank`, `start_phase_tracks`,
  `synthetic_beats`, N_SYNTHETIC, SYNTHETIC_*, VALIDATION_BPM, VALIDATION_SECONDS).
- `mw_lib.paper`: `TABLE1_IDS`, the paper's three tracks (held out of training).
- `mw_lib.policies.high_level`: `HighLevelPolicy`, `load_high_level(reward)`, `ZeroModulator`,
  `seed_dir`, `modulation_config_for`, HIGH_LEVEL_DIRS, SEED_DIR, PAPER_SEED_DIR.
- `mw_lib.policies.registry`: `low_level_for(high_policy)`, the low level a modulator was
  trained with.
- `mw_lib.evaluation.rhythm`: walking to music and its metrics (`walk_to_music`,
  `rhythm_metrics`, `score_against_truth`, `evaluate_bank`), notebook 07's experiment loops
  (`evaluate_policies`, `summarize_over_seeds`, `start_phase_summary`, ...), WARMUP_S,
  TRUTH_WARMUP_S, and the footfall calibration `calibrate_kinematic_phase`.
- `mw_lib.evaluation.dance`: `dance(audio)` -> `DanceResult` (the `dance` command) and
  `dance_against_truth(tracks)`.
"""

from __future__ import annotations

# The modulator's training and validation music.
from mw_lib.music import training_music as _training_music
from mw_lib.music.training_music import (N_SYNTHETIC, SYNTHETIC_BPM, SYNTHETIC_DRIFT,
                                         SYNTHETIC_SECONDS, SYNTHETIC_TEMPO_STEP, VALIDATION_BPM,
                                         VALIDATION_SECONDS, start_phase_tracks, synthetic_beats,
                                         training_bank, training_tracks, validation_bank)
from mw_lib.paper import TABLE1_IDS
# The modulator policies, their checkpoint folders, and the low level each was trained with.
from mw_lib.policies.high_level import (HIGH_LEVEL_DIRS, PAPER_SEED_DIR, SEED_DIR,
                                        HighLevelPolicy, ZeroModulator, load_high_level,
                                        modulation_config_for, seed_dir)
from mw_lib.policies.registry import low_level_for
# Walking to music, its metrics and experiment loops, and the footfall calibration.
from mw_lib.evaluation.rhythm import (METRIC_KEYS, N_PER_CONTROL, TRUTH_WARMUP_S, WARMUP_S,
                                      calibrate_kinematic_phase, evaluate_bank, evaluate_policies,
                                      rhythm_metrics, score_against_truth, seed_policies,
                                      split_start_column, start_phase_summary,
                                      summarize_over_seeds, walk_to_music)
# One audio file end to end (the `dance` command).
from mw_lib.evaluation.dance import DanceResult, dance, dance_against_truth
# Names this module imported for its own code before the split, kept for old callers.
from mw_lib.errors import MwError, TempoError
from mw_lib.evaluation import metrics as analysis
from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq
from mw_lib.tasks import phase_modulation as pm

_VALIDATION_SEED = _training_music._VALIDATION_SEED

__all__ = [
    # mw_lib.music.training_music
    "N_SYNTHETIC", "SYNTHETIC_SECONDS", "SYNTHETIC_BPM", "SYNTHETIC_DRIFT", "SYNTHETIC_TEMPO_STEP",
    "VALIDATION_BPM", "VALIDATION_SECONDS", "synthetic_beats", "training_tracks",
    "start_phase_tracks", "validation_bank", "training_bank",
    # mw_lib.paper
    "TABLE1_IDS",
    # mw_lib.policies.high_level
    "HIGH_LEVEL_DIRS", "PAPER_SEED_DIR", "SEED_DIR", "HighLevelPolicy", "ZeroModulator",
    "load_high_level", "modulation_config_for", "seed_dir",
    # mw_lib.policies.registry
    "low_level_for",
    # mw_lib.evaluation.rhythm
    "METRIC_KEYS", "N_PER_CONTROL", "TRUTH_WARMUP_S", "WARMUP_S", "calibrate_kinematic_phase",
    "evaluate_bank", "evaluate_policies", "rhythm_metrics", "score_against_truth", "seed_policies",
    "split_start_column", "start_phase_summary", "summarize_over_seeds", "walk_to_music",
    # mw_lib.evaluation.dance
    "DanceResult", "dance", "dance_against_truth",
    # imported by this module's old code (mw_lib.errors, mw_lib.music.tempo, modules)
    "MwError", "TempoError", "DANCE_FMIN_HZ", "tempo_to_step_freq", "analysis", "pm",
]
