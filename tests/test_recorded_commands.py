"""The command a training sidecar records reproduces the run's configs when parsed again."""

import dataclasses
import shlex

from mw_lib import REPO_ROOT, cli
from mw_lib.commands._common import config_from_args
from mw_lib.policies.grf_estimator import EstimatorConfig
from mw_lib.tasks.phase_tracking import DomainRandomization, TaskConfig
from mw_lib.training.grf import FINE_TUNE_PPO, fine_tune_command
from mw_lib.training.low_level import PPOConfig, training_command


def _parse(command: str):
    argv = shlex.split(command)
    assert argv[:3] == ["python", "-m", "mw_lib"]
    return cli.build_parser(argv[3:]).parse_args(argv[3:])


def test_train_low_command_round_trips_every_changed_field():
    ppo = dataclasses.replace(PPOConfig(), total_steps=3_000_000, seed=1, n_envs=128, n_steps=64,
                              learning_rate=1e-4, learning_rate_final=2e-5, net_arch=(128, 64), target_kl=None)
    dr = DomainRandomization(friction_range=(0.4, 1.5), added_mass_range_kg=(-1.0, 2.5), latency_range_s=(0.0, 0.04),
                             push_interval_s=3.0, slope_range_deg=(0.0, 8.0), gravity_reading="mixed")
    task = dataclasses.replace(TaskConfig(), randomization=dr, trajectory_prior=False, feet_only=False)
    cmd = training_command(REPO_ROOT / "runs" / "x", ppo, task, REPO_ROOT / "results" / "checkpoints" / "low_level_sim")
    assert "/tmp" not in cmd and "--out runs/x" in cmd and "--init results/checkpoints/low_level_sim" in cmd
    args = _parse(cmd)
    assert config_from_args(args, PPOConfig(), dest="ppo") == ppo
    assert config_from_args(args, TaskConfig(), dest="task") == task


def test_train_grf_command_round_trips():
    ppo = dataclasses.replace(FINE_TUNE_PPO, total_steps=3_000_000, seed=1, n_envs=128, n_steps=64)
    est = dataclasses.replace(EstimatorConfig(), hidden=(64, 64), epochs=2)
    cmd = fine_tune_command("predicted", REPO_ROOT / "results/checkpoints/low_level_sim", REPO_ROOT / "runs/ft",
                            ppo, est, 180)
    args = _parse(cmd)
    assert config_from_args(args, FINE_TUNE_PPO, dest="ppo") == ppo
    assert config_from_args(args, EstimatorConfig(), dest="estimator") == est
    assert args.rho_iterations == 180 and args.source == "predicted"


def test_train_beats_command_round_trips_every_field():
    from mw_lib.music.train_beats import BeatTrainConfig, command_for

    cfg = dataclasses.replace(BeatTrainConfig(), variant="online", channels=16, epochs=7, diff_input=False,
                              n_dance_validation=0, lr=1e-3, seed=3)
    cmd = command_for(cfg, "results/checkpoints/beat_tracker/online")
    argv = shlex.split(cmd)
    # The old entry point the sidecars record forwards its flags to `python -m mw_lib train-beats`.
    assert argv[:3] == ["python", "-m", "mw_lib.music.train_beats"]
    args = cli.build_parser(["train-beats"]).parse_args(["train-beats", *argv[3:]])
    assert config_from_args(args, BeatTrainConfig(), dest="cfg") == cfg
    assert str(args.out) == "results/checkpoints/beat_tracker/online"
