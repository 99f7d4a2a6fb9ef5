"""The command a training sidecar records reproduces the run's configs when parsed again."""

import dataclasses
import shlex

from mw_lib import REPO_ROOT, cli
from mw_lib.commands._common import config_from_args
from mw_lib.policies.grf_estimator import EstimatorConfig
from mw_lib.tasks.phase_modulation import ModulationConfig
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


def _train_high_configs(command: str):
    from mw_lib.commands.train_high import _apply_arm
    from mw_lib.training.high_level import HighLevelConfig

    args = _parse(command)
    assert args.command == "train-high"
    return args, _apply_arm(config_from_args(args, HighLevelConfig(), dest="ppo"),
                            config_from_args(args, ModulationConfig(), dest="task"))


def test_train_high_command_round_trips_both_arms():
    from mw_lib.training.high_level import arm_configs
    from mw_lib.training.high_level import training_command as high_level_command

    low = REPO_ROOT / "results" / "checkpoints" / "low_level_sim"
    for arm, reward in (("ours", "reward1"), ("paper", "rhythm"), ("paper", "reward2")):
        cfg, mod = arm_configs(arm, reward, seed=3, total_steps=123_456, n_envs=16)
        mod = dataclasses.replace(mod, segment_seconds=12.5)
        cmd = high_level_command(REPO_ROOT / "runs" / f"hl_{arm}", cfg, mod, low)
        assert "--out runs/hl_" in cmd and "--low-level results/checkpoints/low_level_sim" in cmd
        args, (cfg_back, mod_back) = _train_high_configs(cmd)
        assert (cfg_back, mod_back) == (cfg, mod), arm
        assert str(args.low_level) == "results/checkpoints/low_level_sim"


def test_ship_seed_points_the_command_at_results_and_allows_writing_there(tmp_path, monkeypatch):
    import json

    from mw_lib.training import high_level, low_level
    from mw_lib.policies import high_level as hl_policies

    run = tmp_path / "run"
    run.mkdir()
    cmd = "python -m mw_lib train-high --out runs/hl --low-level results/checkpoints/low_level_sim --seed 2"
    (run / "policy.json").write_text(json.dumps({"reward": "rhythm", "seed": 2, "arm": "ours", "command": cmd}))
    dest = REPO_ROOT / "results" / "checkpoints" / "high_level_rhythm_s2"
    monkeypatch.setattr(hl_policies, "seed_dir", lambda reward, seed, arm: dest)
    written = {}
    monkeypatch.setattr(low_level, "ship", lambda run_dir, d: d)
    monkeypatch.setattr(high_level.Path, "write_text",
                        lambda self, text: written.__setitem__(str(self), text))
    high_level.ship_seed(run)
    side = json.loads(written[str(dest / "policy.json")])
    words = side["command"].split()
    assert words[words.index("--out") + 1] == "results/checkpoints/high_level_rhythm_s2"
    assert "--allow-results" in words
    args = _parse(side["command"])
    assert args.allow_results and str(args.out) == "results/checkpoints/high_level_rhythm_s2"


def test_a_relative_path_typed_at_the_root_is_recorded_relative(monkeypatch):
    """`--init results/checkpoints/low_level_sim` typed in the repository root (a relative path)
    is recorded as typed; it once raised ValueError after a whole fine-tune had run."""
    from mw_lib.commands._common import command_path

    monkeypatch.chdir(REPO_ROOT)
    assert command_path("results/checkpoints/low_level_sim") == "results/checkpoints/low_level_sim"
    assert command_path(REPO_ROOT / "runs" / "x") == "runs/x"
    cmd = fine_tune_command("constant", "results/checkpoints/low_level_sim", "runs/ft_constant",
                            FINE_TUNE_PPO, None, 0)
    assert "--init results/checkpoints/low_level_sim" in cmd and "--out runs/ft_constant" in cmd
