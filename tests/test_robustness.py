"""The robustness protocol: randomization actually applied, slopes, the command's numbers."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from mw_lib.evaluation import robustness as rb
from mw_lib.go1.physics import gravity_in_base
from mw_lib.tasks.phase_tracking import BatchedPhaseTracking, DomainRandomization, TaskConfig, world_to_base


def test_world_to_base_matches_gravity_and_rotates():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    down = np.tile([0.0, 0.0, -1.0], (20, 1))
    np.testing.assert_allclose(world_to_base(q, down), gravity_in_base(q), atol=1e-12)
    # A 90-degree yaw (about z): the world x axis is the base's -y axis.
    yaw = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(world_to_base(yaw, np.array([1.0, 0.0, 0.0])), [0.0, -1.0, 0.0], atol=1e-12)


def test_wide_randomization_is_applied_within_its_ranges():
    cfg = dataclasses.replace(TaskConfig(), randomization=rb.WIDE)
    env = BatchedPhaseTracking(12, cfg, seed=3)
    env.reset()
    applied = pd.DataFrame(rb.applied_randomization(env))
    assert applied["friction_scale"].between(0.4, 1.5).all()
    assert applied["added_mass_kg"].between(-1.0, 2.5).all()
    assert applied["motor_strength"].between(0.8, 1.2).all()
    assert applied["latency_s"].between(0.0, 0.04 + 1e-12).all()
    assert (applied["slope_deg"] == 0).all()
    # The draws differ between robots (a range, not one value).
    assert applied["friction_scale"].std() > 0.05 and applied["added_mass_kg"].std() > 0.3


def test_slope_tilts_gravity_and_the_imu_reads_it_as_configured():
    """On a 6-degree slope gravity is tilted by 6 degrees; the 'true' reading is the tilted
    gravity in the base frame, the 'level' one the world's vertical in it, 6 degrees apart."""
    for reading in ("true", "level"):
        dr = dataclasses.replace(rb.SLOPE, slope_range_deg=(6.0, 6.0), gravity_reading=reading)
        env = BatchedPhaseTracking(3, dataclasses.replace(TaskConfig(), randomization=dr), seed=1)
        env.reset()
        applied = pd.DataFrame(rb.applied_randomization(env))
        np.testing.assert_allclose(applied["slope_deg"], 6.0, atol=1e-9)
        assert applied["slope_azimuth_deg"].std() > 1.0  # a direction drawn per robot
        for m, down in zip(env.models, env.core.gravity_world):
            np.testing.assert_allclose(m.opt.gravity, 9.81 * down, atol=1e-9)
        quat = env.layout.base_quaternion(env.sensordata)
        true_g = world_to_base(quat, env.core.gravity_world)
        level_g = gravity_in_base(quat)
        apart = np.degrees(np.arccos(np.clip(np.sum(true_g * level_g, axis=1), -1, 1)))
        np.testing.assert_allclose(apart, 6.0, atol=1e-6)
        observed = env.observe(noise=False)[:, 3:6]
        np.testing.assert_allclose(observed, true_g if reading == "true" else level_g, atol=1e-12)


def test_no_slope_keeps_the_random_draws():
    """Opening the slope fields changed nothing for a randomization without a slope."""
    env_a = BatchedPhaseTracking(4, TaskConfig(), seed=5)
    env_a.reset()
    a = rb.applied_randomization(env_a)
    cfg = dataclasses.replace(TaskConfig(), randomization=dataclasses.replace(
        TaskConfig().randomization, slope_range_deg=(0.0, 0.0), gravity_reading="level"))
    env_b = BatchedPhaseTracking(4, cfg, seed=5)
    env_b.reset()
    assert rb.applied_randomization(env_b) == a


def test_bad_randomization_fields_are_refused():
    with pytest.raises(ValueError, match="gravity_reading"):
        DomainRandomization(gravity_reading="sideways")
    with pytest.raises(ValueError, match="slope_range_deg"):
        DomainRandomization(slope_range_deg=(5.0, 2.0))


def test_summarize_hand_computed():
    table = pd.DataFrame({"freq_hz_cmd": [1.6, 1.9, 2.6, 3.9], "fell": [True, False, True, False],
                          "fall_cause": ["height", None, "tilt", None],
                          "deviation_mean_hz": [np.nan, -0.02, np.nan, 0.04],
                          "deviation_var": [np.nan, 0.001, np.nan, 0.003]})
    s = rb.summarize(table)
    assert s["episodes"] == 4 and s["falls"] == 2 and s["fall_share"] == 0.5
    assert s["falls_by_freq_hz"] == {"1.5-2.0": 1, "2.0-2.5": 0, "2.5-3.0": 1, "3.0-3.5": 0, "3.5-4.0": 0}
    assert s["falls_by_cause"] == {"height": 1, "tilt": 1}
    assert s["deviation_abs_median_hz"] == pytest.approx(0.03)
    assert s["deviation_var_median"] == pytest.approx(0.002)


def test_robustness_command_on_two_short_episodes(tmp_path):
    out = tmp_path / "episodes.csv"
    proc = subprocess.run([sys.executable, "-m", "mw_lib", "robustness", "--episodes", "2", "--seconds", "4.5",
                           "--randomization", "wide", "--seed", "7", "--episodes-out", str(out), "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    table = pd.read_csv(out)
    assert res["episodes"] == 2 == len(table)
    assert res["falls"] == int(table["fell"].sum())
    assert table["freq_hz_cmd"].between(1.5, 4.0).all()
    assert table["friction_scale"].between(0.4, 1.5).all()
    stood = table[~table["fell"]]
    # A robot that kept walking stepped near its command (the shipped policy tracks within 0.1 Hz).
    assert (stood["deviation_mean_hz"].abs() < 0.3).all()
    assert (stood["n_cycles"] > 0).all()


def test_robustness_command_refuses_bad_input():
    proc = subprocess.run([sys.executable, "-m", "mw_lib", "robustness", "--freq-range", "3", "9", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3 and "trained range" in proc.stderr


def test_mixed_gravity_reading_draws_both_per_episode():
    dr = dataclasses.replace(rb.SLOPE, slope_range_deg=(6.0, 6.0), gravity_reading="mixed")
    env = BatchedPhaseTracking(16, dataclasses.replace(TaskConfig(), randomization=dr), seed=2)
    env.reset()
    flags = env.core.reads_true_gravity
    assert 0 < flags.sum() < 16
    quat = env.layout.base_quaternion(env.sensordata)
    expected = np.where(flags[:, None], world_to_base(quat, env.core.gravity_world), gravity_in_base(quat))
    np.testing.assert_allclose(env.observe(noise=False)[:, 3:6], expected, atol=1e-12)


def test_on_step_sees_every_control_step_and_changes_nothing():
    from mw_lib.policies.registry import load_low_level

    policy = load_low_level("sim")
    calls = []
    kw = dict(seconds=4.5, seed=5, batch_size=1, progress=False)
    plain = rb.robustness_episodes(policy, rb.ROUGH, 2, **kw)
    hooked = rb.robustness_episodes(policy, rb.ROUGH, 2, on_step=lambda b, step, env: calls.append(
        (b, step, env.n, env.state.shape[0])), **kw)
    pd.testing.assert_frame_equal(plain, hooked)
    steps = int(round(4.5 / 0.01))
    assert [(b, s) for b, s, *_ in calls] == [(b, s) for b in range(2) for s in range(steps)]
    assert all(n == 1 == rows for *_, n, rows in calls)
