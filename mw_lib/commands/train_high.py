"""`python -m mw_lib train-high [--reward rhythm|reward1|reward2] [--timesteps N] [--seed S]
[--out DIR] --json`: PPO training of the high-level phase modulator on a frozen low-level policy
(`mw_lib.training.high_level.train_high_level`).

Every field of `mw_lib.training.high_level.HighLevelConfig` (PPO, training music, footfall
calibration, wall budget, final evaluation) and of the task's
`mw_lib.tasks.phase_modulation.ModulationConfig` (reward, action bound, costs, filter) is a flag,
with the dataclass's default and docstring. Writes policy.zip, vecnormalize.pkl, policy.json and
tensorboard/ into --out, a scratch folder by default; results/ only with --allow-results. The shipped
modulators are chosen among seeds by `mw_lib.training.modulator_selection` (notebook 06); --ship
copies one run into its seed folder. The old entry point `python -m mw_lib.training.high_level ...`
(`mw_lib.train_high_level` in older sidecars) runs this command; its flags that this one spells
otherwise are the "old spellings" group.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mw_lib.commands._common import RepoPath

NAME = "train-high"
HELP = ("train the high-level phase modulator with PPO on a frozen low level "
        "(mw_lib.training.high_level.train_high_level)")
DEFAULT_OUT = RepoPath("scratch/train_high")
STEP_ALIASES = {"total_steps": ["--steps", "--timesteps"]}
# Keys of each Table I row that the command's result keeps (the sidecar has every one).
FINAL_KEYS = ("track", "dt_max_s", "dt_mean_s", "omega_std", "beat_f_measure", "fell")
# The old entry point (and `mw_lib.train_high_level`, recorded in the shipped sidecars) forwards
# here; its flags that this command spells otherwise.
OLD_ENTRY_POINT = "python -m mw_lib.training.high_level"


def old_spellings() -> dict:
    """{flag: OldSpelling spec} of the old entry point's flags (`_common.add_old_spellings`)."""
    return {
        "--no-eval": ({"ppo.final_eval": False}, "old spelling of --no-final-eval"),
        "--no-relative-phases": ({"ppo.relative_phase_features": False},
                                 "old spelling of --no-relative-phase-features (a plain MLP on the "
                                 "normalized observation)"),
    }


def add_arguments(parser):
    from mw_lib.policies.registry import low_level_dir
    from mw_lib.commands._common import (add_config_arguments, add_old_spellings, add_out_arguments,
                                         param_default, repo_relative)
    from mw_lib.tasks.phase_modulation import REWARDS, ModulationConfig
    from mw_lib.training.high_level import HighLevelConfig, train_high_level

    add_out_arguments(parser, DEFAULT_OUT)
    parser.add_argument("--low-level", type=Path, default=repo_relative(low_level_dir("sim")), metavar="DIR",
                        help="the frozen low-level policy folder (a periodic checkpoint without a "
                             "sidecar loads with TaskConfig()); the default, the shipped sim "
                             "policy, is relative to the repository")
    parser.add_argument("--quiet", action=argparse.BooleanOptionalAction,
                        default=param_default(train_high_level, "quiet"),
                        help="leave SB3's log table out of the output (it goes to stderr)")
    parser.add_argument("--progress-bar", action=argparse.BooleanOptionalAction,
                        default=param_default(train_high_level, "progress_bar"),
                        help="show SB3's progress bar (on stderr)")
    parser.add_argument("--ship", action="store_true",
                        help="after training, copy the policy into its seed folder "
                             "results/checkpoints/high_level[_paper]_<reward>_s<seed>/ "
                             "(mw_lib.training.high_level.ship_seed; the main high_level_<reward>/ "
                             "is chosen among the seeds by tools/select_modulator.py)")
    add_config_arguments(parser, HighLevelConfig(), dest="ppo", aliases=STEP_ALIASES)
    add_config_arguments(parser, ModulationConfig(), dest="task", choices={"reward": REWARDS})
    add_old_spellings(parser, OLD_ENTRY_POINT, old_spellings())


def run(args) -> dict:
    from mw_lib.commands._common import (check_out_dir, config_from_args, repo_path,
                                         stdout_to_stderr, training_result)
    from mw_lib.errors import CheckpointError, MwError
    from mw_lib.tasks.phase_modulation import ModulationConfig
    from mw_lib.training.high_level import HighLevelConfig, train_high_level

    cfg = config_from_args(args, HighLevelConfig(), dest="ppo")
    mod_cfg = config_from_args(args, ModulationConfig(), dest="task")
    cfg, mod_cfg = _apply_arm(cfg, mod_cfg)
    low_level = repo_path(args.low_level)
    if not (low_level / "policy.zip").is_file():
        raise CheckpointError(f"--low-level {low_level} holds no policy.zip")
    out = check_out_dir(args.out, args.allow_results, keep=(low_level,))
    start = time.perf_counter()
    with stdout_to_stderr():
        try:
            sidecar = train_high_level(cfg, mod_cfg, out, low_level, quiet=args.quiet,
                                       progress_bar=args.progress_bar)
        except ValueError as err:
            # Bad input where the trainer's module itself rejects the configs (e.g. the shaping's
            # discount against PPO's); a ValueError from deeper down is a failure, not bad input.
            if _raised_in(err, train_high_level.__code__.co_filename):
                raise MwError(str(err)) from None
            raise
    extra = {"reward": sidecar["reward"], "low_level": sidecar["low_level"]["folder"],
             "simulated_seconds": sidecar["simulated_seconds"],
             "footfall_calibration": sidecar["footfall_calibration"],
             "stopped_early_by_wall_budget": sidecar["stopped_early_by_wall_budget"]}
    if "final_metrics" in sidecar:
        extra["final_metrics"] = [{k: row[k] for k in FINAL_KEYS if k in row}
                                  for row in sidecar["final_metrics"]]
    if args.ship:
        from mw_lib.training.high_level import ship_seed

        extra["shipped"] = str(ship_seed(out))
    return training_result(out, sidecar, time.perf_counter() - start, **extra)


def _raised_in(err: BaseException, filename: str) -> bool:
    """Whether `err` was raised by the code of source file `filename` (its innermost frame)."""
    tb = err.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and tb.tb_frame.f_code.co_filename == filename


def _apply_arm(cfg, mod_cfg):
    """The flags' defaults are the 'ours' arm's; with `--arm paper` every field left at that
    default takes the paper arm's value instead (`arm_configs`), and a flag given explicitly
    wins (`check_arm` then refuses an addition in a paper-arm run)."""
    import dataclasses

    from mw_lib.errors import MwError
    from mw_lib.training.high_level import ARMS, arm_configs

    if cfg.arm not in ARMS:
        raise MwError(f"--arm must be one of {ARMS}, not {cfg.arm!r}")
    if cfg.arm == "ours":
        return cfg, mod_cfg
    ours = arm_configs("ours", mod_cfg.reward)
    base = arm_configs(cfg.arm, mod_cfg.reward)
    out = []
    for given, default, arm_value in zip((cfg, mod_cfg), ours, base):
        changed = {f.name: getattr(given, f.name) for f in dataclasses.fields(given)
                   if getattr(given, f.name) != getattr(default, f.name)}
        out.append(dataclasses.replace(arm_value, **changed))
    return tuple(out)

