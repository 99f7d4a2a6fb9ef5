"""PPO training of the high-level phase modulator with stable-baselines3 (CPU, both cores).

`train_high_level(HighLevelConfig(...), ModulationConfig(reward=...), out_dir)` trains the
modulator on top of a frozen low-level policy and writes into `out_dir`:

    policy.zip            the SB3 PPO model (final)
    vecnormalize.pkl      the observation-normalization statistics beside it
    policy.json           the sidecar: configs, seed, git commit, the low-level policy it was trained
                          on, training tracks, env steps, wall time, steps/s, final metrics
                          (Table I tracks, no domain randomization)
    tensorboard/          TensorBoard logs (SB3's scalars and every reward term as reward/<name>)

    python -m mw_lib train-high [--arm ours|paper] --reward rhythm --out DIR [--total-steps N] [--seed S]
                                [--low-level FOLDER] [--max-wall-s S] [--ship]

(`mw_lib.commands.train_high`; `python -m mw_lib.training.high_level ...`, the command the sidecars
record, still works: its `main` forwards to that command)

One high-level step is 50 ms of simulated time: 5 low-level policy steps, 25 physics steps.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from mw_lib import REPO_ROOT
from mw_lib.tasks.phase_modulation import ModulationConfig


# The two arms of the high-level experiment (issue 17). 'paper': the paper's stage 2 with nothing
# added: the 11-element observation into a plain MLP (VecNormalize's running scaling, as any SB3
# MLP), delta_omega applied as it comes (no moving average, no low-pass, no rate or effort cost),
# phase targets at phi_RF = 3 pi / 2 (the paper's definition: no footfall calibration), no
# shaping, no phase-jump augmentation. 'ours': this project's defaults (every addition on).
ARMS = ("ours", "paper")
# The paper gives no bound on delta_omega. The paper arm takes the largest correction that keeps
# omega_tilde inside the low level's trained 1-4 Hz from the middle of that range, 2 pi x 1.5 Hz
# (omega_tilde is clipped to 1-4 Hz in both arms); ours is +-3 rad/s (DELTA_OMEGA_MAX).
PAPER_DELTA_OMEGA_MAX = 2.0 * np.pi * 1.5
# Where the paper is silent and both arms share a choice: the PPO hyper-parameters below, the
# 64-64 tanh networks (SB3's MlpPolicy size), the initial action std as a fraction of the bound
# (log_std_init), the low level's domain randomization while the modulator trains, the training
# tracks and the 800 k-step budget.


@dataclasses.dataclass(frozen=True)
class HighLevelConfig:
    """Hyper-parameters of the modulator's PPO run (every field documented)."""

    arm: str = "ours"
    """which arm of the experiment ('ours' or 'paper', `arm_configs`); checked by `check_arm`"""
    seed: int = 1
    """seed of the task's random generator, PPO and torch"""
    total_steps: int = 800_000
    """high-level (50 ms) environment steps to train for, summed over the environments"""
    n_envs: int = 32
    """robots simulated in parallel (one process; physics on `n_threads` threads)"""
    n_threads: int = 2
    """C++ threads of mujoco.rollout"""
    torch_threads: int = 1
    """torch intra-op threads (the networks are small; the physics takes the other core)"""
    n_steps: int = 64
    """steps per environment per rollout (3.2 s of music; rollout size n_envs * n_steps)"""
    batch_size: int = 512
    """minibatch size of the PPO update"""
    n_epochs: int = 10
    """passes over each rollout"""
    learning_rate: float = 3e-4
    """initial learning rate (Adam; linear schedule to `learning_rate_final`)"""
    learning_rate_final: float = 1e-4
    """learning rate at the end"""
    gamma: float = 0.995
    """discount factor per 50-ms step (horizon about 10 s, one segment). With 0.98 (2.5 s) pulling a
    half-cycle phase error in (1.6 s at the 2-rad/s bound then) paid off mostly beyond the horizon, and the
    modulator dithered for seconds when it started in antiphase (tools/probe_modulator.py)"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_range: float = 0.2
    """PPO clip range"""
    ent_coef: float = 0.0
    """entropy bonus"""
    vf_coef: float = 0.5
    """value-loss weight"""
    max_grad_norm: float = 0.5
    """gradient clipping"""
    net_arch: tuple = (64, 64)
    """hidden layers of the policy and value networks (separate, tanh)"""
    relative_phase_features: bool = True
    """give the networks each oscillator's phase relative to the music's beside the observation
    (`mw_lib.policies.modulator_network.RelativePhaseFeatures`; observations then go in unscaled). Without
    it a 64-64 modulator lingered for seconds at some large phase errors"""
    log_std_init: float = -1.5
    """initial log std of the Gaussian action (0.22 of the bound: 0.45 rad/s of delta_omega; more
    exploration noise is mostly paid for by the delta_omega rate cost)"""
    n_synthetic: int = 60
    """synthetic training tracks (mw_lib.music.training_music.training_tracks)"""
    n_standins: int | None = None
    """stand-in AIST tracks used (None: all but the Table I three)"""
    calibrate_footfall: bool = True
    """measure where the frozen low level's kinematic beat falls in the RF cycle before training and
    shift the phase targets by it (ModulationConfig.kinematic_phase_*), unless the config has a table"""
    max_wall_s: float | None = None
    """stop early after this much wall time (s); the sidecar then says so"""
    final_eval: bool = True
    """evaluate on the Table I stand-ins at the end and store the metrics in the sidecar"""


def arm_configs(arm: str, reward: str = "rhythm", **overrides) -> tuple[HighLevelConfig, ModulationConfig]:
    """(HighLevelConfig, ModulationConfig) of one arm and reward; `overrides` go to the
    HighLevelConfig (seed, total_steps, n_threads, ...). The two arms differ exactly in the pieces
    `ARM_DIFFERENCES` names."""
    if arm not in ARMS:
        raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")
    if arm == "ours":
        return HighLevelConfig(arm="ours", **overrides), ModulationConfig(reward=reward)
    cfg = HighLevelConfig(arm="paper", relative_phase_features=False, calibrate_footfall=False,
                          **overrides)
    mod = ModulationConfig(reward=reward, delta_omega_max=PAPER_DELTA_OMEGA_MAX,
                           delta_omega_rate_cost=0.0, delta_omega_cost=0.0, delta_omega_filter_s=0.0,
                           delta_omega_filter_cycles=0.0, phase_potential_scale=0.0,
                           phase_jump_prob=0.0, kinematic_phase_hz=(), kinematic_phase_rad=())
    return cfg, mod


# (config, field) pairs that differ between the arms (everything else is shared).
ARM_DIFFERENCES = (("high", "relative_phase_features"), ("high", "calibrate_footfall"),
                   ("modulation", "delta_omega_max"), ("modulation", "delta_omega_rate_cost"),
                   ("modulation", "delta_omega_filter_cycles"))


def check_arm(cfg: HighLevelConfig, mod_cfg: ModulationConfig) -> None:
    """Raises ValueError when a paper-arm run carries one of this project's additions."""
    if cfg.arm not in ARMS:
        raise ValueError(f"arm must be one of {ARMS}, got {cfg.arm!r}")
    if cfg.arm != "paper":
        return
    added = [name for name, on in (
        ("the relative-phase layer", cfg.relative_phase_features),
        ("the footfall calibration", cfg.calibrate_footfall or bool(mod_cfg.kinematic_phase_hz)),
        ("the delta_omega rate cost", mod_cfg.delta_omega_rate_cost != 0),
        ("the delta_omega effort cost", mod_cfg.delta_omega_cost != 0),
        ("the cycle-mean filter", mod_cfg.delta_omega_filter_cycles != 0),
        ("the low-pass filter", mod_cfg.delta_omega_filter_s != 0),
        ("the phase potential", mod_cfg.phase_potential_scale != 0),
        ("phase-jump augmentation", mod_cfg.phase_jump_prob != 0)) if on]
    if added:
        raise ValueError(f"a paper-arm run carries {', '.join(added)} (use arm_configs('paper', ...))")


def policy_kwargs_for(cfg: HighLevelConfig) -> dict:
    """SB3 policy_kwargs of a modulator: tanh MLPs of `net_arch`, with the relative-phase feature
    layer when `relative_phase_features`."""
    import torch

    kwargs = dict(net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)),
                  activation_fn=torch.nn.Tanh, log_std_init=cfg.log_std_init)
    if cfg.relative_phase_features:
        from mw_lib.policies.modulator_network import RelativePhaseFeatures

        kwargs["features_extractor_class"] = RelativePhaseFeatures
    return kwargs


def _callback(vec_env, cfg: HighLevelConfig):
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        """Logs every reward term per rollout and enforces the wall-time budget."""

        def __init__(self):
            super().__init__()
            self._sums: dict = {}
            self._count = 0
            self._start = time.time()
            self.stopped_early = False

        def _on_step(self) -> bool:
            for name, value in vec_env.task.last_terms.items():
                self._sums[name] = self._sums.get(name, 0.0) + float(np.mean(value))
            self._count += 1
            if cfg.max_wall_s is not None and time.time() - self._start > cfg.max_wall_s:
                self.stopped_early = True
                return False
            return True

        def _on_rollout_end(self) -> None:
            for name, total in self._sums.items():
                self.logger.record(f"reward/{name}", total / max(1, self._count))
            self.logger.record("modulator/delta_omega_abs_mean",
                               float(np.mean(np.abs(vec_env.task.delta_omega))))
            self._sums, self._count = {}, 0

    return TrainingCallback()


def train_high_level(cfg: HighLevelConfig = HighLevelConfig(),
                     mod_cfg: ModulationConfig = ModulationConfig(),
                     out_dir: Path | str = "scratch/high_level", low_level_folder=None,
                     quiet: bool = True, progress_bar: bool = False) -> dict:
    """Trains one modulator; returns the sidecar dict (also written to out_dir/policy.json).

    low_level_folder: the frozen phase tracker (default: the shipped results/checkpoints/low_level_sim;
    a periodic checkpoint folder without a sidecar is loaded with the default TaskConfig).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import low_level_dir
    from mw_lib.music.training_music import training_tracks
    from mw_lib.paper import TABLE1_IDS
    from mw_lib.policies.high_level import HighLevelPolicy
    from mw_lib.tasks.phase_modulation import MusicBank, PhaseModulationVecEnv
    from mw_lib.tasks.phase_tracking import TaskConfig
    from mw_lib.training.low_level import config_to_dict, git_commit

    check_arm(cfg, mod_cfg)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    if mod_cfg.phase_potential_scale and abs(mod_cfg.phase_potential_gamma - cfg.gamma) > 1e-12:
        raise ValueError(f"the shaping's discount {mod_cfg.phase_potential_gamma} must be PPO's gamma "
                         f"{cfg.gamma} (else it changes the optimal policy)")
    low_folder = Path(low_level_folder) if low_level_folder is not None else low_level_dir("sim")
    has_sidecar = (low_folder / "policy.json").exists()
    low = LowLevelPolicy.load(low_folder, task_config=None if has_sidecar else TaskConfig())
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    calibration = "given" if mod_cfg.kinematic_phase_hz else "off"
    if cfg.calibrate_footfall and not mod_cfg.kinematic_phase_hz:
        from mw_lib.errors import MwError
        from mw_lib.evaluation.rhythm import calibrate_kinematic_phase

        try:
            hz, rad = calibrate_kinematic_phase(low)
            mod_cfg = dataclasses.replace(mod_cfg, kinematic_phase_hz=hz, kinematic_phase_rad=rad)
            calibration = "measured"
        except MwError as err:  # a low level that cannot walk (e.g. an early checkpoint)
            calibration = f"failed: {err}"
    tracks = training_tracks(cfg.n_synthetic, cfg.n_standins, seed=0)
    bank = MusicBank.from_tracks(tracks)
    env = PhaseModulationVecEnv(low, bank, cfg.n_envs, mod_cfg, seed=cfg.seed, n_threads=cfg.n_threads)
    # The relative-phase layer multiplies raw cos/sin pairs, so the observations (all in [-1, 1])
    # are not rescaled for it; rewards are normalized either way.
    venv = VecNormalize(env, norm_obs=not cfg.relative_phase_features, norm_reward=True, clip_obs=10.0,
                        gamma=cfg.gamma)
    policy_kwargs = policy_kwargs_for(cfg)
    lr0, lr1 = cfg.learning_rate, cfg.learning_rate_final
    model = PPO(
        "MlpPolicy", venv, learning_rate=lambda progress: lr1 + (lr0 - lr1) * progress,
        n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range, ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm, seed=cfg.seed, device="cpu", verbose=0,
        policy_kwargs=policy_kwargs,
    )
    formats = ["csv", "tensorboard"] if quiet else ["stdout", "csv", "tensorboard"]
    model.set_logger(configure(str(out_dir / "tensorboard"), formats))
    callback = _callback(env, cfg)
    start = time.time()
    model.learn(total_timesteps=cfg.total_steps, callback=callback, progress_bar=progress_bar)
    wall = time.time() - start
    model.save(out_dir / "policy.zip")
    venv.save(str(out_dir / "vecnormalize.pkl"))
    try:
        low_rel = str(low_folder.resolve().relative_to(REPO_ROOT))
    except ValueError:
        low_rel = str(low_folder.resolve())
    steps = int(model.num_timesteps)
    sidecar = {
        "kind": "high_level_phase_modulator",
        "arm": cfg.arm,
        "reward": mod_cfg.reward,
        "ppo_config": config_to_dict(cfg),
        "modulation_config": config_to_dict(mod_cfg),
        "seed": cfg.seed,
        "git_commit": commit,
        "low_level": {"folder": low_rel, "shipped": low_folder.resolve() == low_level_dir("sim").resolve(),
                      "git_commit": getattr(low, "sidecar", {}).get("git_commit"),
                      "env_steps": getattr(low, "sidecar", {}).get("env_steps")},
        "footfall_calibration": calibration,
        "training_tracks": [t[0] for t in tracks],
        "held_out": list(TABLE1_IDS) + ["real-music set (mw_lib.music.real_music)"],
        "env_steps": steps,
        "low_level_steps": steps * 5,
        "physics_steps": steps * 25,
        "simulated_seconds": steps * 0.05,
        "wall_time_s": wall,
        "env_steps_per_s": steps / wall,
        "stopped_early_by_wall_budget": bool(callback.stopped_early),
        "command": training_command(out_dir, cfg, mod_cfg, low_folder),
    }
    if cfg.final_eval:
        sidecar["final_metrics"] = evaluate_table1(HighLevelPolicy.from_model(model, venv, sidecar), low)
    (out_dir / "policy.json").write_text(json.dumps(sidecar, indent=2, default=float))
    return sidecar


def table1_bank(seconds: float | None = None, n_offsets: int = 1):
    """Returns the Table I stand-ins (mLO1, mJS4, mJB1) as a MusicBank with their true beats; with
    n_offsets > 1 each from that many start phases (`mw_lib.music.training_music.start_phase_tracks`)."""
    from mw_lib.music.standins import STANDIN_SECONDS, standin_track
    from mw_lib.music.training_music import start_phase_tracks
    from mw_lib.paper import TABLE1_IDS
    from mw_lib.tasks.phase_modulation import MusicBank

    tracks = [(a, standin_track(a)[2], seconds or STANDIN_SECONDS) for a in TABLE1_IDS]
    return MusicBank.from_tracks(start_phase_tracks(tracks, n_offsets))


def evaluate_table1(high, low, seconds: float = 20.0) -> list[dict]:
    """Quick check of a modulator: metrics on the Table I stand-ins (true beats, no DR)."""
    from mw_lib.evaluation.rhythm import evaluate_bank

    return evaluate_bank(high, low, table1_bank(), seconds)


def training_command(out_dir, cfg: HighLevelConfig, mod_cfg: ModulationConfig, low_level) -> str:
    """The `python -m mw_lib train-high` command that reproduces a run: the output and low-level
    folders (repository-relative) and every HighLevelConfig and ModulationConfig field that differs
    from the command's defaults, the 'ours' arm's (`commands._common.config_flags`). A paper-arm
    run's own values are therefore spelled out, and `commands.train_high._apply_arm` keeps them;
    parsing the command back gives the run's configs (tests/test_recorded_commands.py)."""
    from mw_lib.commands._common import command_path, config_flags

    return " ".join(["python -m mw_lib train-high", f"--out {command_path(out_dir)}",
                     f"--low-level {command_path(low_level)}",
                     *config_flags(cfg, HighLevelConfig()), *config_flags(mod_cfg, ModulationConfig())])


def ship_seed(run_dir) -> Path:
    """Copies a finished modulator run into its seed folder (`mw_lib.policies.high_level.seed_dir`
    of its sidecar's arm, reward and seed) and points the shipped sidecar's command at that
    folder, repository-relative (`--out` is where the command writes, so rerunning it reproduces
    the shipped checkpoint)."""
    from mw_lib.policies.high_level import seed_dir
    from mw_lib.training.low_level import ship

    run_dir = Path(run_dir)
    side = json.loads((run_dir / "policy.json").read_text())
    dest = ship(run_dir, seed_dir(side["reward"], side["seed"], side.get("arm", "ours")))
    words = side["command"].split()
    if "--out" in words:
        dest_abs = dest.resolve()
        rel = dest_abs.relative_to(REPO_ROOT) if dest_abs.is_relative_to(REPO_ROOT) else dest_abs
        words[words.index("--out") + 1] = str(rel)
        # `python -m mw_lib train-high` writes under results/ only when told to (the old entry
        # point `python -m mw_lib.training.high_level` always could).
        if words[:3] == ["python", "-m", "mw_lib"] and str(rel).startswith("results/") \
                and "--allow-results" not in words:
            words.insert(words.index("--out"), "--allow-results")
    side["command"] = " ".join(words)
    side["shipped_from"] = str(run_dir.name)
    (dest / "policy.json").write_text(json.dumps(side, indent=2, default=float))
    return dest


def main(argv=None) -> int:
    """`python -m mw_lib.training.high_level ...` (and `python -m mw_lib.train_high_level ...`, the
    command older sidecars record): runs `python -m mw_lib train-high` with these flags, whose
    parser is the one (the old spellings --no-eval, --no-relative-phases are aliases there, --ship
    a flag of its own). As this entry point always did, it may write under results/
    (--allow-results), shows SB3's log (--no-quiet, on stderr), and prints the command's result as
    one JSON object. Returns the exit status."""
    import sys

    from mw_lib import cli

    argv = sys.argv[1:] if argv is None else list(argv)
    return cli.main(["train-high", "--allow-results", "--no-quiet", "--json", *argv])


if __name__ == "__main__":
    raise SystemExit(main())
