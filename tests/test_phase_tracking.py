"""The low-level phase-tracking task: spec, determinism, observation layout, oscillators in the loop."""

import dataclasses

import numpy as np
import pytest

from mw_lib import oscillator as osc
from mw_lib.errors import ObservationError
from mw_lib.go1 import constants as c
from mw_lib.tasks import phase_tracking as pt
from mw_lib.tasks.vec_env import PhaseTrackingGymEnv, PhaseTrackingVecEnv

QUIET = dataclasses.replace(pt.TaskConfig(), randomization=pt.NO_RANDOMIZATION)


def test_observation_has_53_elements_in_the_stated_order():
    assert pt.OBSERVATION_SIZE == 53
    assert list(pt.OBSERVATION_LAYOUT) == ["base_angular_velocity", "gravity_in_base",
                                           "velocity_command", "joint_angles", "joint_velocities",
                                           "oscillator_phases", "previous_action"]
    env = pt.BatchedPhaseTracking(2, QUIET, seed=0)
    env.reset()
    env.set_commands(0.8, 2.0)
    action = np.full((2, 12), 0.3)
    obs = env.step(action)[0]
    np.testing.assert_allclose(obs[:, pt.observation_index("velocity_command")], [[0.8, 0, 0]] * 2)
    np.testing.assert_allclose(obs[:, pt.observation_index("previous_action")], action)
    np.testing.assert_allclose(obs[:, pt.observation_index("oscillator_phases")],
                               osc.observation(env.core.phi))
    # MuJoCo computes sensors before it integrates, so the readings are those of the state at the
    # start of the last 2-ms physics step.
    before_last = env._rollout_out[0][:, -2]
    np.testing.assert_allclose(obs[:, pt.observation_index("joint_angles")],
                               before_last[:, 1 + 7:1 + 19] - c.HOME_JOINT_POSE)
    np.testing.assert_allclose(obs[:, pt.observation_index("joint_velocities")],
                               before_last[:, 1 + 19 + 6:1 + 19 + 18])
    gravity = obs[:, pt.observation_index("gravity_in_base")]
    np.testing.assert_allclose(np.linalg.norm(gravity, axis=1), 1.0, atol=1e-9)
    assert np.all(gravity[:, 2] < -0.9)  # standing up


def test_wrong_shapes_are_named():
    with pytest.raises(ObservationError, match="53 elements"):
        pt.check_observation(np.zeros(52))
    env = pt.BatchedPhaseTracking(1, QUIET, seed=0)
    env.reset()
    with pytest.raises(ObservationError, match="actions of shape"):
        env.step(np.zeros((1, 11)))


def test_same_seed_and_actions_give_identical_trajectories():
    def run(seed):
        env = pt.BatchedPhaseTracking(3, pt.TaskConfig(), seed=seed)
        out = [env.reset()]
        rng = np.random.default_rng(1)
        for _ in range(30):
            out.append(env.step(rng.uniform(-1, 1, (3, 12)))[0])
        return np.array(out)

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_oscillators_are_integrated_at_1khz_inside_the_physics_loop():
    """With constant G the phases follow the oscillator ODE exactly, two 1-ms steps per 2-ms physics step."""
    cfg = dataclasses.replace(QUIET, grf_source="constant")
    env = pt.BatchedPhaseTracking(1, cfg, seed=0)
    env.reset()
    env.set_commands(0.8, 2.5)
    phi = env.core.phi.copy()
    for _ in range(20):
        env.step(np.zeros((1, 12)))
    omega_tilde, sigma, xi = osc.mode_parameters(np.array([0.8]), 2 * np.pi * np.array([2.5]))
    grf = np.full((1, 4), osc.CONSTANT_G)
    for _ in range(20 * pt.N_SUBSTEPS * 2):
        phi = osc.wrap(phi + 1e-3 * osc.phase_rate(phi, grf, omega_tilde, sigma, xi))
    np.testing.assert_allclose(env.core.phi, phi, atol=1e-9)


def test_walk_mode_initial_phases_put_the_lighter_diagonal_in_swing():
    env = pt.BatchedPhaseTracking(1, QUIET, seed=0)
    env.reset()
    env.set_commands(0.8, 2.0)
    forces = env.layout.foot_forces(env.sensordata)[0]
    in_m = osc.lower_load_pair(forces)
    np.testing.assert_allclose(env.core.phi[0], np.where(in_m, np.pi / 2, 3 * np.pi / 2))
    env.set_commands(0.0, 2.0)  # stand
    np.testing.assert_allclose(env.core.phi[0], 3 * np.pi / 2)


def test_commands_are_drawn_over_the_configured_ranges():
    cfg = dataclasses.replace(QUIET, stand_probability=0.2)
    env = pt.BatchedPhaseTracking(400, cfg, seed=0)
    env.core.sample_commands(np.arange(400))
    vx, f = env.core.vx_cmd, env.core.freq_hz
    stand = vx == 0.0
    assert 0.1 < stand.mean() < 0.3
    assert np.all((vx[~stand] >= 0.6) & (vx[~stand] <= 1.0))
    assert np.all((f >= 1.0) & (f <= 4.0)) and f.min() < 1.2 and f.max() > 3.8


def test_log_frequency_sampling_draws_uniformly_in_log_f():
    cfg = dataclasses.replace(QUIET, stand_probability=0.0, freq_sampling="log")
    env = pt.BatchedPhaseTracking(4000, cfg, seed=0)
    env.core.sample_commands(np.arange(4000))
    f = env.core.freq_hz
    assert np.all((f >= 1.0) & (f <= 4.0))
    # Uniform in log f over [1, 4]: half the draws below 2 Hz (uniform in f: a third).
    assert abs(np.mean(f < 2.0) - 0.5) < 0.03
    with pytest.raises(ValueError, match="freq_sampling"):
        dataclasses.replace(QUIET, freq_sampling="loguniform")


def test_action_latency_delays_the_new_targets_by_whole_physics_steps():
    core = pt.PhaseTrackingCore(2, QUIET, None, np.random.default_rng(0))
    core.latency_substeps[:] = [0, 3]
    old = core.last_targets.copy()
    new = old + 0.1
    seq = core.control_sequence(new)
    np.testing.assert_allclose(seq[0], np.repeat(new[:1], pt.N_SUBSTEPS, 0))
    np.testing.assert_allclose(seq[1, :3], np.repeat(old[1:], 3, 0))
    np.testing.assert_allclose(seq[1, 3:], np.repeat(new[1:], 2, 0))


def test_falls_terminate_the_episode():
    env = pt.BatchedPhaseTracking(1, QUIET, seed=0)
    env.reset()
    nq = env.models[0].nq
    env.state[0, 1 + 3:1 + 7] = [np.cos(0.6), np.sin(0.6), 0, 0]  # roll 69 degrees
    _, _, terminated, _ = env.step(np.zeros((1, 12)))
    assert terminated[0]
    assert nq == 19


def test_a_fall_penalty_is_paid_once_by_the_robot_that_falls():
    """Robot 0 is rolled past 60 degrees, robot 1 stands: only robot 0's reward differs, by the
    penalty itself (a lump sum, not times the 10-ms control step), logged as the 'fall' term."""
    rewards = []
    for penalty in (0.0, -10.0):
        env = pt.BatchedPhaseTracking(2, dataclasses.replace(QUIET, fall_penalty=penalty), seed=0)
        env.reset()
        env.state[0, 1 + 3:1 + 7] = [np.cos(0.6), np.sin(0.6), 0, 0]  # roll 69 degrees
        _, reward, terminated, _ = env.step(np.zeros((2, 12)))
        assert terminated.tolist() == [True, False]
        rewards.append(reward)
        assert ("fall" in env.last_terms) == bool(penalty)
    np.testing.assert_allclose(rewards[1] - rewards[0], [-10.0, 0.0])
    np.testing.assert_allclose(env.last_terms["fall"], [-10.0, 0.0])
    with pytest.raises(ValueError, match="fall_penalty is a penalty"):
        dataclasses.replace(QUIET, fall_penalty=1.0)


def test_reward_terms_are_reported_separately():
    env = pt.BatchedPhaseTracking(2, QUIET, seed=0)
    env.reset()
    _, reward, _, _ = env.step(np.zeros((2, 12)))
    terms = env.last_terms
    assert {"tracking_lin_vel", "stance_grf", "swing_grf", "torques", "orientation"} <= set(terms)
    np.testing.assert_allclose(sum(terms.values()), reward)


def test_gym_adapter_passes_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(PhaseTrackingGymEnv(QUIET), warn=False)


def test_vec_env_auto_resets_and_reports_episodes():
    cfg = dataclasses.replace(QUIET, episode_seconds=0.05)
    venv = PhaseTrackingVecEnv(2, cfg, seed=0, n_threads=1)
    venv.reset()
    for _ in range(5):
        obs, _, done, infos = venv.step(np.zeros((2, 12)))
    assert done.all()
    assert infos[0]["TimeLimit.truncated"] and infos[0]["episode"]["l"] == 5
    assert infos[0]["terminal_observation"].shape == (53,)


def test_dm_control_task_conforms_to_its_spec_and_steps_the_oscillators():
    env = pt.phase_tracking(random=0, config=QUIET, time_limit=0.5)
    spec = env.observation_spec()
    ts = env.reset()
    phases = []
    while not ts.last():
        for name, value in ts.observation.items():
            assert value.shape == spec[name].shape and np.all(np.isfinite(value)), name
        ts = env.step(np.zeros(12))
        phases.append(env.task.core.phi[0].copy())
    assert len(phases) == 50
    assert not np.allclose(phases[0], phases[-1])  # the oscillators run inside the physics loop


def test_a_step_without_the_reward_has_the_same_dynamics():
    """`step(compute_reward=False)` (the real-time loop's) leaves out only the reward terms."""
    envs = [pt.BatchedPhaseTracking(2, pt.TaskConfig(), seed=4) for _ in range(2)]
    for env in envs:
        env.reset()
    actions = np.random.default_rng(5).uniform(-1, 1, (30, 2, 12))
    for a in actions:
        with_r = envs[0].step(a, record=True)
        without = envs[1].step(a, record=True, compute_reward=False)
        np.testing.assert_array_equal(with_r[0], without[0])  # observations
        np.testing.assert_array_equal(with_r[2], without[2])  # terminations
        np.testing.assert_array_equal(with_r[4]["grf"], without[4]["grf"])
    assert np.isfinite(with_r[1]).all() and np.isnan(without[1]).all()
    assert envs[0].last_terms and envs[1].last_terms == {}
    np.testing.assert_array_equal(envs[0].state, envs[1].state)


def test_the_task_drives_its_prior_with_the_configured_swing_apexes():
    """`TaskConfig.prior_swing_height_m` reaches the servo targets: with the front apex raised the
    front legs' targets move and the hind legs' stay the same; bad heights are refused."""
    envs = [pt.BatchedPhaseTracking(2, dataclasses.replace(QUIET, prior_swing_height_m=h), seed=0)
            for h in ((0.07, 0.07), (0.10, 0.07))]
    for env in envs:
        env.reset()
        env.set_commands(0.8, np.array([2.0, 3.5]))
    base, high = (env.core.targets(np.zeros((2, 12))) for env in envs)
    np.testing.assert_array_equal(high[:, 6:], base[:, 6:])
    swing_front = np.mod(envs[0].core.phi[:, :2], 2 * np.pi) < np.pi
    assert swing_front.any()
    moved = np.abs(high[:, :6] - base[:, :6]).reshape(2, 2, 3).max(axis=-1) > 1e-9
    np.testing.assert_array_equal(moved, swing_front)
    for bad in ((0.2, 0.07), (0.07,), (-0.01, 0.07)):
        with pytest.raises(ValueError, match="prior_swing_height_m"):
            dataclasses.replace(QUIET, prior_swing_height_m=bad)
