"""Low-level policies for the 'predicted' and 'constant' G sources, fine-tuned from the sim policy.

The paper trains its GRF estimator online during low-level PPO (section III-C): after every
rollout the estimator is fitted with MSE(G_sim, G_pred) on that rollout, and the oscillators are
fed the mixture G = min((1 - rho) G_sim + rho G_pred, 1) with rho = iteration / N, N the number of
PPO iterations (rollouts), so that the policy gets used to the predicted feedback gradually.
`GrfCurriculumCallback` does exactly this inside SB3's PPO. The feedback-free policy (G = 0.25) is
plain PPO with `grf_source='constant'`.

On this repository's CPU budget both are fine-tuned from the shipped sim policy instead of being
trained from scratch (the sidecar says so and names the initial policy):

    python -m mw_lib train-grf --source predicted --init results/checkpoints/low_level_sim \\
        --out scratch/low_level_predicted --total-steps 2000000

(`mw_lib.commands.train_grf`; `python -m mw_lib.training.grf ...`, the command the sidecars
record, still works: its `main` forwards to that command) writes into --out: policy.zip, vecnormalize.pkl, policy.json (configs, seed, git commit at the
start, env steps, wall time, steps/s, the curriculum's per-iteration rho and estimator MSE, final
metrics of `evaluate_frequency_tracking` with the policy's G source), and for 'predicted'
grf_estimator.pt + grf_estimator.json; tensorboard/ and checkpoints/ as `mw_lib.training.low_level` does.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from mw_lib import oscillator as osc
from mw_lib.policies.grf_estimator import EstimatorConfig, GrfEstimator, collect_dataset, lead_target
from mw_lib.tasks.phase_tracking import TaskConfig
from mw_lib.training.low_level import PPOConfig, config_to_dict, git_commit, run_record

# The fine-tune's PPO settings: the low-level trainer's, with a smaller learning rate (the policy
# starts trained) and no periodic evaluation (a final one is in the sidecar); 32 robots x 256 steps
# as the shipped fine-tunes were run (PPOConfig's default is now 128 x 64, the same rollout size).
FINE_TUNE_PPO = dataclasses.replace(PPOConfig(), total_steps=2_000_000, seed=2, learning_rate=1e-4,
                                    n_envs=32, n_steps=256,
                                    learning_rate_final=2e-5, checkpoint_every=1_000_000,
                                    eval_every=10**12)


@dataclasses.dataclass(frozen=True)
class EstimatorRefit:
    """A GRF estimator fit again, offline, for a finished predicted-G policy (`refit_estimator`):
    on rollouts of that policy with its curriculum's estimator in the loop (rho = 1, its training
    randomization), with a target `lead_s` after the reading."""

    lead_s: float = 0.005
    """the target's lead (s, `EstimatorConfig.target_lead_s`): 0.005 is the middle of the control
    step over which each prediction is held"""
    n_envs: int = 64
    """robots of the data rollouts"""
    seconds: float = 20.0
    """simulated seconds of the data rollouts (64 x 20 s: 128,000 samples)"""
    epochs: int = 30
    """passes of `GrfEstimator.fit` over the data"""
    seed: int = 11
    """seed of the rollouts and of the estimator (neither a validation nor a test seed)"""


@dataclasses.dataclass(frozen=True)
class PredictedRecipe:
    """How a predicted-G policy is made (issue 18): the estimator curriculum as a fine-tune of a
    slow-gait sim policy of the same seed, on the fast path (128 x 64)."""

    init_folder: str = "results/checkpoints/low_level_sim_slow_gait"
    """the sim policy of seed 1 fine-tuned (relative to the repository); seed S > 1 starts from
    the same folder name with `_sS` (the sim recipe's seed S)"""
    total_steps: int = 4_000_000
    """environment steps of the fine-tune (its learning-rate schedule spans them)"""
    seed: int = 1
    """seed of the fine-tune (also the sim policy's seed it starts from)"""
    n_envs: int = 128
    """robots simulated in parallel"""
    n_steps: int = 64
    """steps per robot per rollout (8192 steps per PPO iteration)"""
    rho_iterations: int = 250
    """N of rho = iteration / N: rho reaches 1 after about 2 M steps, and the policy and the
    estimator train on G_pred alone for the rest"""
    estimator_target_lead_s: float = 0.0
    """the curriculum's estimator target lead (s, `EstimatorConfig.target_lead_s`): 0 trains it on
    G_sim of the reading it sees; 0.005 on G_sim in the middle of the 10 ms its output is held"""
    estimator_refit: EstimatorRefit | None = None
    """after the fine-tune, the estimator that ships is fit again (`refit_estimator`); None ships
    the curriculum's"""
    randomization_from: str | None = None
    """a policy folder (relative to the repository) whose task randomization the fine-tune trains
    in instead of the initial policy's (e.g. the rough sim recipe's slopes and bumps); None keeps
    the initial policy's"""
    init_seed: int | None = None
    """the seed of the initial sim policy folder when it differs from the fine-tune seed (fine-tune
    seeds of one sim policy); None: the fine-tune seed. Sidecars written before the field existed
    lack it (None)"""

    def init_dir(self) -> Path:
        """The sim policy folder this seed starts from (absolute): `init_folder` with `_sS`, S the
        `init_seed` when given, else the fine-tune seed (no suffix for 1)."""
        from mw_lib import REPO_ROOT

        s = self.seed if self.init_seed is None else self.init_seed
        return REPO_ROOT / (self.init_folder + ("" if s == 1 else f"_s{s}"))

    def randomization(self):
        """The fine-tune's `DomainRandomization` when the recipe sets one (`randomization_from`),
        else None (the initial policy's)."""
        from mw_lib import REPO_ROOT

        return None if self.randomization_from is None else randomization_of(REPO_ROOT / self.randomization_from)

    def estimator_config(self) -> EstimatorConfig:
        """The curriculum estimator's config (the default one, with the recipe's target lead)."""
        return EstimatorConfig(target_lead_s=self.estimator_target_lead_s)

    def ppo_config(self, **machine) -> PPOConfig:
        """The fine-tune's PPO config (`machine`: thread counts, progress bar; not the recipe)."""
        return dataclasses.replace(FINE_TUNE_PPO, total_steps=self.total_steps, seed=self.seed,
                                   n_envs=self.n_envs, n_steps=self.n_steps, **machine)


def randomization_of(folder):
    """The task randomization (`DomainRandomization`) a policy folder's sidecar records."""
    from mw_lib.errors import CheckpointError

    path = Path(folder) / "policy.json"
    if not path.is_file():
        raise CheckpointError(f"no policy sidecar {path} to take the randomization from")
    return _init_task_config(Path(folder))[0].randomization


def recipe_of(sidecar: dict):
    """The predicted recipe a shipped sidecar records (`recipe`; a `PredictedRobustRecipe` when its
    `recipe_class` says so, else a `PredictedRecipe`). The fine-tunes shipped before
    the recipe existed (3 M steps at 32 x 256 from low_level_sim, rho over 180 iterations) are
    described by their own configs, so that they too can be retrained."""
    if sidecar.get("recipe_class") == "PredictedRobustRecipe":
        return PredictedRobustRecipe(**{k: tuple(v) if isinstance(v, list) else v
                                        for k, v in sidecar["recipe"].items()})
    if "recipe" in sidecar:
        fields = dict(sidecar["recipe"])
        if fields.get("estimator_refit") is not None:
            fields["estimator_refit"] = EstimatorRefit(**fields["estimator_refit"])
        return PredictedRecipe(**fields)
    ppo, init = sidecar["ppo_config"], Path(sidecar["fine_tuned_from"]["folder"])
    return PredictedRecipe(init_folder=str(Path("results/checkpoints") / init.name), total_steps=ppo["total_steps"],
                           seed=1, n_envs=ppo["n_envs"], n_steps=ppo["n_steps"],
                           rho_iterations=sidecar["rho_iterations"])


# The predicted-G recipe of issue 18: seeds 1-3 fine-tune low_level_sim_slow_gait[_sS] and ship as
# results/checkpoints/low_level_predicted_slow_gait[_sS]/; the shipped predicted policy
# (low_level_predicted) is chosen among them and the earlier one on validation (notebook 05).
PREDICTED_SLOW_GAIT_RECIPE = PredictedRecipe()
# The same with the curriculum's estimator trained on G_sim 5 ms after its reading, the middle of the
# control step its output is held (issue 18: the 2-10 ms hold delays the load the oscillators get,
# and the delay's slowing grows with f). A candidate; runs ship as
# results/checkpoints/low_level_predicted_lead[_sS]/.
PREDICTED_LEAD_RECIPE = dataclasses.replace(PREDICTED_SLOW_GAIT_RECIPE, estimator_target_lead_s=0.005)
# The lead recipe trained in the rough sim recipe's randomization (wider ranges, slopes 0-8 deg with
# the IMU's gravity true or level, bumps up to 5 cm): the lead recipe's validation falls were in
# the wide, slope and rough worlds (results/tables/low_level_selection_predicted_lead.md), and the
# slow-gait sim policy it starts from never trained on slopes or bumps.
PREDICTED_LEAD_ROUGH_RECIPE = dataclasses.replace(PREDICTED_LEAD_RECIPE,
                                                  randomization_from="results/checkpoints/low_level_sim_rough")

@dataclasses.dataclass(frozen=True)
class PredictedRobustRecipe:
    """A predicted-G policy whose curriculum is done, fine-tuned at rho = 1 in a harder randomization
    (issue 18): the lead recipe tracks the frequency best but falls in randomized worlds, and
    training it in the rough randomization *with* the curriculum fell more; the sim policy's own
    robustness fine-tune (`low_level_sim_robust`, the wide ranges and slopes of 0-8 deg) took its
    validation falls from 12 to 0. The estimator starts trained and is fitted on every rollout."""

    init_folder: str = "results/checkpoints/low_level_predicted_lead_s3"
    """the predicted-G policy (with its grf_estimator.pt) fine-tuned, relative to the repository"""
    randomization_from: str = "results/checkpoints/low_level_sim_robust"
    """the policy folder whose task randomization the fine-tune trains in"""
    total_steps: int = 2_000_000
    """environment steps (the learning-rate schedule spans them)"""
    seed: int = 3
    """seed of the fine-tune (task draws, PPO, torch)"""
    n_envs: int = 128
    """robots simulated in parallel"""
    n_steps: int = 64
    """steps per robot per rollout (8192 steps per PPO iteration)"""
    learning_rate: float = FINE_TUNE_PPO.learning_rate
    """initial learning rate (Adam; linear schedule)"""
    learning_rate_final: float = FINE_TUNE_PPO.learning_rate_final
    """learning rate at the end"""
    freeze_estimator: bool = False
    """hold the initial estimator's weights (True) instead of fitting it on every rollout"""
    fall_penalty: float = 0.0
    """`TaskConfig.fall_penalty` of the fine-tune (<= 0; 0 keeps the initial policy's, which is 0)"""
    prior_swing_height_m: tuple | None = None
    """`TaskConfig.prior_swing_height_m` of the fine-tune ((front, hind) m; None keeps the initial
    policy's, (0.07, 0.07))"""
    swing_contact: float = 0.0
    """`RewardConfig.swing_contact` of the fine-tune (<= 0; 0 keeps the initial policy's, which is 0)"""
    rough_height_range_m: tuple | None = None
    """`DomainRandomization.rough_height_range_m` of the fine-tune ((low, high) m peak to peak;
    None keeps `randomization_from`'s)"""
    estimator_from: str | None = None
    """the policy folder (relative to the repository) whose trained GRF estimator the fine-tune
    starts from; None: `init_folder`'s (then the initial policy must be a predicted-G one; a sim
    policy needs this)"""

    def init_dir(self) -> Path:
        """The initial policy folder (absolute)."""
        from mw_lib import REPO_ROOT

        return REPO_ROOT / self.init_folder

    def estimator_dir(self) -> Path:
        """The folder of the estimator the fine-tune starts from (absolute)."""
        from mw_lib import REPO_ROOT

        return self.init_dir() if self.estimator_from is None else REPO_ROOT / self.estimator_from

    def randomization(self):
        """The fine-tune's `DomainRandomization` (that of `randomization_from`, with
        `rough_height_range_m` when given)."""
        from mw_lib import REPO_ROOT

        dr = randomization_of(REPO_ROOT / self.randomization_from)
        if self.rough_height_range_m is not None:
            dr = dataclasses.replace(dr, rough_height_range_m=tuple(self.rough_height_range_m))
        return dr

    def ppo_config(self, **machine) -> PPOConfig:
        """The fine-tune's PPO config (`machine`: thread counts, progress bar; not the recipe)."""
        return dataclasses.replace(FINE_TUNE_PPO, total_steps=self.total_steps, seed=self.seed,
                                   n_envs=self.n_envs, n_steps=self.n_steps,
                                   learning_rate=self.learning_rate,
                                   learning_rate_final=self.learning_rate_final, **machine)


# The lead recipe's seed 3 (the best frequency tracking of the predicted candidates) in the sim
# robust policy's randomization, 2 M steps at rho = 1.
PREDICTED_ROBUST_RECIPE = PredictedRobustRecipe()
# The same, gentler: a third of the learning rate for half the steps (the first lost the lead
# recipe's frequency tracking at the validation frequencies while it cut the falls from 11 to 7).
PREDICTED_ROBUST_GENTLE_RECIPE = PredictedRobustRecipe(total_steps=1_000_000, learning_rate=3e-5,
                                                       learning_rate_final=1e-5)
# The gentle fine-tune for twice the steps (its learning rate falls from 3e-5 to 1e-5 over 2 M), and
# the 1-M-step gentle fine-tune with another seed (how much of 11 -> 5 falls is the seed's).
PREDICTED_ROBUST_GENTLE_LONG_RECIPE = dataclasses.replace(PREDICTED_ROBUST_GENTLE_RECIPE,
                                                          total_steps=2_000_000)
PREDICTED_ROBUST_GENTLE_SEED1_RECIPE = dataclasses.replace(PREDICTED_ROBUST_GENTLE_RECIPE, seed=1)
# The gentle fine-tune of the shipped predicted-G policy (the slow-gait recipe's seed 3, the
# fewest validation falls: 2, both on rough ground) instead of the lead recipe's seed 3: the
# gentle run cut the lead policy's falls from 11 to 5 and kept its frequency tracking.
PREDICTED_ROBUST_GENTLE_SLOW_GAIT_RECIPE = PredictedRobustRecipe(
    init_folder="results/checkpoints/low_level_predicted_slow_gait_s3", total_steps=1_000_000,
    learning_rate=3e-5, learning_rate_final=1e-5)
# The same in the rough sim recipe's randomization (wide ranges, slopes 0-8 deg, bumps up to 5 cm):
# every candidate's validation falls are mostly on rough ground, which low_level_sim_robust's
# randomization does not hold.
PREDICTED_ROUGH_GENTLE_SLOW_GAIT_RECIPE = dataclasses.replace(
    PREDICTED_ROBUST_GENTLE_SLOW_GAIT_RECIPE, randomization_from="results/checkpoints/low_level_sim_rough")
# The same with the initial estimator frozen: fitted in the rough randomization, the estimator's
# error on fresh rollouts stayed at 0.012 (0.004 in the robust one) and on level ground it rose
# from 0.0007 to 0.0097 (tools/grf_estimator_terrain_error.py), while its falls rose from 2 to 15.
PREDICTED_ROUGH_FROZEN_SLOW_GAIT_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_GENTLE_SLOW_GAIT_RECIPE, freeze_estimator=True)
# Frozen, it fell 6 times (all rough) against 15; the same at the full fine-tune learning rate for
# 2 M steps (the sim rough recipe's budget, which took the sim policy's rough falls from 5 to 2).
PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE = PredictedRobustRecipe(
    init_folder="results/checkpoints/low_level_predicted_slow_gait_s3",
    randomization_from="results/checkpoints/low_level_sim_rough", freeze_estimator=True)
# The same fine-tune of the lead recipe's seed 3 (the best frequency tracking of the curriculum
# seeds, but 11 validation falls in 40 episodes per set): frozen and at the full learning rate, the
# rough fine-tune took the slow-gait seed 3 from 11 to 5 falls in 100 episodes per set and improved
# its tracking, so it may keep the lead's tracking and lose its falls. Declared before its run;
# scored by the 100-episode rule of results/tables/low_level_selection_predicted_100ep.md.
PREDICTED_ROUGH_FROZEN_FULL_LEAD_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, init_folder="results/checkpoints/low_level_predicted_lead_s3")
# It tracked better but fell 8 times against the shipped policy's 6 (100 episodes per set,
# results/tables/low_level_selection_predicted_100ep_lead.md); every fall of both was on rough
# ground but one. A second rough stage: the shipped policy (the first stage's winner) fine-tuned
# again by the same recipe for 2 M more steps, to see whether more rough-ground experience takes
# its rough falls further down (the sim policy's took 5 -> 2 in one stage). Declared before its
# run; scored by the same 100-episode rule against the shipped policy.
PREDICTED_ROUGH_SECOND_STAGE_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE,
    init_folder="results/checkpoints/low_level_predicted_slow_gait_rough_frozen_full_s3")
# It fell 9 times against 6 (wide 4, rough 5) while its deviations fell (median 0.050 Hz against
# 0.068). Neither candidate's task had a fall penalty: a fall cost only the rewards it cut off, about
# 7 in this reward's units (0.074 per control step, gamma 0.99; the shipped run's progress.csv), and
# falls are rare (6 in 400 validation episodes), so they weigh little in PPO's gradient. The shipped
# recipe with one change, a fall penalty of -10 (about 1.4 times that cut-off value): the same initial
# policy, seed, randomization, frozen estimator and budget, so the table measures the penalty alone.
# Declared before its run; scored by the same 100-episode rule against the shipped policy.
PREDICTED_ROUGH_FALL_PENALTY_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, fall_penalty=-10.0)
# It fell 17 times against 6 (all rough; results/tables/low_level_selection_predicted_100ep_fall_penalty.md).
# Diagnosis on validation data (`tools/swing_clearance.py`, results/tables/low_level_swing_clearance.md;
# `robustness --policy predicted --randomization rough --seed 1`, the validation seed): the shipped
# policy's 6 rough falls are all tilts on bumps of 3.1-4.0 cm, 5 of them at 3.5-4.0 Hz, and on the
# flat floor its front feet swing only 3.5-3.7 cm high at 3.75 Hz (4.2-4.5 at 3.25 Hz; its hind feet
# 8-10 cm) against the prior's 7 cm, so a front foot clears less than the tallest bumps. (The shipped
# sim policy's front feet swing 7 cm at 3.75 Hz and it still falls on rough ground, untrained for it:
# clearance is a suspect, not a proven cause.) The shipped recipe with one
# change, the prior's front swing apex raised by 3 cm to 0.10 m (hind feet unchanged): the same
# initial policy, seed, randomization, frozen estimator and budget. Declared before its run; scored
# by the same 100-episode rule against the shipped policy.
PREDICTED_ROUGH_HIGH_SWING_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, prior_swing_height_m=(0.10, 0.07))
# It fell 7 times against 6 (results/tables/low_level_selection_predicted_100ep_high_swing.md). Five
# recipes have now been scored against the shipped one by the 100-episode rule (6 to 17 falls), each
# in one run of one fine-tune seed, and nobody knows how many of those falls are the seed's. The
# shipped recipe itself with another fine-tune seed (4 instead of 3; the same initial policy,
# randomization, frozen estimator and budget): a measurement of the fine-tune's seed spread, not a
# candidate (choosing the better of two seeds would choose a seed, not a recipe). Declared before its
# run; scored by the same 100-episode rule in one run with the shipped policy.
PREDICTED_ROUGH_FROZEN_FULL_SEED4_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, seed=4)
# Seed 4 fell 11 times against seed 3's 5 (results/tables/low_level_selection_predicted_100ep_seed4.md),
# so a candidate now runs with both fine-tune seeds and is compared with both of the shipped
# recipe's (docs/protocols.md). The rough falls are tilts on bumps that a front foot clears by less
# than their height; raising the prior's swing apex did not change the falls (7 against 6). The
# task's r_Phase weighs swing load by sin phi, which vanishes near lift-off and touchdown, so a
# foot that catches a bump early or late in its swing costs almost nothing. The shipped recipe with
# one change, the swing-contact cost (`rewards.cost_swing_contact`: any foot on the ground in swing
# costs alike) at -0.5: a probe fine-tune at -1.0 logged 0.0070 per control step over its first two
# rollouts in this randomization (0.35 feet in swing contact on average), so -0.5 costs about 0.0035,
# the size of the swing half of r_Phase there (0.0030); a quarter of the -2 that, in the slow-gait
# probes of a sim-G policy trained from scratch, made its frequency tracking worse (README, the
# slow-gait recipe), since here it only fine-tunes a walking policy. Declared before its runs; seeds 3 and 4 are scored by the
# 100-episode rule in one run with the shipped recipe's seeds 3 (shipped) and 4.
PREDICTED_ROUGH_SWING_CONTACT_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, swing_contact=-0.5)
PREDICTED_ROUGH_SWING_CONTACT_SEED4_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_SWING_CONTACT_RECIPE, seed=4)
# Seeds 3 and 4 fell 9 and 5 times (14) against the shipped recipe's 5 and 11 (16), a difference
# smaller than either recipe's own seed spread, while both tracked better than both of the shipped
# recipe's seeds (results/tables/low_level_selection_predicted_100ep_swing_contact.md). No
# two-seed shipping rule had been declared, so nothing ships; docs/protocols.md now declares one
# for later comparisons (fewer falls over both seeds by more than the larger seed spread).
# The first recipe compared under that rule, declared before its runs: the same at -1.0 (the probe's
# value, about twice r_Phase's swing half in this randomization). At -0.5 the tracking improved on
# both seeds and seed 4's falls halved, so the dose is the open question. Seeds 3 and 4 are scored
# in one run with the shipped recipe's seeds 3 and 4; it ships only if its falls over both seeds
# are fewer by more than the larger seed spread (docs/protocols.md).
PREDICTED_ROUGH_SWING_CONTACT_STRONG_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, swing_contact=-1.0)
PREDICTED_ROUGH_SWING_CONTACT_STRONG_SEED4_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_SWING_CONTACT_STRONG_RECIPE, seed=4)
# Seeds 3 and 4 fell 19 and 5 times (all rough; 24 against the shipped recipe's 16), and seed 4
# stepped at the wrong frequency at one validation frequency (0.284 Hz): the shipped recipe stays
# (results/tables/low_level_selection_predicted_100ep_swing_strong.md).
# Harder ground, declared before its runs: the shipped recipe with the rough ground's bumps drawn
# at 2-6 cm peak to peak instead of 0-5 cm. The shipped policy's validation rough falls are tilts
# on bumps of 3.1-4.0 cm (results/tables/low_level_swing_clearance.md; the validation draws are
# 0-4 cm), and a uniform 0-5 cm draw puts only a fifth of the training episodes above 4 cm; every
# change to how the policy walks (swing apex, swing contact, fall penalty) fell as often or more.
# Seeds 3 and 4, scored in one run with the shipped recipe's seeds 3 and 4 by the two-seed rule
# (docs/protocols.md).
PREDICTED_ROUGH_HARD_GROUND_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, rough_height_range_m=(0.02, 0.06))
PREDICTED_ROUGH_HARD_GROUND_SEED4_RECIPE = dataclasses.replace(PREDICTED_ROUGH_HARD_GROUND_RECIPE, seed=4)
# Seeds 3 and 4 fell 2 and 16 times (18 against the shipped recipe's 16; a spread of 14), tracking
# better than both shipped seeds: the shipped recipe stays
# (results/tables/low_level_selection_predicted_100ep_hard_ground.md).
# The recipe, not a seed (declared before their runs): over the four recipes run with two fine-tune
# seeds, the seed moved the total falls by 4-14, more than any recipe change did, so two seeds
# cannot tell the hard-ground recipe (2 + 16) from the shipped one (5 + 11). Both with fine-tune
# seeds 5 and 6, scored in one run by the 100-episode rule and judged by the four-seed rule of
# docs/protocols.md (the shipped recipe's seeds 5 and 6 are also a measurement of its seed spread).
PREDICTED_ROUGH_FROZEN_FULL_SEED5_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, seed=5)
PREDICTED_ROUGH_FROZEN_FULL_SEED6_RECIPE = dataclasses.replace(
    PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, seed=6)
PREDICTED_ROUGH_HARD_GROUND_SEED5_RECIPE = dataclasses.replace(PREDICTED_ROUGH_HARD_GROUND_RECIPE, seed=5)
PREDICTED_ROUGH_HARD_GROUND_SEED6_RECIPE = dataclasses.replace(PREDICTED_ROUGH_HARD_GROUND_RECIPE, seed=6)
# Over seeds 3-6 the shipped recipe fell 5 / 11 / 7 / 2 times, hard ground 2 / 16 / 5 / 6: the
# shipped recipe stays (results/tables/low_level_four_seed_rule.md).
# The rough ground from the first step (declared before its runs; docs/protocols.md): every fine-tune
# of a flat-trained policy left the rough-ground falls to its seed, so stage 1 trains the sim policy
# from scratch in the rough randomization (low_level.ROUGH_SLOW_GAIT_RECIPE, shipped as
# low_level_sim_rough_slow_gait_s3) and stage 2 moves it to predicted G in the same randomization:
# 2 M steps (the shipped rough fine-tune's budget) at rho = 1 with the shipped policy's estimator
# frozen (an estimator fitted in the rough randomization blurs, tools/grf_estimator_terrain_error.py).
# Screened with one seed against the shipped recipe's four (the screening rule of docs/protocols.md).
PREDICTED_FROM_SCRATCH_ROUGH_RECIPE = PredictedRobustRecipe(
    init_folder="results/checkpoints/low_level_sim_rough_slow_gait_s3",
    estimator_from="results/checkpoints/low_level_predicted_slow_gait_s3",
    randomization_from="results/checkpoints/low_level_sim_rough", freeze_estimator=True, seed=3)
# Its 22 falls against 5 came with an estimator fitted to another policy's gait (held-out MSE 0.027
# against the shipped policy's 0.013), so the from-scratch chain with its own estimator (declared
# before its runs; docs/protocols.md), a one-seed screen by the same rule. Stage A: the standard
# predicted curriculum on low_level_sim_rough_slow_gait_s3 (init_dir adds the _s3), trained on flat
# ground in the flat slow-gait sim policy's training randomization (that of low_level_sim_slow_gait_s3,
# the one PREDICTED_SLOW_GAIT_RECIPE's seed 3 trained in), so that the estimator is fitted to this
# policy's own gait; 3 M steps instead of the recipe's 4 M so that it fits in the session (rho still
# reaches 1 after about 2 M steps). Ships as low_level_predicted_from_scratch_own_s3.
PREDICTED_FROM_SCRATCH_OWN_RECIPE = dataclasses.replace(
    PREDICTED_SLOW_GAIT_RECIPE, init_folder="results/checkpoints/low_level_sim_rough_slow_gait",
    seed=3, total_steps=3_000_000, randomization_from="results/checkpoints/low_level_sim_slow_gait_s3")
# Stage B: PREDICTED_FROM_SCRATCH_ROUGH_RECIPE on stage A with stage A's own estimator, frozen (2 M
# steps at rho = 1 in the rough randomization). Ships as low_level_predicted_from_scratch_own_rough_s3.
PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE = dataclasses.replace(
    PREDICTED_FROM_SCRATCH_ROUGH_RECIPE, init_folder="results/checkpoints/low_level_predicted_from_scratch_own_s3",
    estimator_from=None)
# Its one seed fell 3 times against the screen's bound of 2 (the shipped policy 5): a near miss, so
# the follow-up (declared before its runs; docs/protocols.md): fine-tune seeds 4-6 of the same chain,
# each from the same sim policy low_level_sim_rough_slow_gait_s3 (init_seed 3, as the four-seed
# rule's seeds 5 and 6 were fine-tune seeds of one initial policy), with exactly seed 3's recipe but
# the seed (stage A kept at 3 M steps so that seed 3's row counts), judged with seed 3 by the
# four-seed rule. Stage A ships as low_level_predicted_from_scratch_own_sS, stage B (its own stage-A
# estimator frozen) as low_level_predicted_from_scratch_own_rough_sS.
PREDICTED_FROM_SCRATCH_OWN_SEED4_RECIPE = dataclasses.replace(PREDICTED_FROM_SCRATCH_OWN_RECIPE, seed=4, init_seed=3)
PREDICTED_FROM_SCRATCH_OWN_SEED5_RECIPE = dataclasses.replace(PREDICTED_FROM_SCRATCH_OWN_RECIPE, seed=5, init_seed=3)
PREDICTED_FROM_SCRATCH_OWN_SEED6_RECIPE = dataclasses.replace(PREDICTED_FROM_SCRATCH_OWN_RECIPE, seed=6, init_seed=3)
PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEED4_RECIPE = dataclasses.replace(
    PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE, seed=4,
    init_folder="results/checkpoints/low_level_predicted_from_scratch_own_s4")
PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEED5_RECIPE = dataclasses.replace(
    PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE, seed=5,
    init_folder="results/checkpoints/low_level_predicted_from_scratch_own_s5")
PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEED6_RECIPE = dataclasses.replace(
    PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE, seed=6,
    init_folder="results/checkpoints/low_level_predicted_from_scratch_own_s6")
# Seed 4 fell 26 times (seed 3: 3), past the declared early stop (seeds 4-6 at most 6 in total):
# seeds 5 and 6 were not trained, the direction is closed and the shipped recipe stays
# (results/tables/low_level_four_seed_rule_from_scratch_own.md).


# The prior's swing apexes of every policy trained before the field existed (its default).
_DEFAULT_SWING = TaskConfig().prior_swing_height_m


def train_robust_recipe(recipe: PredictedRobustRecipe, out_dir, progress_bar: bool = True,
                        final_eval: bool = True, **machine) -> dict:
    """Runs the fine-tune of a `PredictedRobustRecipe` into out_dir (`machine`: n_threads,
    torch_threads); ship it with `ship_run`. Returns the run's sidecar."""
    from mw_lib import REPO_ROOT

    return fine_tune("predicted", recipe.init_dir(), out_dir,
                     recipe.ppo_config(progress_bar=progress_bar, **machine), final_eval=final_eval,
                     randomization_from=REPO_ROOT / recipe.randomization_from,
                     estimator_from=recipe.estimator_dir(), quiet=not progress_bar,
                     freeze_estimator=recipe.freeze_estimator,
                     fall_penalty=recipe.fall_penalty or None,
                     prior_swing_height_m=recipe.prior_swing_height_m,
                     swing_contact=recipe.swing_contact or None,
                     rough_height_range_m=recipe.rough_height_range_m)


# Robots and seconds of the held-out rollouts on which the final estimator's MSE is measured.
_HELDOUT_ENVS = 16
_HELDOUT_SECONDS = 5.0
_HELDOUT_SEED = 12345


def heldout_dataset(policy, estimator, lead_s: float) -> dict:
    """The held-out rollouts every estimator's MSE is reported on (`collect_dataset` with
    _HELDOUT_ENVS robots x _HELDOUT_SECONDS, seed _HELDOUT_SEED, `estimator` feeding the
    oscillators at rho = 1, the target `lead_s` after each reading)."""
    return collect_dataset(policy, n_envs=_HELDOUT_ENVS, seconds=_HELDOUT_SECONDS, seed=_HELDOUT_SEED,
                           history_steps=estimator.history_steps,
                           contact_threshold_n=estimator.contact_threshold_n, estimator=estimator,
                           target_lead_s=lead_s)


class GrfCurriculumCallback(BaseCallback):
    """Trains the GRF estimator on each rollout and raises rho = iteration / N (paper eq. 8).

    During a rollout it records, every control step, the estimator inputs the environments' core
    computed and the simulated G of the same reading; at the rollout's end it fits `estimator`
    (the trainer's copy) on them, sets rho = rho_schedule(iteration, n_iterations) and sends the
    weights and rho to the environments. All environments live in one process here
    (`PhaseTrackingVecEnv`), so sending is `core.grf_estimator.set_state(...)` on the core that
    steps the physics, which holds its own copy of the estimator (as a worker process would).
    """

    def __init__(self, estimator: GrfEstimator, task, n_iterations: int, verbose: int = 0,
                 rho_fixed: float | None = None, fit: bool = True):
        super().__init__(verbose)
        self.estimator = estimator
        # fit=False (a fine-tune with a frozen estimator): each rollout's MSE is still measured
        # and logged, the weights are never changed.
        self.fit = bool(fit)
        self.task = task
        self.n_iterations = int(n_iterations)
        # A fine-tune after the curriculum (`fine_tune`'s estimator_from) holds rho here instead.
        self.rho_fixed = None if rho_fixed is None else float(rho_fixed)
        self.iteration = 0
        self.history: list = []
        self._inputs: list = []
        self._targets: list = []

    @property
    def rho(self) -> float:
        """Returns the estimator's weight in the mixture for the current iteration."""
        if self.rho_fixed is not None:
            return self.rho_fixed
        return osc.rho_schedule(self.iteration, self.n_iterations)

    def send_weights(self) -> None:
        """Copies the estimator's weights and the current rho into the environments' core."""
        core = self.task.core
        if core.grf_estimator is None or core.grf_estimator is self.estimator:
            core.set_grf_estimator(GrfEstimator(self.estimator.config))
        core.grf_estimator.set_state(self.estimator.state())
        core.rho = self.rho

    def _on_training_start(self) -> None:
        self.send_weights()

    def _on_rollout_start(self) -> None:
        self._inputs, self._targets = [], []

    def _on_step(self) -> bool:
        core = self.task.core
        self._inputs.append(core.grf_inputs.copy())
        # The target: G_sim target_lead_s after the reading, within the control step just taken.
        self._targets.append(lead_target(core.grf_target, self.task.substep_grf_sim,
                                         self.estimator.config.target_lead_s))
        return True

    def _on_rollout_end(self) -> None:
        x = np.concatenate(self._inputs)
        y = np.concatenate(self._targets)
        self._inputs, self._targets = [], []
        if self.fit:
            stats = self.estimator.fit(x, y)
        else:
            mse = self.estimator.mse(x, y)
            stats = {"mse_before": mse, "mse_after": mse, "train_loss_last_epoch": None}
        row = {"iteration": self.iteration, "rho": self.rho, "samples": len(x), **stats}
        self.iteration += 1
        self.send_weights()
        row["rho_next"] = self.rho
        self.history.append(row)
        for key in ("rho", "mse_before", "mse_after"):
            self.logger.record(f"estimator/{key}", row[key])


def _lr_schedule(lr0: float, lr1: float):
    return lambda progress: lr1 + (lr0 - lr1) * progress


def _init_task_config(init: Path) -> tuple[TaskConfig, dict]:
    """Returns the initial policy's task config (TaskConfig() for a periodic checkpoint) and sidecar."""
    from mw_lib.policies.low_level import task_config_from_dict

    sidecar_path = init / "policy.json"
    if sidecar_path.exists():
        sidecar = json.loads(sidecar_path.read_text())
        return task_config_from_dict(sidecar["task_config"]), sidecar
    return TaskConfig(), {}


def fine_tune_command(source: str, init, out_dir, ppo_cfg: PPOConfig, estimator_cfg=None,
                      rho_iterations: int | None = None, randomization_from=None,
                      estimator_from=None, freeze_estimator: bool = False,
                      fall_penalty: float | None = None,
                      prior_swing_height_m: tuple | None = None,
                      swing_contact: float | None = None,
                      rough_height_range_m: tuple | None = None) -> str:
    """The `python -m mw_lib train-grf` command that reproduces a fine-tune: every PPO (and
    estimator) field that differs from the command's defaults, paths relative to the repository."""
    from mw_lib.commands._common import command_path, config_flags

    parts = ["python -m mw_lib train-grf", f"--source {source}", f"--init {command_path(init)}",
             f"--out {command_path(out_dir)}"]
    parts += config_flags(ppo_cfg, FINE_TUNE_PPO)
    if estimator_cfg is not None and estimator_from is None:
        parts += config_flags(estimator_cfg, EstimatorConfig(), prefix="estimator-")
    if estimator_from is not None:
        parts.append(f"--estimator-from {command_path(estimator_from)}")
    if freeze_estimator:
        parts.append("--freeze-estimator")
    if fall_penalty is not None:
        parts.append(f"--fall-penalty {fall_penalty:g}")
    if prior_swing_height_m is not None:
        parts.append("--prior-swing-height " + " ".join(f"{h:g}" for h in prior_swing_height_m))
    if swing_contact is not None:
        parts.append(f"--swing-contact {swing_contact:g}")
    if rough_height_range_m is not None:
        parts.append("--rough-height-range " + " ".join(f"{h:g}" for h in rough_height_range_m))
    if rho_iterations:
        parts.append(f"--rho-iterations {rho_iterations}")
    if randomization_from is not None:
        parts.append(f"--randomization-from {command_path(randomization_from)}")
    return " ".join(parts)


def fine_tune(source: str, init, out_dir, ppo_cfg: PPOConfig = FINE_TUNE_PPO,
              estimator_cfg: EstimatorConfig = EstimatorConfig(), rho_iterations: int | None = None,
              final_eval: bool = True, final_eval_seconds: float = 20.0, quiet: bool = False,
              randomization_from=None, estimator_from=None, freeze_estimator: bool = False,
              fall_penalty: float | None = None, prior_swing_height_m: tuple | None = None,
              swing_contact: float | None = None, rough_height_range_m: tuple | None = None) -> dict:
    """Fine-tunes the policy in `init` with G source `source`; returns the sidecar (policy.json).

    The task config is the initial policy's, with the G source set and, when `randomization_from`
    names a policy folder, that policy's randomization (`randomization_of`).

    `rho_iterations` is N in rho = iteration / N (default: the run's number of PPO iterations,
    so rho rises from 0 to (N - 1) / N over the run and the shipped policy runs at rho = 1).

    `estimator_from` (source 'predicted'): a folder with a trained GRF estimator (usually `init`,
    a predicted-G policy whose curriculum is done). The run then starts from that estimator (its
    config; `estimator_cfg` is not used) and holds rho = 1 throughout: a fine-tune in the
    deployment setting, e.g. in a harder randomization after the curriculum, not with it (the
    lead recipe trained with the rough randomization from the start fell more, docs/protocols.md).
    The estimator is still fitted on every rollout, as in the curriculum, unless
    `freeze_estimator` (with `estimator_from` only): then its weights stay those it starts with
    and only its MSE on each rollout is recorded (fitting it in the rough randomization blurred
    it on level ground too: `tools/grf_estimator_terrain_error.py`).

    `fall_penalty` (<= 0), when given, replaces the task config's `fall_penalty`: a reward added
    once when an episode ends in a fall (the policies shipped before issue 18's fall-penalty
    fine-tune trained without one). `prior_swing_height_m` ((front, hind) m), when given, replaces
    the task config's gait-prior swing apex (0.07 m for every policy before issue 18's high-swing
    fine-tune); the policy keeps it, so it walks with that prior wherever it is loaded.
    `swing_contact` (<= 0), when given, replaces the reward's `RewardConfig.swing_contact` (the
    cost of any foot on the ground in swing; 0 for every policy before issue 18's swing-contact
    fine-tune). `rough_height_range_m` ((low, high) m), when given, replaces the randomization's
    rough-ground range (after `randomization_from`'s is taken).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from mw_lib.errors import CheckpointError
    from mw_lib.tasks.vec_env import PhaseTrackingVecEnv
    from mw_lib.training.low_level import _make_callbacks

    if source not in ("predicted", "constant", "sim"):
        raise ValueError(f"source must be 'predicted', 'constant' or 'sim', got {source!r}")
    init, out_dir = Path(init), Path(out_dir)
    for name in ("policy.zip", "vecnormalize.pkl"):
        if not (init / name).exists():
            raise CheckpointError(f"initial policy folder {init} lacks {name}")
    if swing_contact is not None and not swing_contact <= 0.0:
        raise ValueError(f"swing_contact is a cost scale (<= 0), got {swing_contact}")
    if freeze_estimator and estimator_from is None:
        raise ValueError("freeze_estimator needs estimator_from (a trained estimator to hold)")
    if estimator_from is not None:
        if source != "predicted":
            raise ValueError(f"estimator_from needs source 'predicted', got {source!r}")
        if rho_iterations is not None:
            raise ValueError("estimator_from holds rho = 1; rho_iterations must be None")
        start_estimator = GrfEstimator.load(estimator_from)  # names a missing file clearly
        estimator_cfg = start_estimator.config
    out_dir.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    init_cfg, init_sidecar = _init_task_config(init)
    task_cfg = dataclasses.replace(init_cfg, grf_source=source)
    if randomization_from is not None:
        task_cfg = dataclasses.replace(task_cfg, randomization=randomization_of(randomization_from))
    if rough_height_range_m is not None:  # DomainRandomization checks the range
        task_cfg = dataclasses.replace(task_cfg, randomization=dataclasses.replace(
            task_cfg.randomization, rough_height_range_m=tuple(float(h) for h in rough_height_range_m)))
    if fall_penalty is not None:
        task_cfg = dataclasses.replace(task_cfg, fall_penalty=float(fall_penalty))  # checks the sign
    if prior_swing_height_m is not None:
        task_cfg = dataclasses.replace(task_cfg, prior_swing_height_m=tuple(prior_swing_height_m))
    if swing_contact is not None:
        task_cfg = dataclasses.replace(task_cfg, reward=dataclasses.replace(
            task_cfg.reward, swing_contact=float(swing_contact)))
    torch.manual_seed(ppo_cfg.seed)
    torch.set_num_threads(ppo_cfg.torch_threads)
    env = PhaseTrackingVecEnv(ppo_cfg.n_envs, task_cfg, seed=ppo_cfg.seed, n_threads=ppo_cfg.n_threads)
    venv = VecNormalize.load(str(init / "vecnormalize.pkl"), env)
    venv.training, venv.norm_reward = True, True
    lr = _lr_schedule(ppo_cfg.learning_rate, ppo_cfg.learning_rate_final)
    model = PPO.load(init / "policy.zip", env=venv, device="cpu",
                     custom_objects={"learning_rate": lr, "lr_schedule": lr,
                                     "clip_range": ppo_cfg.clip_range},
                     n_steps=ppo_cfg.n_steps, batch_size=ppo_cfg.batch_size,
                     n_epochs=ppo_cfg.n_epochs, target_kl=ppo_cfg.target_kl, seed=ppo_cfg.seed)
    model.set_random_seed(ppo_cfg.seed)
    formats = ["csv", "tensorboard"] if quiet else ["stdout", "csv", "tensorboard"]
    model.set_logger(configure(str(out_dir / "tensorboard"), formats))
    callbacks = [_make_callbacks(ppo_cfg, task_cfg, out_dir, env)]
    n_iterations = math.ceil(ppo_cfg.total_steps / (ppo_cfg.n_envs * ppo_cfg.n_steps))
    curriculum = None
    if source == "predicted":
        if estimator_from is None:
            curriculum = GrfCurriculumCallback(GrfEstimator(estimator_cfg), env.task,
                                               rho_iterations or n_iterations)
        else:
            curriculum = GrfCurriculumCallback(start_estimator, env.task, n_iterations, rho_fixed=1.0,
                                               fit=not freeze_estimator)
        callbacks.append(curriculum)
    start = time.time()
    model.learn(total_timesteps=ppo_cfg.total_steps, callback=CallbackList(callbacks),
                progress_bar=ppo_cfg.progress_bar, reset_num_timesteps=True)
    wall = time.time() - start
    model.save(out_dir / "policy.zip")
    venv.save(str(out_dir / "vecnormalize.pkl"))
    sidecar = {
        **run_record("low_level_phase_tracker", ppo_cfg, task_cfg, commit, model.num_timesteps, wall),
        "grf_source": source,
        "fine_tuned_from": {"folder": str(init), "git_commit": init_sidecar.get("git_commit"),
                            "env_steps": init_sidecar.get("env_steps")},
        "ppo_iterations": n_iterations,
        "command": fine_tune_command(source, init, out_dir, ppo_cfg, estimator_cfg if source == "predicted"
                                     else None, rho_iterations, randomization_from, estimator_from,
                                     freeze_estimator, fall_penalty, prior_swing_height_m,
                                     swing_contact, rough_height_range_m),
    }
    from mw_lib.commands._common import command_path

    if randomization_from is not None:
        sidecar["randomization_from"] = command_path(randomization_from)
    if estimator_from is not None:
        sidecar["estimator_from"] = command_path(estimator_from)
        sidecar["rho_fixed"] = 1.0
        sidecar["estimator_frozen"] = bool(freeze_estimator)
    from mw_lib.policies.low_level import LowLevelPolicy

    policy = LowLevelPolicy.from_model(model, venv, task_cfg)
    if curriculum is not None:
        estimator = curriculum.estimator
        policy.grf_estimator = estimator
        sidecar["estimator_config"] = config_to_dict(estimator_cfg)
        sidecar["rho_iterations"] = None if curriculum.rho_fixed is not None else curriculum.n_iterations
        sidecar["curriculum"] = curriculum.history
        heldout = heldout_dataset(policy, estimator, estimator.config.target_lead_s)
        sidecar["estimator_heldout_mse"] = estimator.mse(heldout["inputs"], heldout["targets"])
        sidecar["estimator_heldout_mse_same_reading"] = estimator.mse(heldout["inputs"], heldout["targets_now"])
        sidecar["estimator_heldout"] = {"n_envs": _HELDOUT_ENVS, "seconds": _HELDOUT_SECONDS,
                                        "seed": _HELDOUT_SEED, "rho": 1.0,
                                        "samples": len(heldout["targets"])}
        estimator.save(out_dir, extra={"trained_with_policy": str(out_dir),
                                       "heldout_mse": sidecar["estimator_heldout_mse"]})
    if final_eval:
        from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking

        sidecar["final_metrics"] = evaluate_frequency_tracking(
            policy, seconds=final_eval_seconds, warmup_s=3.0, grf_source=source, with_traces=False)
    (out_dir / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return sidecar


def train_recipe(recipe: PredictedRecipe, out_dir, progress_bar: bool = True, **machine) -> dict:
    """Runs the fine-tune of `recipe` into out_dir (`machine`: n_threads, torch_threads), then its
    estimator refit if it has one; the final policy is the recipe's (the estimator is only saved
    at the end, so no periodic checkpoint is a candidate). Ship it with `ship_run`. Returns the
    run's sidecar."""
    from mw_lib import REPO_ROOT

    side = fine_tune("predicted", recipe.init_dir(), out_dir,
                     recipe.ppo_config(progress_bar=progress_bar, **machine),
                     estimator_cfg=recipe.estimator_config(), rho_iterations=recipe.rho_iterations,
                     randomization_from=(None if recipe.randomization_from is None
                                         else REPO_ROOT / recipe.randomization_from))
    if recipe.estimator_refit is not None:
        side = refit_into(out_dir, out_dir, recipe.estimator_refit)
    return side


def refit_estimator(policy, refit: EstimatorRefit):
    """Fits a new GRF estimator for a predicted-G `policy` (a `LowLevelPolicy` with its
    `grf_estimator`); returns (estimator, record).

    Why: the curriculum's estimator is trained on G_sim of the very reading it sees, but its output
    is held over the five physics steps that follow, so the oscillators get the load 2-10 ms late;
    the feedback then slows them (docs/protocols.md, the GRF estimator's lead). The data are
    rollouts of the policy in its training distribution with its own estimator feeding the
    oscillators (rho = 1: the deployment setting), the target G_sim `refit.lead_s` after each
    reading (`lead_target`). The new estimator has the curriculum estimator's architecture and
    inputs and starts from new weights (seed `refit.seed`)."""
    old = policy.grf_estimator
    if old is None:
        raise ValueError("refit_estimator needs a predicted-G policy with its grf_estimator")
    t0 = time.time()
    data = collect_dataset(policy, n_envs=refit.n_envs, seconds=refit.seconds, seed=refit.seed,
                           history_steps=old.history_steps, contact_threshold_n=old.contact_threshold_n,
                           estimator=old, target_lead_s=refit.lead_s)
    cfg = dataclasses.replace(old.config, target_lead_s=refit.lead_s, epochs=refit.epochs, seed=refit.seed)
    est = GrfEstimator(cfg)
    stats = est.fit(data["inputs"], data["targets"])
    heldout = heldout_dataset(policy, old, refit.lead_s)
    record = {"refit": config_to_dict(refit), "samples": int(len(data["targets"])),
              "fit": stats, "wall_time_s": time.time() - t0,
              "heldout": {"n_envs": _HELDOUT_ENVS, "seconds": _HELDOUT_SECONDS, "seed": _HELDOUT_SEED,
                          "mse_lead_target": est.mse(heldout["inputs"], heldout["targets"]),
                          "mse_same_reading": est.mse(heldout["inputs"], heldout["targets_now"]),
                          "curriculum_estimator_mse_lead_target": old.mse(heldout["inputs"], heldout["targets"]),
                          "curriculum_estimator_mse_same_reading": old.mse(heldout["inputs"], heldout["targets_now"])}}
    return est, record


def refit_into(policy_folder, dest, refit: EstimatorRefit) -> dict:
    """Refits the estimator of the predicted-G policy in `policy_folder` (`refit_estimator`) and
    writes the policy with the new estimator to `dest` (which may be the same folder; the
    curriculum's estimator is kept there as `curriculum_estimator/`). Returns the new sidecar,
    with the refit recorded under `estimator_refit`."""
    import shutil

    from mw_lib.policies.grf_estimator import ESTIMATOR_FILE, ESTIMATOR_SIDECAR
    from mw_lib.policies.registry import load_low_level

    policy_folder, dest = Path(policy_folder), Path(dest)
    policy = load_low_level("predicted", folder=policy_folder)
    est, record = refit_estimator(policy, refit)
    record["git_commit"] = git_commit()
    if dest.resolve() != policy_folder.resolve():
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(policy_folder, dest)
    keep = dest / "curriculum_estimator"
    if not keep.exists():
        keep.mkdir()
        for name in (ESTIMATOR_FILE, ESTIMATOR_SIDECAR):
            shutil.copy2(dest / name, keep / name)
    side = json.loads((dest / "policy.json").read_text())
    side.setdefault("curriculum_estimator_config", side.get("estimator_config"))
    side["estimator_config"] = config_to_dict(est.config)
    side["estimator_refit"] = record
    side["estimator_heldout_mse"] = record["heldout"]["mse_lead_target"]
    est.save(dest, extra={"trained_with_policy": str(dest), "refit": record})
    (dest / "policy.json").write_text(json.dumps(side, indent=2, default=float))
    return side


def ship_run(run_dir, dest, recipe) -> dict:
    """Copies a finished run of `recipe` (a `PredictedRecipe` or a `PredictedRobustRecipe`:
    policy, normalizer, estimator, sidecar, and the SB3 log as progress.csv) to `dest`
    (replacing it) and records the recipe and its class in the sidecar. The run must be the
    recipe's: the same PPO config (thread counts and progress bar aside), rho schedule (or rho
    held at 1 from the initial estimator), initial policy and randomization. Returns the shipped
    sidecar."""
    import shutil

    from mw_lib.policies.grf_estimator import ESTIMATOR_FILE, ESTIMATOR_SIDECAR
    from mw_lib.training.low_level import ship

    run_dir, dest = Path(run_dir), Path(dest)
    side = json.loads((run_dir / "policy.json").read_text())
    machine = {k: side["ppo_config"][k] for k in ("n_threads", "torch_threads", "progress_bar")}
    want = config_to_dict(recipe.ppo_config(**machine))
    init_name = Path(side["fine_tuned_from"]["folder"]).name
    common = (("PPO config", side["ppo_config"] == want),
              ("G source", side.get("grf_source") == "predicted"),
              ("initial policy", init_name == recipe.init_dir().name),
              ("task randomization", recipe.randomization_from is None
               or side["task_config"]["randomization"]
               == json.loads(json.dumps(config_to_dict(recipe.randomization())))))
    if isinstance(recipe, PredictedRobustRecipe):
        own = (("initial estimator", Path(side.get("estimator_from") or "").name == recipe.estimator_dir().name),
               ("rho", side.get("rho_fixed") == 1.0),
               ("estimator freezing", bool(side.get("estimator_frozen", False)) == recipe.freeze_estimator),
               ("fall penalty", side["task_config"].get("fall_penalty", 0.0) == recipe.fall_penalty),
               ("prior swing height", tuple(side["task_config"].get("prior_swing_height_m", _DEFAULT_SWING))
                == tuple(recipe.prior_swing_height_m or _DEFAULT_SWING)),
               ("swing-contact cost", side["task_config"]["reward"].get("swing_contact", 0.0)
                == recipe.swing_contact))
    else:
        own = (("rho schedule", side.get("rho_iterations") == recipe.rho_iterations),
               # Sidecars written before the target lead existed lack it (it was 0).
               ("estimator config", {"target_lead_s": 0.0, **side.get("curriculum_estimator_config",
                                                                      side.get("estimator_config", {}))}
                == config_to_dict(recipe.estimator_config())),
               ("estimator refit", (side.get("estimator_refit") or {}).get("refit")
                == (None if recipe.estimator_refit is None else config_to_dict(recipe.estimator_refit))))
    problems = [name for name, ok in common + own if not ok]
    kind = type(recipe).__name__
    if problems:
        raise ValueError(f"{run_dir} was not trained with this recipe: its {', '.join(problems)} differ")
    if dest.exists():
        shutil.rmtree(dest)
    ship(run_dir, dest)  # policy, normalizer, sidecar, progress.csv
    for name in (ESTIMATOR_FILE, ESTIMATOR_SIDECAR):
        shutil.copy2(run_dir / name, dest / name)
    if (run_dir / "curriculum_estimator").exists():  # a refit run keeps the curriculum's estimator
        shutil.copytree(run_dir / "curriculum_estimator", dest / "curriculum_estimator")
    side["recipe"] = config_to_dict(recipe)
    side["recipe_class"] = kind
    train = "train_robust_recipe" if kind == "PredictedRobustRecipe" else "train_recipe"
    side["command"] = side["command"].split("  #")[0] + f"  # mw_lib.training.grf.{kind}: {train}, then ship_run"
    (dest / "policy.json").write_text(json.dumps(side, indent=2, default=float))
    return side


def main(argv=None) -> int:
    """`python -m mw_lib.training.grf ...` (and `python -m mw_lib.train_grf ...`, the command older
    sidecars record): runs `python -m mw_lib train-grf` with these flags, whose parser is the one
    (the old spellings --threads, --no-progress are aliases there). As this entry point always did,
    it may write under results/ (--allow-results), and it prints the command's result as one JSON
    object. Returns the exit status."""
    import sys

    from mw_lib import cli

    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.main(["train-grf", "--allow-results", "--json", *argv])


if __name__ == "__main__":
    raise SystemExit(main())
