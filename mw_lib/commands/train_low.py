"""`python -m mw_lib train-low [--timesteps N] [--seed S] [--out DIR] --json`: PPO training of the
low-level phase tracker (`mw_lib.training.low_level.train_low_level`).

Every field of `mw_lib.training.low_level.PPOConfig` and of the task's `TaskConfig` (with its reward scales and
domain randomization) is a flag, with the dataclass's default and docstring. Writes policy.zip,
vecnormalize.pkl, policy.json (the sidecar), tensorboard/ and checkpoints/ into --out, a scratch
folder by default; results/ (the shipped checkpoints) only with --allow-results. Ship a finished
run with `mw_lib.training.low_level.ship` or notebook 03. The old entry point
`python -m mw_lib.training.low_level ...` (`mw_lib.train` in older sidecars) runs this command; its
flags that this one spells otherwise are aliases (--swing-contact, and the "old spellings" group).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mw_lib.commands._common import RepoPath

NAME = "train-low"
HELP = "train the low-level phase tracker with PPO (mw_lib.training.low_level.train_low_level)"
DEFAULT_OUT = RepoPath("scratch/train_low")
STEP_ALIASES = {"total_steps": ["--steps", "--timesteps"]}
# The old entry point `python -m mw_lib.training.low_level` (and `mw_lib.train`, recorded in the
# shipped sidecars) forwards here; its flags that this command spells otherwise.
OLD_ENTRY_POINT = "python -m mw_lib.training.low_level"
TASK_ALIASES = {"reward": {"swing_contact": ["--swing-contact"]}}
# --plain: the joint-target ablation (results/checkpoints/low_level_plain): no foot-trajectory
# prior, actions scaled as offsets from the default pose.
PLAIN = {"task.trajectory_prior": False, "task.action_scale": (0.2, 0.5, 0.5)}


def old_spellings() -> dict:
    """{flag: OldSpelling spec} of the old entry point's flags (`_common.add_old_spellings`)."""
    from mw_lib.commands._common import the_value

    return {
        "--plain": (PLAIN, "old spelling of --no-trajectory-prior --action-scale 0.2 0.5 0.5 (no "
                           "foot-trajectory prior, actions as offsets from the default pose)"),
        "--lr": ({"ppo.learning_rate": the_value, "ppo.learning_rate_final": min},
                 "old spelling of --learning-rate X that also lowers --learning-rate-final to X "
                 "when it is above", float, "X"),
        "--no-progress": ({"ppo.progress_bar": False}, "old spelling of --no-progress-bar"),
    }


def add_arguments(parser):
    from mw_lib import oscillator as osc
    from mw_lib.commands._common import (add_config_arguments, add_old_spellings, add_out_arguments,
                                         param_default)
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.low_level import PPOConfig, train_low_level

    add_out_arguments(parser, DEFAULT_OUT)
    parser.add_argument("--init", type=Path, default=None, metavar="DIR",
                        help="fine-tune from this policy folder (policy.zip + vecnormalize.pkl) "
                             "instead of starting from scratch")
    parser.add_argument("--final-eval", action=argparse.BooleanOptionalAction,
                        default=param_default(train_low_level, "final_eval"),
                        help="evaluate frequency tracking (20 s per paper frequency) at the end and "
                             "store it in the sidecar")
    parser.add_argument("--quiet", action=argparse.BooleanOptionalAction,
                        default=param_default(train_low_level, "quiet"),
                        help="leave SB3's log table out of the output (it goes to stderr)")
    add_config_arguments(parser, PPOConfig(), dest="ppo", aliases=STEP_ALIASES)
    add_config_arguments(parser, TaskConfig(), dest="task", choices={"grf_source": osc.GRF_SOURCES},
                         aliases=TASK_ALIASES)
    add_old_spellings(parser, OLD_ENTRY_POINT, old_spellings())


def run(args) -> dict:
    from mw_lib.commands._common import (check_out_dir, config_from_args, stdout_to_stderr,
                                         training_result)
    from mw_lib.errors import CheckpointError
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.low_level import PPOConfig, train_low_level

    ppo_cfg = config_from_args(args, PPOConfig(), dest="ppo")
    task_cfg = config_from_args(args, TaskConfig(), dest="task")
    if args.init is not None:
        for name in ("policy.zip", "vecnormalize.pkl"):
            if not (args.init / name).is_file():
                raise CheckpointError(f"--init {args.init} lacks {name}")
    out = check_out_dir(args.out, args.allow_results, keep=(args.init,))
    start = time.perf_counter()
    with stdout_to_stderr():
        sidecar = train_low_level(ppo_cfg, task_cfg, out, final_eval=args.final_eval,
                                  quiet=args.quiet, init_from=args.init)
    extra = {}
    if "final_metrics" in sidecar:
        rows = sidecar["final_metrics"]["per_freq"]
        extra = {"final_max_abs_deviation_hz": max(abs(r["deviation_mean_hz"]) for r in rows),
                 "final_falls": sum(bool(r["fell"]) for r in rows)}
    checkpoints = out / "checkpoints"  # periodic snapshots, when the run reached one
    return training_result(out, sidecar, time.perf_counter() - start,
                           checkpoints=str(checkpoints) if checkpoints.is_dir() else None,
                           init_from=sidecar["init_from"], **extra)
