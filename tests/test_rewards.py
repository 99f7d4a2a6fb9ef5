"""Hand-computed checks of the reward terms (mw_lib/tasks/rewards.py, DESIGN.md section 3)."""

import dataclasses

import numpy as np
import pytest

from mw_lib.tasks import rewards

PI = np.pi


def test_phase_reward_rewards_stance_force_and_penalizes_swing_force():
    stance, swing = np.full((1, 4), 1.5 * PI), np.full((1, 4), 0.5 * PI)
    g = np.full((1, 4), 0.5)
    np.testing.assert_allclose(rewards.phase_reward(stance, g), [2.0])
    np.testing.assert_allclose(rewards.phase_reward(swing, g), [-2.0])
    np.testing.assert_allclose(rewards.phase_reward(swing, np.zeros((1, 4))), [0.0])
    # A trot with the stance pair loaded: +1 (2 x 0.5); the same loads on the swing pair: -1.
    trot = np.array([[1.5 * PI, 0.5 * PI, 0.5 * PI, 1.5 * PI]])
    np.testing.assert_allclose(rewards.phase_reward(trot, [[0.5, 0, 0, 0.5]]), [1.0])
    np.testing.assert_allclose(rewards.phase_reward(trot, [[0, 0.5, 0.5, 0]]), [-1.0])


def test_phase_reward_is_stance_minus_swing_half():
    rng = np.random.default_rng(0)
    phi, g = rng.uniform(0, 2 * PI, (50, 4)), rng.uniform(0, 1, (50, 4))
    np.testing.assert_allclose(rewards.phase_reward(phi, g),
                               rewards.stance_grf_reward(phi, g) - rewards.cost_swing_grf(phi, g))


def test_rhythm_reward_is_one_in_phase_and_smallest_in_anti_phase():
    theta = np.full(181, 1.5 * PI)
    offsets = np.linspace(-PI, PI, 181)
    r = rewards.rhythm_reward(theta + offsets, theta, sigma=2.0)
    assert r[90] == pytest.approx(1.0)
    assert r.min() == pytest.approx(np.exp(-8.0)) and np.argmin(r) in (0, 180)
    assert np.all(np.diff(r[90:]) < 0)  # falls monotonically with |offset|
    # Continuous across the wrap: 0.05 and 2 pi - 0.05 are 0.1 rad apart.
    assert rewards.rhythm_reward(0.05, 2 * PI - 0.05, sigma=1.0) == pytest.approx(
        np.exp(-(2 - 2 * np.cos(0.1))))


def test_reward1_hand_values_and_wrap():
    assert rewards.reward1(1.0, 1.5 * PI) == pytest.approx(1.0)
    assert rewards.reward1(0.5, 1.5 * PI) == pytest.approx(0.5)
    assert rewards.reward1(1.0, 0.5 * PI) == pytest.approx(np.exp(-PI ** 2))
    assert rewards.reward1(0.0, 1.5 * PI) == 0.0
    # 0.1 rad is 0.1 + pi / 2 past 3 pi / 2 round the ring (not 3 pi / 2 - 0.1 before it).
    assert rewards.reward1(1.0, 0.1) == pytest.approx(np.exp(-(0.1 + 0.5 * PI) ** 2))


def _beat_train(beats_s, fps=100, seconds=4.0, width_s=0.05):
    """A smoothed beat train: unit impulses at the beats convolved with a Gaussian (peak 1)."""
    t = np.arange(int(seconds * fps)) / fps
    b = np.zeros_like(t)
    b[np.round(np.asarray(beats_s) * fps).astype(int)] = 1.0
    k = np.exp(-0.5 * (np.arange(-15, 16) / (width_s * fps)) ** 2)
    return t, np.convolve(b, k, mode="same")


def test_reward1_prefers_the_rf_phase_at_the_beats():
    beats = np.arange(0.5, 3.6, 0.5)  # 120 BPM
    t, b = _beat_train(beats)
    in_sync = np.mod(1.5 * PI + 2 * PI * 2.0 * (t - 0.5), 2 * PI)  # 3 pi / 2 on every beat
    anti = np.mod(in_sync + PI, 2 * PI)
    quarter = np.mod(in_sync + 0.5 * PI, 2 * PI)
    r_sync, r_quarter, r_anti = (rewards.reward1(b, p).sum() for p in (in_sync, quarter, anti))
    assert r_sync > r_quarter > r_anti
    # In sync, each beat's peak earns the full B = 1.
    assert rewards.reward1(b, in_sync).max() == pytest.approx(1.0)


MUSIC = np.array([0.5, 1.0, 1.5, 2.0, 2.5])
KINEMATIC = np.array([0.46, 1.12, 1.52, 2.49])  # 1.0 is 0.12 s off, 2.0 has no kinematic beat


def test_reward2_offline():
    steps = np.arange(1, 61) * 0.05  # 20 Hz for 3 s
    r = rewards.reward2(steps, MUSIC, KINEMATIC, tolerance_s=0.07)
    missed = steps[r < 0]
    np.testing.assert_allclose(missed, [1.0, 2.0])
    assert r.sum() == 60 - 2 * 2
    assert np.all(rewards.reward2(steps, MUSIC, MUSIC + 0.05) == 1.0)


def test_reward2_stream_counts_the_same_misses_late():
    steps = np.arange(1, 81) * 0.05
    report_delay = 0.2  # kinematic beats reported 0.2 s after they happen
    stream = rewards.Reward2Stream(n_envs=2, tolerance_s=0.07, report_delay_s=0.3)
    out = []
    prev = -np.inf
    for t in steps:
        music = MUSIC[(MUSIC > prev) & (MUSIC <= t)]
        kin = KINEMATIC[(KINEMATIC + report_delay > prev) & (KINEMATIC + report_delay <= t)]
        m = music[0] if music.size else np.nan
        k = kin[0] if kin.size else np.nan
        # Environment 1 sees the same music with kinematic beats exactly on the beats.
        out.append(stream.step(t, [m, m], [k, m]))
        prev = t
    out = np.array(out)
    offline = rewards.reward2(steps, MUSIC, KINEMATIC, tolerance_s=0.07)
    assert (out[:, 0] < 0).sum() == (offline < 0).sum() == 2
    assert np.all(out[:, 1] == 1.0)
    # Each miss is decided once tolerance + report delay (0.37 s) have passed.
    np.testing.assert_allclose(steps[out[:, 0] < 0], [1.4, 2.4])


def test_kinematic_beat_stream_reports_each_contact_peak():
    fps = 500
    t = np.arange(int(2.0 * fps)) / fps
    phi = np.mod(1.5 * PI + 2 * PI * 2.0 * (t - 0.25), 2 * PI)  # peaks at 0.25, 0.75, ...
    g = np.maximum(0.0, -np.sin(phi)) * 0.6
    det = rewards.KinematicBeatStream(n_envs=1)
    beats = [b for ti, gi in zip(t, g) for b in det.step(ti, [gi]) if not np.isnan(b)]
    np.testing.assert_allclose(beats, [0.25, 0.75, 1.25, 1.75], atol=1.0 / fps)


def test_locomotion_terms_hand_values():
    assert rewards.tracking_lin_vel([[0.8, 0.0]], [[0.8, 0.0]])[0] == 1.0
    assert rewards.tracking_lin_vel([[0.3, 0.0]], [[0.8, 0.0]], sigma=0.25)[0] == pytest.approx(np.exp(-1))
    assert rewards.tracking_yaw_rate([0.5], [0.0], sigma=0.25)[0] == pytest.approx(np.exp(-1))
    np.testing.assert_allclose(rewards.cost_orientation([[0, 0, -1.0], [1.0, 0, 0]]), [0.0, 1.0])
    h = rewards.base_height_reward(np.array([0.27, 0.285, 0.27 - 0.02 - 0.08]), target=0.27,
                                   band=0.02, margin=0.08)
    np.testing.assert_allclose(h, [1.0, 1.0, 0.1])
    np.testing.assert_allclose(rewards.cost_torques([[3.0, 4.0]]), [25.0])
    np.testing.assert_allclose(rewards.cost_action_rate([[1.0, 0.0]], [[0.0, 2.0]]), [5.0])
    # Range [-1, 1], soft range [-0.9, 0.9]: 0.95 is 0.05 over, -1.0 is 0.1 under.
    np.testing.assert_allclose(
        rewards.cost_joint_limits([[0.95, -1.0, 0.0]], -np.ones(3), np.ones(3), 0.9), [0.15])
    v = np.array([[[0.1, 0.0], [0.3, 0.4], [1.0, 1.0], [0.0, 0.0]]])
    np.testing.assert_allclose(rewards.cost_foot_slip(v, [[1, 1, 0, 1]]), [0.01 + 0.25])


def _quantities(n, rng):
    return dict(
        lin_vel_xy=rng.normal(size=(n, 2)), lin_vel_cmd_xy=rng.normal(size=(n, 2)),
        yaw_rate=rng.normal(size=n), yaw_rate_cmd=rng.normal(size=n),
        phi=rng.uniform(0, 2 * PI, (n, 4)), grf=rng.uniform(0, 1, (n, 4)),
        gravity_base=rng.normal(size=(n, 3)), lin_vel_z=rng.normal(size=n),
        ang_vel_xy=rng.normal(size=(n, 2)), base_height=rng.uniform(0.2, 0.3, n),
        torques=rng.normal(size=(n, 12)), action=rng.normal(size=(n, 12)),
        last_action=rng.normal(size=(n, 12)), joint_pos=rng.normal(size=(n, 12)),
        joint_lower=-np.ones(12), joint_upper=np.ones(12),
        foot_vel_xy=rng.normal(size=(n, 4, 2)), foot_contact=rng.uniform(0, 1, (n, 4)),
        phi_rf=rng.uniform(0, 2 * PI, n), theta=rng.uniform(0, 2 * PI, n),
        beat_smoothed=rng.uniform(0, 1, n))


def test_compute_terms_names_scales_and_total():
    config = dataclasses.replace(rewards.RewardConfig(), lin_vel_z=-2.0, joint_limits=-1.0,
                                 foot_slip=-0.1, rhythm=1.0, reward1=1.0, phase=0.5)
    q = _quantities(8, np.random.default_rng(0))
    terms = rewards.compute_terms(config, **q)
    assert set(terms) == {n for n, s in config.scales().items() if s != 0.0}
    assert "ang_vel_xy" not in terms  # scale 0: not computed
    np.testing.assert_allclose(terms["swing_grf"], -5.0 * rewards.cost_swing_grf(q["phi"], q["grf"]))
    np.testing.assert_allclose(rewards.total(terms), sum(terms.values()))
    assert all(v.shape == (8,) for v in terms.values())


def test_compute_terms_batched_matches_one_env_at_a_time():
    config = dataclasses.replace(rewards.RewardConfig(), foot_slip=-0.1, joint_limits=-1.0)
    q = _quantities(5, np.random.default_rng(1))
    batched = rewards.total(rewards.compute_terms(config, **q))
    shared = ("joint_lower", "joint_upper")
    for k in range(5):
        one = {n: (v if n in shared else v[k:k + 1]) for n, v in q.items()}
        np.testing.assert_allclose(rewards.total(rewards.compute_terms(config, **one)), batched[k:k + 1])


def test_config_is_locked_and_errors_name_the_problem():
    config = rewards.RewardConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.phase = 1.0
    with pytest.raises(TypeError):
        dataclasses.replace(config, phse=1.0)
    q = _quantities(2, np.random.default_rng(2))
    del q["torques"]
    with pytest.raises(KeyError, match="torques"):
        rewards.compute_terms(config, **q)
    with pytest.raises(TypeError, match="unknown reward quantities"):
        rewards.compute_terms(config, speed=np.zeros(2), **q)
