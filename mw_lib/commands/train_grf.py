"""`python -m mw_lib train-grf [--source predicted|constant] [--timesteps N] [--seed S] [--out DIR]
--json`: the low-level policy for the 'predicted' (GRF-estimator curriculum, paper section III-C)
or 'constant' G source, fine-tuned from a sim policy (`mw_lib.training.grf.fine_tune`).

The PPO flags are the fields of `mw_lib.training.low_level.PPOConfig` with the fine-tune's defaults
(`mw_lib.training.grf.FINE_TUNE_PPO`), the estimator's those of `mw_lib.policies.grf_estimator.EstimatorConfig`
(`--estimator-...`); the task config is the initial policy's (its sidecar), with the G source set.
Writes policy.zip, vecnormalize.pkl, policy.json and, for 'predicted', grf_estimator.pt +
grf_estimator.json into --out (a scratch folder by default; results/ only with --allow-results).
The old entry point `python -m mw_lib.training.grf ...` (`mw_lib.train_grf` in older sidecars)
runs this command; its flags that this one spells otherwise are the "old spellings" group.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mw_lib.commands._common import RepoPath

NAME = "train-grf"
HELP = ("fine-tune the low level for the 'predicted' G source (GRF-estimator curriculum) or the "
        "feedback-free 'constant' one (mw_lib.training.grf.fine_tune)")
DEFAULT_OUT = RepoPath("scratch/train_grf")
SOURCES = ("predicted", "constant")
STEP_ALIASES = {"total_steps": ["--steps", "--timesteps"]}
# The old entry point (and `mw_lib.train_grf`, recorded in the shipped sidecars) forwards here;
# its flags that this command spells otherwise.
OLD_ENTRY_POINT = "python -m mw_lib.training.grf"


def old_spellings() -> dict:
    """{flag: OldSpelling spec} of the old entry point's flags (`_common.add_old_spellings`)."""
    from mw_lib.commands._common import the_value

    return {
        "--threads": ({"ppo.n_threads": the_value, "ppo.torch_threads": the_value},
                      "old spelling of --n-threads N --torch-threads N (physics and torch "
                      "threads)", int, "N"),
        "--no-progress": ({"ppo.progress_bar": False}, "old spelling of --no-progress-bar"),
    }


def add_arguments(parser):
    from mw_lib.policies.registry import low_level_dir
    from mw_lib.commands._common import (add_config_arguments, add_old_spellings, add_out_arguments,
                                         optional_type, param_default, repo_relative)
    from mw_lib.policies.grf_estimator import EstimatorConfig
    from mw_lib.training.grf import FINE_TUNE_PPO, fine_tune

    parser.add_argument("--source", choices=SOURCES, default=SOURCES[0],
                        help="G source of the new policy: 'predicted' trains the GRF estimator during "
                             "PPO and mixes it in with rho = iteration / N; 'constant' feeds G = 0.25")
    parser.add_argument("--init", type=Path, default=repo_relative(low_level_dir("sim")), metavar="DIR",
                        help="folder of the policy to start from (policy.zip + vecnormalize.pkl; "
                             "its policy.json gives the task config; the default, the shipped sim "
                             "policy, is relative to the repository)")
    add_out_arguments(parser, DEFAULT_OUT)
    parser.add_argument("--rho-iterations", type=optional_type(int), metavar="N",
                        default=param_default(fine_tune, "rho_iterations"),
                        help="N of rho = iteration / N for 'predicted' ('none': the run's number of "
                             "PPO iterations)")
    parser.add_argument("--randomization-from", type=Path, default=None, metavar="DIR",
                        help="train in the task randomization of this policy folder's sidecar "
                             "(e.g. results/checkpoints/low_level_sim_rough) instead of --init's")
    parser.add_argument("--estimator-from", type=Path, default=None, metavar="DIR",
                        help="for 'predicted': start from this folder's trained GRF estimator "
                             "(grf_estimator.pt, usually --init's) and hold rho = 1 throughout: a "
                             "fine-tune after the curriculum; the --estimator-* flags are not used")
    parser.add_argument("--freeze-estimator", action="store_true",
                        help="with --estimator-from: keep that estimator's weights (its MSE on each "
                             "rollout is still logged) instead of fitting it on every rollout")
    parser.add_argument("--fall-penalty", type=float, default=None, metavar="X",
                        help="reward added once when an episode ends in a fall (<= 0; replaces the "
                             "--init policy's TaskConfig.fall_penalty, 0 for every policy before it)")
    parser.add_argument("--prior-swing-height", type=float, nargs=2, default=None, metavar=("FRONT", "HIND"),
                        help="swing apex (m) of the gait prior's front and hind feet (replaces the "
                             "--init policy's TaskConfig.prior_swing_height_m, 0.07 0.07 for every "
                             "policy before it)")
    parser.add_argument("--swing-contact", type=float, default=None, metavar="X",
                        help="scale of the swing-contact cost (RewardConfig.swing_contact: any foot "
                             "on the ground in swing; <= 0; replaces the --init policy's, 0 for "
                             "every policy before it)")
    parser.add_argument("--rough-height-range", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="peak-to-peak range (m) of the rough ground's bumps, drawn per episode "
                             "(replaces the randomization's DomainRandomization.rough_height_range_m, "
                             "taken from --randomization-from or --init)")
    parser.add_argument("--final-eval", action=argparse.BooleanOptionalAction,
                        default=param_default(fine_tune, "final_eval"),
                        help="evaluate frequency tracking at the end, with the policy's G source")
    parser.add_argument("--final-eval-seconds", type=float, metavar="X",
                        default=param_default(fine_tune, "final_eval_seconds"),
                        help="simulated seconds per frequency of that evaluation")
    parser.add_argument("--quiet", action=argparse.BooleanOptionalAction,
                        default=param_default(fine_tune, "quiet"),
                        help="leave SB3's log table out of the output (it goes to stderr)")
    add_config_arguments(parser, FINE_TUNE_PPO, dest="ppo", aliases=STEP_ALIASES,
                         title="PPOConfig (mw_lib.training.low_level.PPOConfig), defaults of "
                               "mw_lib.training.grf.FINE_TUNE_PPO")
    add_config_arguments(parser, EstimatorConfig(), dest="estimator", prefix="estimator-")
    add_old_spellings(parser, OLD_ENTRY_POINT, old_spellings())


def run(args) -> dict:
    from mw_lib.commands._common import (check_out_dir, config_from_args, repo_path,
                                         stdout_to_stderr, training_result)
    from mw_lib.errors import CheckpointError, MwError
    from mw_lib.policies.grf_estimator import ESTIMATOR_FILE, EstimatorConfig
    from mw_lib.training.grf import FINE_TUNE_PPO, fine_tune

    ppo_cfg = config_from_args(args, FINE_TUNE_PPO, dest="ppo")
    estimator_cfg = config_from_args(args, EstimatorConfig(), dest="estimator")
    if args.rho_iterations is not None and args.rho_iterations < 1:
        raise MwError(f"--rho-iterations must be at least 1, got {args.rho_iterations}")
    init = repo_path(args.init)
    for name in ("policy.zip", "vecnormalize.pkl"):
        if not (init / name).is_file():
            raise CheckpointError(f"--init {init} lacks {name}")
    rand_from = None if args.randomization_from is None else repo_path(args.randomization_from)
    if rand_from is not None and not (rand_from / "policy.json").is_file():
        raise CheckpointError(f"--randomization-from {rand_from} has no policy.json to take the "
                              "randomization from")
    est_from = None if args.estimator_from is None else repo_path(args.estimator_from)
    if est_from is not None:
        if args.source != "predicted":
            raise MwError(f"--estimator-from needs --source predicted, got {args.source}")
        if args.rho_iterations is not None:
            raise MwError("--estimator-from holds rho = 1; leave --rho-iterations out")
        if not (est_from / ESTIMATOR_FILE).is_file():
            raise CheckpointError(f"--estimator-from {est_from} has no {ESTIMATOR_FILE}")
    elif args.freeze_estimator:
        raise MwError("--freeze-estimator needs --estimator-from (the trained estimator to hold)")
    if args.fall_penalty is not None and not args.fall_penalty <= 0.0:
        raise MwError(f"--fall-penalty is a penalty (<= 0), got {args.fall_penalty}")
    if args.swing_contact is not None and not args.swing_contact <= 0.0:
        raise MwError(f"--swing-contact is a cost scale (<= 0), got {args.swing_contact}")
    if args.prior_swing_height is not None:
        from mw_lib.tasks.phase_tracking import PRIOR_SWING_HEIGHT_MAX_M, TaskConfig

        try:  # TaskConfig owns the check; here it runs before anything is written
            TaskConfig(prior_swing_height_m=tuple(args.prior_swing_height))
        except ValueError:
            raise MwError(f"--prior-swing-height must be in [0, {PRIOR_SWING_HEIGHT_MAX_M}] m, "
                          f"got {args.prior_swing_height}") from None
    if args.rough_height_range is not None:
        from mw_lib.go1.constants import TERRAIN_MAX_HEIGHT_M

        lo, hi = args.rough_height_range
        if not 0 <= lo <= hi <= TERRAIN_MAX_HEIGHT_M:
            raise MwError(f"--rough-height-range must satisfy 0 <= LOW <= HIGH <= "
                          f"{TERRAIN_MAX_HEIGHT_M} m, got {args.rough_height_range}")
    out = check_out_dir(args.out, args.allow_results, keep=(init,))
    start = time.perf_counter()
    with stdout_to_stderr():
        sidecar = fine_tune(args.source, init, out, ppo_cfg, estimator_cfg,
                            rho_iterations=args.rho_iterations, final_eval=args.final_eval,
                            final_eval_seconds=args.final_eval_seconds, quiet=args.quiet,
                            randomization_from=rand_from, estimator_from=est_from,
                            freeze_estimator=args.freeze_estimator, fall_penalty=args.fall_penalty,
                            prior_swing_height_m=None if args.prior_swing_height is None
                            else tuple(args.prior_swing_height),
                            swing_contact=args.swing_contact,
                            rough_height_range_m=None if args.rough_height_range is None
                            else tuple(args.rough_height_range))
    extra = {"source": args.source, "init": str(init), "ppo_iterations": sidecar["ppo_iterations"]}
    if args.source == "predicted":
        extra.update(estimator=str(out / ESTIMATOR_FILE),
                     estimator_heldout_mse=sidecar["estimator_heldout_mse"],
                     rho_iterations=sidecar["rho_iterations"])
    return training_result(out, sidecar, time.perf_counter() - start, **extra)
