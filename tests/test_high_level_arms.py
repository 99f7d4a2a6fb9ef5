"""The two arms of the high-level experiment: 'paper' (the paper's stage 2, nothing added) and
'ours' (this project's additions): the switch changes exactly the documented pieces."""

import dataclasses

import numpy as np
import pytest

from mw_lib.tasks import phase_modulation as pm
from mw_lib.train_high_level import (ARM_DIFFERENCES, ARMS, PAPER_DELTA_OMEGA_MAX, HighLevelConfig,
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
    from mw_lib.rhythm import seed_dir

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
