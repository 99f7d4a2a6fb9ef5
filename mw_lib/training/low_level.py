"""PPO training of the low-level phase tracker with stable-baselines3 (CPU, both cores).

`train_low_level(PPOConfig(...), TaskConfig(...), out_dir)` trains, checkpoints, evaluates and
writes into `out_dir`:

    policy.zip            the SB3 PPO model (final)
    vecnormalize.pkl      the observation-normalization statistics beside it
    policy.json           the sidecar: configs, seed, git commit, env steps, wall time, steps/s,
                          final metrics (the frequency-tracking evaluation)
    checkpoints/          periodic snapshots (model + normalization)
    tensorboard/          TensorBoard logs (SB3's scalars, every reward term as reward/<name>,
                          periodic frequency-tracking evaluations as eval/<metric>)

`python -m mw_lib train-low --out DIR [--total-steps N] [--seed S] [--no-trajectory-prior]` runs it
from a shell (`mw_lib.commands.train_low`); `python -m mw_lib.training.low_level ...`, the command
the sidecars record, still works: its `main` forwards to that command.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import time
from pathlib import Path

import numpy as np

from mw_lib import REPO_ROOT
from mw_lib.tasks.phase_tracking import TaskConfig

# Frequencies (Hz) checked by the periodic evaluation during training: validation frequencies
# (low, middle, high; none of the six test frequencies), so that a training log read to pick a
# checkpoint or a budget never shows test data. Runs before 2026-12-20 logged 1.5 / 2.5 / 4.0 Hz.
_TRAIN_EVAL_FREQS = (1.4, 2.25, 3.75)


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Hyper-parameters of the low-level PPO run (CleanRL style: every field documented)."""

    seed: int = 1
    """seed of the task's random generator, PPO and torch"""
    total_steps: int = 20_000_000
    """environment (control) steps to train for"""
    n_envs: int = 128
    """robots simulated in parallel (one process; physics on `n_threads` threads). 128 robots x
    64 steps keep the rollout of the shipped 32 x 256 run (8192 steps) while SB3's per-step cost
    (policy inference, buffers, callback) is paid for four times as many robots: collection then
    runs at more than half the physics limit (`python -m mw_lib bench`)"""
    n_threads: int = 2
    """C++ threads of mujoco.rollout (use both cores)"""
    torch_threads: int = 2
    """torch intra-op threads for the PPO update"""
    n_steps: int = 64
    """steps per environment per rollout (rollout size n_envs * n_steps; 0.64 s of walking, GAE
    bootstraps from the value beyond it)"""
    batch_size: int = 4096
    """minibatch size of the PPO update"""
    n_epochs: int = 5
    """passes over each rollout"""
    learning_rate: float = 3e-4
    """initial learning rate (Adam)"""
    learning_rate_final: float = 5e-5
    """learning rate at the end (linear schedule)"""
    gamma: float = 0.99
    """discount factor (per 10-ms control step)"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_range: float = 0.2
    """PPO clip range"""
    ent_coef: float = 0.0
    """entropy bonus"""
    vf_coef: float = 0.5
    """value-loss weight"""
    max_grad_norm: float = 1.0
    """gradient clipping"""
    target_kl: float | None = 0.03
    """early-stop an update's epochs when the approximate KL exceeds this"""
    net_arch: tuple = (256, 256, 128)
    """hidden layers of the policy and value networks (separate, ELU)"""
    log_std_init: float = -1.0
    """initial log standard deviation of the Gaussian policy (std 0.37 in action units)"""
    checkpoint_every: int = 2_000_000
    """environment steps between checkpoints"""
    eval_every: int = 1_000_000
    """environment steps between frequency-tracking evaluations"""
    progress_bar: bool = True
    """show SB3's progress bar"""


def git_commit() -> str:
    """Returns the current git commit (with '-dirty' if the tree has changes), or 'unknown'."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO_ROOT, capture_output=True, text=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run_record(kind: str, ppo_cfg, task_cfg, commit: str, env_steps: int, wall_s: float) -> dict:
    """The part every low-level sidecar shares (the one writer of it): kind, both full configs,
    seed, the commit trained from, environment steps, wall time (s) and steps per second."""
    return {"kind": kind, "ppo_config": config_to_dict(ppo_cfg), "task_config": config_to_dict(task_cfg),
            "seed": ppo_cfg.seed, "git_commit": commit, "env_steps": int(env_steps),
            "wall_time_s": wall_s, "env_steps_per_s": env_steps / wall_s}


def config_to_dict(config) -> dict:
    """Returns a dataclass config (nested) as plain JSON-able values."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=str))


def _make_callbacks(ppo_cfg: PPOConfig, task_cfg: TaskConfig, out_dir: Path, vec_env):
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        """Logs every reward term, checkpoints, and evaluates frequency tracking periodically."""

        def __init__(self):
            super().__init__()
            self._term_sums: dict = {}
            self._term_count = 0
            self._next_ckpt = ppo_cfg.checkpoint_every
            self._next_eval = ppo_cfg.eval_every
            self.evaluations: list = []
            self.collect_seconds = 0.0  # wall time spent collecting rollouts (env + inference)
            self._collect_start = None

        def _on_rollout_start(self) -> None:
            self._collect_start = time.time()

        def _on_step(self) -> bool:
            for name, value in vec_env.task.last_terms.items():
                self._term_sums[name] = self._term_sums.get(name, 0.0) + float(np.mean(value))
            self._term_count += 1
            if self.num_timesteps >= self._next_ckpt:
                self._next_ckpt += ppo_cfg.checkpoint_every
                ckpt = out_dir / "checkpoints" / f"step_{self.num_timesteps:09d}"
                ckpt.mkdir(parents=True, exist_ok=True)
                self.model.save(ckpt / "policy.zip")
                self.model.get_vec_normalize_env().save(str(ckpt / "vecnormalize.pkl"))
            if self.num_timesteps >= self._next_eval:
                self._next_eval += ppo_cfg.eval_every
                self._evaluate()
            return True

        def _on_rollout_end(self) -> None:
            if self._collect_start is not None:
                self.collect_seconds += time.time() - self._collect_start
            for name, total in self._term_sums.items():
                self.logger.record(f"reward/{name}", total / max(1, self._term_count))
            self._term_sums, self._term_count = {}, 0

        def _evaluate(self):
            from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
            from mw_lib.policies.low_level import LowLevelPolicy

            policy = LowLevelPolicy.from_model(self.model, self.model.get_vec_normalize_env(), task_cfg)
            result = evaluate_frequency_tracking(policy, _TRAIN_EVAL_FREQS, seconds=8.0, warmup_s=3.0)
            row = {"env_steps": int(self.num_timesteps)}
            for r in result["per_freq"]:
                f = r["freq_hz_cmd"]
                row[f"dev_{f}"] = r["deviation_mean_hz"]
                row[f"speed_{f}"] = r["speed_mps"]
                row[f"fell_{f}"] = r["fell"]
                self.logger.record(f"eval/deviation_hz_{f}", r["deviation_mean_hz"])
                self.logger.record(f"eval/speed_mps_{f}", r["speed_mps"])
                self.logger.record(f"eval/fell_{f}", float(r["fell"]))
            self.evaluations.append(row)
            print("eval", json.dumps(row), flush=True)

    return TrainingCallback()


def train_low_level(ppo_cfg: PPOConfig = PPOConfig(), task_cfg: TaskConfig = TaskConfig(),
                    out_dir: Path | str = "scratch/low_level", final_eval: bool = True,
                    quiet: bool = False, init_from: Path | str | None = None) -> dict:
    """Trains the phase tracker; returns the sidecar dict (also written to out_dir/policy.json).

    With `init_from` (a policy folder: policy.zip + vecnormalize.pkl) training continues from that
    policy and its normalization statistics (fine-tuning) instead of starting from scratch.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from mw_lib.tasks.vec_env import PhaseTrackingVecEnv

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    commit = git_commit()  # the code that trains, before anything changes during a long run
    torch.manual_seed(ppo_cfg.seed)
    torch.set_num_threads(ppo_cfg.torch_threads)
    env = PhaseTrackingVecEnv(ppo_cfg.n_envs, task_cfg, seed=ppo_cfg.seed, n_threads=ppo_cfg.n_threads)
    if init_from is not None:
        venv = VecNormalize.load(str(Path(init_from) / "vecnormalize.pkl"), env)
        venv.training, venv.norm_reward = True, True
    else:
        venv = VecNormalize(env, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=ppo_cfg.gamma)
    lr0, lr1 = ppo_cfg.learning_rate, ppo_cfg.learning_rate_final
    model = PPO(
        "MlpPolicy", venv, learning_rate=lambda progress: lr1 + (lr0 - lr1) * progress,
        n_steps=ppo_cfg.n_steps, batch_size=ppo_cfg.batch_size, n_epochs=ppo_cfg.n_epochs,
        gamma=ppo_cfg.gamma, gae_lambda=ppo_cfg.gae_lambda, clip_range=ppo_cfg.clip_range,
        ent_coef=ppo_cfg.ent_coef, vf_coef=ppo_cfg.vf_coef, max_grad_norm=ppo_cfg.max_grad_norm,
        target_kl=ppo_cfg.target_kl, seed=ppo_cfg.seed, device="cpu", verbose=0,
        policy_kwargs=dict(net_arch=dict(pi=list(ppo_cfg.net_arch), vf=list(ppo_cfg.net_arch)),
                           activation_fn=torch.nn.ELU, log_std_init=ppo_cfg.log_std_init),
    )
    if init_from is not None:
        model.set_parameters(str(Path(init_from) / "policy.zip"), exact_match=True, device="cpu")
    formats = ["csv", "tensorboard"] if quiet else ["stdout", "csv", "tensorboard"]
    model.set_logger(configure(str(out_dir / "tensorboard"), formats))
    callback = _make_callbacks(ppo_cfg, task_cfg, out_dir, env)
    start = time.time()
    model.learn(total_timesteps=ppo_cfg.total_steps, callback=callback,
                progress_bar=ppo_cfg.progress_bar)
    wall = time.time() - start
    model.save(out_dir / "policy.zip")
    venv.save(str(out_dir / "vecnormalize.pkl"))
    sidecar = {
        **run_record("low_level_phase_tracker", ppo_cfg, task_cfg, commit, model.num_timesteps, wall),
        "rollout_collection_s": callback.collect_seconds,
        "collect_env_steps_per_s": model.num_timesteps / max(callback.collect_seconds, 1e-9),
        "training_evaluations": callback.evaluations,
        "init_from": str(init_from) if init_from is not None else None,
        "command": training_command(out_dir, ppo_cfg, task_cfg, init_from),
    }
    if final_eval:
        from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
        from mw_lib.policies.low_level import LowLevelPolicy

        policy = LowLevelPolicy.from_model(model, venv, task_cfg)
        sidecar["final_metrics"] = evaluate_frequency_tracking(policy, seconds=20.0, warmup_s=3.0,
                                                               with_traces=False)
    (out_dir / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return sidecar


# Files of a run folder that make up a shipped policy (small; committed under results/checkpoints/).
SHIPPED_FILES = ("policy.zip", "vecnormalize.pkl", "policy.json")


def ship(run_dir, dest) -> Path:
    """Copies a finished run's policy, normalization, sidecar and training log into `dest`.

    The training log (SB3's progress.csv) is copied as `progress.csv` for the learning curves;
    TensorBoard event files and periodic checkpoints stay in the run folder.
    """
    import shutil

    run_dir, dest = Path(run_dir), Path(dest)
    missing = [n for n in SHIPPED_FILES if not (run_dir / n).exists()]
    if missing:
        raise FileNotFoundError(f"{run_dir} is not a finished run: it lacks {missing}")
    dest.mkdir(parents=True, exist_ok=True)
    for name in SHIPPED_FILES:
        shutil.copy2(run_dir / name, dest / name)
    shutil.copy2(run_dir / "tensorboard" / "progress.csv", dest / "progress.csv")
    return dest


# Frequencies (Hz) of checkpoint selection: between the paper's test frequencies (1.5, 2.0, ...,
# 4.0 Hz), so that the test protocol of notebook 04 is not the selection criterion.
VALIDATION_FREQS_HZ = (1.25, 1.75, 2.25, 2.75, 3.25, 3.75)
# The same with 1.4 and 1.6 Hz added: seeds 2-3 of the fast path and seed 3 of the plain variant
# put the RF foot down again early in swing (phase ~1 rad) at 1.4-1.6 Hz, an extra step that
# 1.25 and 1.75 Hz did not show (their selections could not see it). Still not a test frequency.
VALIDATION_FREQS_SLOW_BAND_HZ = (1.25, 1.4, 1.6, 1.75, 2.25, 2.75, 3.25, 3.75)


def training_command(out_dir, ppo_cfg: PPOConfig, task_cfg: TaskConfig, init_from=None) -> str:
    """The `python -m mw_lib train-low` command that reproduces a run: every PPO and task field
    that differs from the command's defaults (`commands._common.config_flags`), paths relative to
    the repository."""
    from mw_lib.commands._common import command_path, config_flags

    parts = ["python -m mw_lib train-low", f"--out {command_path(out_dir)}"]
    if init_from is not None:
        parts.append(f"--init {command_path(init_from)}")
    if ppo_cfg.total_steps != PPOConfig().total_steps:
        parts.append(f"--total-steps {ppo_cfg.total_steps}")
    parts += [f for f in config_flags(ppo_cfg, PPOConfig()) if not f.startswith("--total-steps ")]
    parts += config_flags(task_cfg, TaskConfig())
    return " ".join(parts)


def validation_score(policy, seconds: float = 12.0, freqs_hz=VALIDATION_FREQS_HZ) -> dict:
    """Returns the selection metrics of a policy at the validation frequencies `freqs_hz` (Hz,
    v = 0.8 m/s).

    `score` = max |mean deviation| (Hz) + 1 per fall + |speed - 0.8| summed (lower is better).
    """
    from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking

    rows = evaluate_frequency_tracking(policy, tuple(freqs_hz), seconds=seconds, warmup_s=3.0,
                                       with_traces=False)["per_freq"]
    worst_dev = max(abs(r["deviation_mean_hz"]) for r in rows)
    falls = sum(r["fell"] for r in rows)
    speed_err = sum(abs(r["speed_mps"] - 0.8) for r in rows)
    return {"score": worst_dev + falls + speed_err, "max_abs_deviation_hz": worst_dev,
            "falls": falls, "speed_error_sum_mps": speed_err, "per_freq": rows}


def select_checkpoint(run_dir, task_cfg: TaskConfig = TaskConfig(),
                      freqs_hz=VALIDATION_FREQS_HZ) -> list:
    """Scores the run's periodic checkpoints and its final policy on the validation frequencies
    `freqs_hz` (Hz).

    Returns rows sorted best first: {'folder', 'env_steps', 'score', ...}.
    """
    from mw_lib.policies.low_level import LowLevelPolicy

    run_dir = Path(run_dir)
    folders = sorted((run_dir / "checkpoints").glob("step_*"))
    if (run_dir / "policy.zip").exists():
        folders.append(run_dir)
    rows = []
    for folder in folders:
        steps = int(folder.name.split("_")[1]) if folder.name.startswith("step_") else None
        policy = LowLevelPolicy.load(folder, task_config=task_cfg)
        if steps is None:
            steps = int(policy.sidecar.get("env_steps", -1)) if hasattr(policy, "sidecar") else -1
        rows.append({"folder": str(folder), "env_steps": steps,
                     **validation_score(policy, freqs_hz=freqs_hz)})
    return sorted(rows, key=lambda r: r["score"])


# `selected_checkpoint` of a sidecar whose run's final policy (the run folder) was chosen.
FINAL_POLICY = "final policy"


def ship_checkpoint(run_dir, checkpoint_folder, dest, selection: list,
                    validation_freqs_hz=VALIDATION_FREQS_HZ) -> Path:
    """Ships a selected periodic checkpoint of a finished run with a sidecar of its own.

    The sidecar is the run's (config, seed, commit, command) with the checkpoint's env steps and
    the wall time up to it (from the training log), and the selection table that chose it (at
    `validation_freqs_hz`, those `select_checkpoint` was given). When
    the run folder itself (its final policy) is chosen, the run is shipped whole (`ship`) and
    its sidecar gets the selection table too (`selected_checkpoint` FINAL_POLICY).
    """
    import shutil

    import pandas as pd

    run_dir, checkpoint_folder, dest = Path(run_dir), Path(checkpoint_folder), Path(dest)
    run_sidecar = json.loads((run_dir / "policy.json").read_text())
    selection_record = {
        "criterion": "validation_score at VALIDATION_FREQS_HZ (mw_lib.training.low_level)",
        "validation_freqs_hz": [float(f) for f in validation_freqs_hz],
        "candidates": [{k: r[k] for k in ("folder", "env_steps", "score", "max_abs_deviation_hz",
                                          "falls", "speed_error_sum_mps")} for r in selection]}
    if checkpoint_folder.resolve() == run_dir.resolve():
        # The run's final policy won: ship it whole, and still record what chose it.
        ship(run_dir, dest)
        sidecar = dict(run_sidecar)
        sidecar.update({"selected_checkpoint": FINAL_POLICY, "selection": selection_record,
                        "command": run_sidecar["command"] + "  # then ship the final policy"})
        (dest / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
        return dest
    progress = pd.read_csv(run_dir / "tensorboard" / "progress.csv")
    steps = int(checkpoint_folder.name.split("_")[1])
    upto = progress[progress["time/total_timesteps"] <= steps]
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(checkpoint_folder / "policy.zip", dest / "policy.zip")
    shutil.copy2(checkpoint_folder / "vecnormalize.pkl", dest / "vecnormalize.pkl")
    upto.to_csv(dest / "progress.csv", index=False)
    wall = float(upto["time/time_elapsed"].iloc[-1])
    sidecar = dict(run_sidecar)
    sidecar.update({
        "env_steps": steps, "wall_time_s": wall, "env_steps_per_s": steps / wall,
        "selected_checkpoint": checkpoint_folder.name,
        "selection": selection_record,
        "run_final_metrics": run_sidecar.get("final_metrics"),
        "training_evaluations": [e for e in run_sidecar.get("training_evaluations", [])
                                 if e["env_steps"] <= steps],
        "command": run_sidecar["command"] + f"  # then ship checkpoints/{checkpoint_folder.name}",
    })
    sidecar.pop("final_metrics", None)
    (dest / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return dest


@dataclasses.dataclass(frozen=True)
class LowLevelRecipe:
    """How the shipped low-level policy is made: train from scratch, then select a checkpoint."""

    total_steps: int = 8_000_000
    """environment steps of the run (its learning-rate schedule spans them)"""
    seed: int = 1
    """seed of the run"""
    n_envs: int = 32
    """robots simulated in parallel"""
    n_steps: int = 256
    """steps per robot per rollout"""
    freq_sampling: str = "uniform"
    """how the frequency command is drawn (`TaskConfig.freq_sampling`: 'uniform' or 'log')"""
    prior_max_stroke_m: float = TaskConfig.prior_max_stroke_m
    """longest stroke of the gait prior (m, `TaskConfig.prior_max_stroke_m`)"""
    validation_freqs_hz: tuple = VALIDATION_FREQS_HZ
    """frequencies (Hz) at which `select_checkpoint` scores the checkpoints"""
    trajectory_prior: bool = TaskConfig.trajectory_prior
    """actions around the phase-driven foot-trajectory prior (False: the paper's joint targets)"""
    action_scale: tuple = TaskConfig.action_scale
    """rad per unit action for (abduction, hip, knee) (`TaskConfig.action_scale`)"""
    randomization_from: str | None = None
    """a policy folder (relative to the repository) whose task randomization the run trains in
    from its first step (e.g. the rough sim fine-tune's slopes and bumps); None: the default
    `DomainRandomization`"""

    def task_config(self) -> TaskConfig:
        """Returns the task the recipe trains on: the default one with the recipe's frequency
        draws, stroke limit, action space, action scale and, when it names one, the
        randomization of `randomization_from`."""
        task = dataclasses.replace(TaskConfig(), freq_sampling=self.freq_sampling,
                                   prior_max_stroke_m=self.prior_max_stroke_m,
                                   trajectory_prior=self.trajectory_prior,
                                   action_scale=tuple(self.action_scale))
        if self.randomization_from is not None:
            from mw_lib.training.grf import randomization_of

            task = dataclasses.replace(task, randomization=randomization_of(REPO_ROOT / self.randomization_from))
        return task


def recipe_from_dict(d: dict) -> LowLevelRecipe:
    """The recipe a sidecar's `recipe` record describes. Records written before a field existed
    lack it and mean its default (trajectory_prior and action_scale were added with the plain
    slow-gait recipe; earlier recipes all used the prior at the default scale)."""
    unknown = set(d) - {f.name for f in dataclasses.fields(LowLevelRecipe)}
    if unknown:
        raise ValueError(f"not a LowLevelRecipe record: unknown fields {sorted(unknown)}")
    return LowLevelRecipe(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


# The fast path retrained for slow gaits (issue 18; results/tables/low_level_probes.md): f drawn
# uniformly in log f (more slow commands) and a prior stroke long enough for 0.8 m/s down to
# 1.25 Hz, checkpoints scored at the slow-band validation frequencies. Seeds 1-3 ship as
# results/checkpoints/low_level_sim_slow_gait[_sS]/ (notebook 03).
SLOW_GAIT_RECIPE = LowLevelRecipe(n_envs=128, n_steps=64, freq_sampling="log", prior_max_stroke_m=0.32,
                                  validation_freqs_hz=VALIDATION_FREQS_SLOW_BAND_HZ)
# The same budget, frequency draws and selection without the gait prior (the paper's joint-target
# action space, at the plain variant's action scale): what the prior adds (issue 18). The stroke
# limit is the task default, unused without the prior.
PLAIN_SLOW_GAIT_RECIPE = dataclasses.replace(SLOW_GAIT_RECIPE, prior_max_stroke_m=TaskConfig.prior_max_stroke_m,
                                             trajectory_prior=False, action_scale=(0.2, 0.5, 0.5))
# The slow-gait recipe with the rough sim fine-tune's randomization (wide ranges, slopes 0-8 deg with
# the IMU's gravity true or level, bumps of 0-5 cm) from the first step instead of in a 2 M-step
# fine-tune at the end (issue 18: every fine-tune tried left the predicted policy's rough-ground falls
# to its seed). Stage 1 of the from-scratch rough chain; its seed S ships as
# results/checkpoints/low_level_sim_rough_slow_gait_sS/ and grf.PREDICTED_FROM_SCRATCH_ROUGH_RECIPE
# fine-tunes it for predicted G in the same randomization.
ROUGH_SLOW_GAIT_RECIPE = dataclasses.replace(SLOW_GAIT_RECIPE, seed=3,
                                             randomization_from="results/checkpoints/low_level_sim_rough")


def train_recipe(recipe: LowLevelRecipe, runs_dir, dest, progress_bar: bool = True) -> dict:
    """Trains, scores every periodic checkpoint on the validation frequencies, ships the best.

    Late in training the policy learned to put the RF foot down again shortly after lift-off in
    slow gaits (an extra step); the validation frequencies (between the test ones) catch it
    without looking at the test protocol. Returns the shipped sidecar.
    """
    run_dir = Path(runs_dir) / f"low_level_prior_s{recipe.seed}"
    task = recipe.task_config()
    train_low_level(PPOConfig(total_steps=recipe.total_steps, seed=recipe.seed,
                              n_envs=recipe.n_envs, n_steps=recipe.n_steps,
                              progress_bar=progress_bar), task, run_dir)
    return ship_run(run_dir, dest, recipe)


def ship_run(run_dir, dest, recipe: LowLevelRecipe) -> dict:
    """Scores a finished run of `recipe` (its checkpoints and final policy) at the recipe's
    validation frequencies and ships the best to `dest` (`finish_shipping`: the test metrics are
    measured once, after the choice). The run's sidecar must record the recipe's task and seed.
    Returns the shipped sidecar."""
    run_dir = Path(run_dir)
    run_sidecar = json.loads((run_dir / "policy.json").read_text())
    task = recipe.task_config()
    ppo = run_sidecar["ppo_config"]
    ran = (ppo["seed"], ppo["total_steps"], ppo["n_envs"], ppo["n_steps"])
    same_task = task_config_from_sidecar(run_sidecar) == task
    if not same_task or ran != (recipe.seed, recipe.total_steps, recipe.n_envs, recipe.n_steps):
        raise ValueError(f"{run_dir} was not trained with this recipe: its (seed, total_steps, n_envs, "
                         f"n_steps) are {ran} and its task {'matches' if same_task else 'differs'}")
    selection = select_checkpoint(run_dir, task, freqs_hz=recipe.validation_freqs_hz)
    return finish_shipping(run_dir, Path(selection[0]["folder"]), dest, selection, recipe)


def finish_shipping(run_dir, chosen, dest, selection, recipe: LowLevelRecipe,
                    run_commit: str | None = None) -> dict:
    """Ships the chosen checkpoint and adds the recipe and its final metrics to the sidecar."""
    from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
    from mw_lib.policies.low_level import LowLevelPolicy

    dest = ship_checkpoint(run_dir, chosen, dest, selection,
                           validation_freqs_hz=recipe.validation_freqs_hz)
    sidecar = json.loads((dest / "policy.json").read_text())
    if run_commit is not None:
        sidecar["git_commit"] = run_commit
    sidecar["recipe"] = config_to_dict(recipe)
    # Notebook 03 (TRAIN=True) trains the default task and selection; other recipes via their sidecar.
    notebook_recipe = (recipe.task_config() == TaskConfig()
                       and tuple(recipe.validation_freqs_hz) == VALIDATION_FREQS_HZ)
    sidecar["command"] += ("  (mw_lib.training.low_level.train_recipe, notebook 03 with TRAIN=True)"
                           if notebook_recipe else
                           "  (the sidecar's recipe: mw_lib.training.low_level.train_recipe, or ship_run on this run)")
    policy = LowLevelPolicy.load(dest, task_config=task_config_from_sidecar(sidecar))
    sidecar["final_metrics"] = evaluate_frequency_tracking(policy, seconds=20.0, warmup_s=3.0,
                                                           with_traces=False)
    (dest / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return sidecar


def task_config_from_sidecar(sidecar: dict) -> TaskConfig:
    """Returns the TaskConfig a sidecar records."""
    from mw_lib.policies.low_level import task_config_from_dict

    return task_config_from_dict(sidecar["task_config"])


def main(argv=None) -> int:
    """`python -m mw_lib.training.low_level ...` (and `python -m mw_lib.train ...`, the command older
    sidecars record): runs `python -m mw_lib train-low` with these flags, whose parser is the one
    (the old spellings --plain, --swing-contact, --lr, --no-progress are aliases there). As this
    entry point always did, it may write under results/ (--allow-results), and it prints the
    command's result as one JSON object. Returns the exit status."""
    import sys

    from mw_lib import cli

    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.main(["train-low", "--allow-results", "--json", *argv])


if __name__ == "__main__":
    raise SystemExit(main())
