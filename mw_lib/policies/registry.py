"""Where the shipped policies live under results/checkpoints/, and how to load them: the low
level by G source (`load_low_level`), the one a modulator was trained with (`low_level_for`), any
SB3 policy folder (`read_checkpoint`), and every checkpoint's provenance (`provenance_table`)."""

from __future__ import annotations

from pathlib import Path

from mw_lib import RESULTS_DIR
from mw_lib.errors import CheckpointError

CHECKPOINTS_DIR = RESULTS_DIR / "checkpoints"
# One low-level policy per G source that fed its oscillators in training (docs/conventions.md, oscillators).
LOW_LEVEL_DIRS = {
    "sim": CHECKPOINTS_DIR / "low_level_sim",
    "predicted": CHECKPOINTS_DIR / "low_level_predicted",
    "constant": CHECKPOINTS_DIR / "low_level_constant",
}
# The plain joint-target ablation (no foot-trajectory prior).
LOW_LEVEL_PLAIN_DIR = CHECKPOINTS_DIR / "low_level_plain"
# The same recipe on the fast training path (128 robots x 64 steps per rollout; notebook 03).
LOW_LEVEL_FAST_PATH_DIR = CHECKPOINTS_DIR / "low_level_sim_128x64"
# The fast path for slow gaits: log-uniform frequency draws and a 0.32-m prior stroke, checkpoints
# chosen at the slow-band validation frequencies (`low_level.SLOW_GAIT_RECIPE`; notebook 03).
LOW_LEVEL_SLOW_GAIT_DIR = CHECKPOINTS_DIR / "low_level_sim_slow_gait"
# The slow-gait recipe's budget and selection without the gait prior (the paper's joint targets,
# `low_level.PLAIN_SLOW_GAIT_RECIPE`); seed S ships as low_level_plain_slow_gait_sS (notebook 03).
LOW_LEVEL_PLAIN_SLOW_GAIT_DIR = CHECKPOINTS_DIR / "low_level_plain_slow_gait"
# The predicted-G recipe (`grf.PREDICTED_SLOW_GAIT_RECIPE`): the estimator curriculum as a
# fine-tune of the slow-gait sim policy of seed S; seed S ships as low_level_predicted_slow_gait_sS
# (seed 1 without the suffix), the shipped predicted policy is chosen among them (notebook 05).
LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR = CHECKPOINTS_DIR / "low_level_predicted_slow_gait"


def low_level_dir(grf: str = "sim") -> Path:
    """Returns the folder of the shipped low-level policy for G source `grf`."""
    if grf not in LOW_LEVEL_DIRS:
        raise CheckpointError(f"unknown G source {grf!r}; choose one of {sorted(LOW_LEVEL_DIRS)}")
    return LOW_LEVEL_DIRS[grf]


def load_low_level(grf: str = "sim", folder: Path | None = None):
    """Returns the shipped (or given) low-level policy as a `LowLevelPolicy`."""
    from mw_lib.policies.low_level import LowLevelPolicy

    folder = Path(folder) if folder is not None else low_level_dir(grf)
    if not (folder / "policy.zip").exists():
        hint = {"predicted": "the GRF-estimator curriculum (notebook 05) has not shipped a policy yet",
                "constant": "the feedback-free policy (notebook 05) has not been shipped yet"}.get(grf, "")
        raise CheckpointError(f"no low-level policy for --grf {grf} at {folder}"
                              + (f": {hint}" if hint else "; train it with notebook 03"))
    policy = LowLevelPolicy.load(folder)
    attach_grf_estimator(policy, folder, required=grf == "predicted")
    return policy


def low_level_for(high_policy):
    """Returns the low-level policy a modulator was trained with (its sidecar's folder when that
    still exists, else the shipped one)."""
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.tasks.phase_tracking import TaskConfig

    folder = (getattr(high_policy, "sidecar", None) or {}).get("low_level", {}).get("folder")
    if folder:
        path = Path(folder)
        if not path.is_absolute():
            from mw_lib import REPO_ROOT

            path = REPO_ROOT / path
        if path.resolve() == low_level_dir("sim").resolve():
            return load_low_level("sim")
        if (path / "policy.zip").exists():
            has_sidecar = (path / "policy.json").exists()
            return LowLevelPolicy.load(path, task_config=None if has_sidecar else TaskConfig())
    return load_low_level("sim")


def attach_grf_estimator(policy, folder: Path, required: bool = False):
    """Sets `policy.grf_estimator` from the folder's grf_estimator.pt (None where it has none)."""
    from mw_lib.policies.grf_estimator import ESTIMATOR_FILE, GrfEstimator

    folder = Path(folder)
    if (folder / ESTIMATOR_FILE).exists():
        policy.grf_estimator = GrfEstimator.load(folder)
    elif required:
        raise CheckpointError(f"the 'predicted' policy at {folder} lacks its GRF estimator {ESTIMATOR_FILE}")
    else:
        policy.grf_estimator = None
    return policy


def provenance_table(root: Path = CHECKPOINTS_DIR):
    """Every shipped checkpoint's provenance from its sidecar (never typed): folder, kind, arm,
    seed, environment steps (frames for the beat models), wall-clock time (min), steps per second,
    the commit it was trained from and whether that tree was clean. One row per sidecar
    (policy.json of the policies, sidecar.json of the beat models), sorted by folder."""
    import json

    import pandas as pd

    rows = []
    for path in sorted(Path(root).glob("**/policy.json")) + sorted(Path(root).glob("**/sidecar.json")):
        side = json.loads(path.read_text())
        if "git_commit" not in side:
            continue
        commit = str(side["git_commit"])
        clean = side.get("git_clean", not commit.endswith("-dirty") and commit != "unknown")
        steps = side.get("env_steps", side.get("frames_seen"))
        wall = side.get("wall_time_s", side.get("wall_clock_s"))
        rate = side.get("env_steps_per_s", side.get("frames_per_s"))
        rows.append({"folder": str(path.parent.relative_to(root)), "kind": side.get("kind"),
                     "arm": side.get("arm", "ours" if side.get("kind") == "high_level_phase_modulator" else ""),
                     "seed": side.get("seed"), "steps": steps,
                     "wall_min": None if wall is None else round(float(wall) / 60.0, 1),
                     "steps_per_s": None if rate is None else round(float(rate)),
                     "commit": commit.removesuffix("-dirty")[:8], "clean_tree": bool(clean)})
    return pd.DataFrame(rows)


def read_checkpoint(folder, what: str, observation_size: int, action_size: int | None = None,
                    need_sidecar: bool = False):
    """The one loader base of a shipped SB3 policy folder (low and high level alike): checks that
    policy.zip and vecnormalize.pkl (and, with `need_sidecar`, policy.json) exist, loads the PPO
    model on the CPU, checks its observation (and action) size, and returns
    (model, vec_normalize, sidecar dict or {}). `what` names the policy in error messages."""
    import json
    import pickle

    from stable_baselines3 import PPO

    folder = Path(folder)
    needed = ("policy.zip", "vecnormalize.pkl") + (("policy.json",) if need_sidecar else ())
    for name in needed:
        if not (folder / name).exists():
            raise CheckpointError(f"{what} folder {folder} lacks {name}")
    model = PPO.load(folder / "policy.zip", device="cpu")
    if model.observation_space.shape != (observation_size,) or (
            action_size is not None and model.action_space.shape != (action_size,)):
        raise CheckpointError(f"{folder / 'policy.zip'} has observation {model.observation_space.shape} and "
                              f"action {model.action_space.shape}; the {what} needs ({observation_size},)"
                              + (f" and ({action_size},)" if action_size is not None else ""))
    with open(folder / "vecnormalize.pkl", "rb") as fh:
        vec_normalize = pickle.load(fh)
    side = folder / "policy.json"
    return model, vec_normalize, json.loads(side.read_text()) if side.exists() else {}
