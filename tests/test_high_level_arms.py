"""The two arms of the high-level experiment: 'paper' (the paper's stage 2, nothing added) and
'ours' (this project's additions): the switch changes exactly the documented pieces."""

import dataclasses

import numpy as np
import pytest

from mw_lib.tasks import phase_modulation as pm
from mw_lib.training.high_level import (ARM_DIFFERENCES, ARMS, PAPER_DELTA_OMEGA_MAX, HighLevelConfig,
                                     arm_configs, check_arm, policy_kwargs_for)


def _differences(a, b):
    da, db = dataclasses.asdict(a), dataclasses.asdict(b)
    return {k for k in da if k != "arm" and da[k] != db[k]}


@pytest.mark.parametrize("reward", pm.REWARDS)
def test_arms_differ_exactly_in_the_documented_pieces(reward):
    ours_high, ours_mod = arm_configs("ours", reward)
    paper_high, paper_mod = arm_configs("paper", reward)
    assert ours_high == HighLevelConfig() and ours_mod == pm.ModulationConfig(reward=reward)
    assert (ours_high.arm, paper_high.arm) == ARMS
    found = {("high", k) for k in _differences(ours_high, paper_high)} | \
            {("modulation", k) for k in _differences(ours_mod, paper_mod)}
    assert found == set(ARM_DIFFERENCES)
    assert paper_mod.reward == reward


def test_paper_arm_has_no_filter_no_costs_no_calibration_and_a_plain_mlp():
    high, mod = arm_configs("paper", "reward1", seed=3, total_steps=1000)
    assert (high.seed, high.total_steps) == (3, 1000)
    assert mod.delta_omega_rate_cost == mod.delta_omega_cost == 0.0
    assert mod.delta_omega_filter_cycles == mod.delta_omega_filter_s == 0.0
    assert mod.kinematic_phase_hz == () and not high.calibrate_footfall
    assert mod.delta_omega_max == pytest.approx(2 * np.pi * 1.5) == PAPER_DELTA_OMEGA_MAX
    # No filter: the oscillators run at the command as it comes, step after step.
    filt = pm.DeltaOmegaFilter(3, mod)
    for command in ([1.0, -2.0, 0.5], [-4.0, 3.0, 0.0], [9.0, 0.1, -0.3]):
        assert np.allclose(filt(np.array(command), np.full(3, 2.0)), command)
    # Ours averages over one gait cycle: a single step of a new command moves it only part way.
    ours = pm.DeltaOmegaFilter(1, arm_configs("ours")[1])
    assert abs(ours(np.array([1.0]), np.array([2.0]))[0]) < 0.5
    # A plain MLP: no feature layer, tanh 64-64 for the policy and the value function.
    kwargs = policy_kwargs_for(high)
    assert "features_extractor_class" not in kwargs
    assert kwargs["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}
    assert "features_extractor_class" in policy_kwargs_for(arm_configs("ours")[0])


def test_check_arm_refuses_a_paper_run_with_an_addition():
    high, mod = arm_configs("paper")
    check_arm(high, mod)
    with pytest.raises(ValueError, match="rate cost"):
        check_arm(high, dataclasses.replace(mod, delta_omega_rate_cost=0.25))
    with pytest.raises(ValueError, match="relative-phase layer"):
        check_arm(dataclasses.replace(high, relative_phase_features=True), mod)
    with pytest.raises(ValueError, match="footfall calibration"):
        check_arm(high, dataclasses.replace(mod, kinematic_phase_hz=(2.0,), kinematic_phase_rad=(3.4,)))
    with pytest.raises(ValueError, match="arm must be"):
        arm_configs("mine")
    check_arm(*arm_configs("ours"))  # ours may carry everything


def test_paper_arm_checkpoints_have_their_own_folders():
    from mw_lib.policies.high_level import seed_dir

    assert seed_dir("rhythm", 2).name == "high_level_rhythm_s2"
    assert seed_dir("rhythm", 2, "paper").name == "high_level_paper_rhythm_s2"


def test_train_high_command_takes_the_paper_arm_defaults():
    from mw_lib.commands.train_high import _apply_arm
    from mw_lib.errors import MwError

    ours_high, ours_mod = arm_configs("ours", "reward2")
    # `--arm paper --seed 2`: every other field from the paper arm.
    high, mod = _apply_arm(dataclasses.replace(ours_high, arm="paper", seed=2), ours_mod)
    paper_high, paper_mod = arm_configs("paper", "reward2", seed=2)
    assert (high, mod) == (paper_high, paper_mod)
    check_arm(high, mod)
    # A flag given explicitly wins, and check_arm then refuses an addition.
    high, mod = _apply_arm(dataclasses.replace(ours_high, arm="paper"),
                           dataclasses.replace(ours_mod, delta_omega_rate_cost=0.5))
    with pytest.raises(ValueError, match="rate cost"):
        check_arm(high, mod)
    assert _apply_arm(ours_high, ours_mod) == (ours_high, ours_mod)
    with pytest.raises(MwError, match="--arm"):
        _apply_arm(dataclasses.replace(ours_high, arm="other"), ours_mod)


def test_summaries_over_seeds_and_start_phases_by_hand():
    import pandas as pd

    from mw_lib.evaluation.rhythm import split_start_column, start_phase_summary, summarize_over_seeds

    t = pd.DataFrame({"arm": ["paper"] * 3 + ["ours"] * 3, "reward": ["rhythm"] * 6,
                      "seed": [1, 2, 3, 1, 2, 3], "track": ["mJS4"] * 6,
                      "dt_max_s": [0.1, 0.2, 0.6, 0.01, 0.02, 0.03], "dt_mean_s": [0.0] * 6,
                      "beat_f_measure": [1.0] * 6, "omega_std": [1.0, 2.0, 3.0, 0.01, 0.01, 0.01],
                      "fell": [False, True, False, False, False, False]})
    s = summarize_over_seeds(t)
    paper = s.loc[("paper", "mJS4", "rhythm")]
    assert paper["dt_max_s_mean"] == pytest.approx(0.3)
    assert paper["omega_std_std"] == pytest.approx(1.0)  # ddof 1 of (1, 2, 3)
    assert (paper["falls"], paper["seeds"]) == (1, 3)
    assert s.loc[("ours", "mJS4", "rhythm")]["falls"] == 0
    sp = split_start_column(t.assign(track=[f"mJS4_o{k}" for k in (0, 1, 2, 0, 1, 2)]).drop(columns="seed"))
    assert list(sp["start"]) == [0, 1, 2, 0, 1, 2] and set(sp["track"]) == {"mJS4"}
    summ = start_phase_summary(sp)
    row = summ.loc[("paper", "rhythm", "mJS4")]
    assert (row["dt_max_worst"], row["starts_over_50ms"], row["starts"]) == (0.6, 3, 3)
    assert summ.loc[("ours", "rhythm", "mJS4")]["starts_over_50ms"] == 0


def test_evaluate_policies_keys_every_walk():
    from mw_lib.evaluation.rhythm import METRIC_KEYS, evaluate_policies
    from mw_lib.policies.high_level import ZeroModulator
    from tests.test_phase_modulation import ZeroLowLevel, steady_bank

    bank = steady_bank(seconds=8.0)
    table = evaluate_policies({("paper", "rhythm", 1): ZeroModulator(), ("ours", "rhythm", 1): ZeroModulator()},
                              ZeroLowLevel(), bank, seconds=6.0, warmup_s=2.0, key_names=("arm", "reward", "seed"))
    assert list(table.columns) == ["arm", "reward", "seed", "track", *METRIC_KEYS]
    assert len(table) == 2 and set(table["arm"]) == {"paper", "ours"}
    # Same modulator, same walk: the two rows agree.
    a, b = table.iloc[0], table.iloc[1]
    for k in METRIC_KEYS:
        assert a[k] == b[k] or (np.isnan(a[k]) and np.isnan(b[k]))
    with pytest.raises(Exception, match="key names"):
        evaluate_policies({("paper",): ZeroModulator()}, ZeroLowLevel(), bank, 6.0, key_names=("arm", "seed"))


def test_ship_seed_puts_a_run_in_its_arms_folder(tmp_path, monkeypatch):
    import json

    from mw_lib.policies import high_level as hl
    from mw_lib.training.high_level import ship_seed
    from mw_lib.training.low_level import SHIPPED_FILES

    monkeypatch.setattr(hl, "CHECKPOINTS_DIR", tmp_path / "checkpoints")
    run = tmp_path / "run"
    (run / "tensorboard").mkdir(parents=True)
    for name in SHIPPED_FILES:
        (run / name).write_text("x")
    (run / "tensorboard" / "progress.csv").write_text("a,b\n1,2\n")
    (run / "policy.json").write_text(json.dumps({"arm": "paper", "reward": "reward2", "seed": 2,
                                                 "command": f"python -m x --arm paper --out {run} --seed 2"}))
    dest = ship_seed(run)
    assert dest == tmp_path / "checkpoints" / "high_level_paper_reward2_s2"
    side = json.loads((dest / "policy.json").read_text())
    assert f"--out {dest}" in side["command"] and (dest / "progress.csv").exists()


@pytest.mark.parametrize("reward", ["rhythm", "reward1"])
def test_a_paper_arm_task_pays_its_reward_alone_and_applies_the_command_as_it_comes(reward):
    from tests.test_phase_modulation import ScriptedLowLevel, ZeroLowLevel, steady_bank

    bank = steady_bank()
    _, mod = arm_configs("paper", reward)
    mod = dataclasses.replace(mod, segment_seconds=2.0, low_level_randomization=False)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 1, mod)
    task.low = ScriptedLowLevel(1, phi0_rf=np.array([bank.theta[0]]))
    task.reset(starts=np.zeros(1, dtype=int))
    for a in (0.5, -0.2, 0.1):
        _, r, _, _ = task.step(np.array([a]))
        # No rate or effort cost, no shaping: the reward is the reward term itself.
        assert set(task.last_terms) <= {"rhythm", "reward1"}
        assert r[0] == pytest.approx(task.last_terms[reward][0])
        # No filter: omega_tilde = 2 pi f_m + bound x action, at once.
        assert task.omega_tilde[0] == pytest.approx(2 * np.pi * 2.0 + PAPER_DELTA_OMEGA_MAX * a)
