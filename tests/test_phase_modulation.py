"""The high-level phase-modulation task (mw_lib/tasks/phase_modulation.py, DESIGN.md section 3):
its observation, action, music bank and the three rewards on hand-made phases."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from mw_lib import oscillator as osc
from mw_lib.tasks import phase_modulation as pm
from mw_lib.tasks import rewards
from mw_lib.tasks.phase_tracking import TaskConfig

PI = np.pi


class ZeroLowLevel:
    """A stand-in low-level policy: zero residual on the gait prior (the robot walks stiffly)."""

    task_config = TaskConfig()

    def __call__(self, obs):
        return np.zeros((len(obs), 12))


class ScriptedLowLevel:
    """A fake `BatchedPhaseTracking`: phases run exactly at omega_tilde and G_RF = max(0, -sin phi_RF),
    a stance load peaking at 3 pi / 2. Lets the rewards be checked on phases chosen by hand."""

    def __init__(self, n, phi0_rf):
        self.n = n
        self.random = np.random.default_rng(0)
        self.phi0_rf = phi0_rf
        self.core = SimpleNamespace(steps=np.zeros(n, dtype=int), phi=np.zeros((n, 4)),
                                    freq_hz=np.full(n, 2.0))
        self.core.set_frequency = lambda f, idx=slice(None): self.core.freq_hz.__setitem__(
            idx, osc.clip_frequency_hz(f))
        self.qpos = np.zeros((n, 19))

    def reset(self, idx=None):
        self.core.steps[:] = 0
        return np.zeros((self.n, 53))

    def set_commands(self, vx, freq, idx=None):
        self.core.freq_hz[:] = freq
        self.core.phi[:] = np.asarray(self.phi0_rf)[:, None] + np.array([0, PI, PI, 0])

    def observe(self, noise=True):
        return np.zeros((self.n, 53))

    def step(self, actions, record=False):
        grf, phi = [], []
        for _ in range(5):
            self.core.phi = osc.wrap(self.core.phi + 2 * PI * self.core.freq_hz[:, None] * 0.002)
            g = np.maximum(0.0, -np.sin(self.core.phi))
            grf.append(g)
            phi.append(self.core.phi.copy())
        self.core.steps += 1
        rec = {"grf": np.stack(grf, 1), "phi": np.stack(phi, 1), "base_height": np.zeros((self.n, 5))}
        z = np.zeros(self.n, dtype=bool)
        return np.zeros((self.n, 53)), np.zeros(self.n), z, z, rec


def steady_bank(freq_hz=2.0, seconds=12.0, first_beat=0.25):
    beats = np.arange(first_beat, seconds, 1.0 / freq_hz)
    return pm.MusicBank.from_tracks([("steady", beats, seconds)])


def scripted_task(reward, phase_offset, seconds=6.0):
    """Two robots on a 2-Hz beat, RF phase on the beat plus `phase_offset` (rad), no modulation."""
    bank = steady_bank()
    cfg = pm.ModulationConfig(reward=reward, segment_seconds=seconds, low_level_randomization=False,
                              phase_potential_scale=0.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 2, cfg)
    # theta at frame 0: the first beat is at 0.25 s, theta = 3 pi / 2 there and grows 4 pi per second.
    theta0 = bank.theta[0]
    task.low = ScriptedLowLevel(2, phi0_rf=np.array([theta0, theta0 + phase_offset]))
    task.reset(starts=np.zeros(2, dtype=int))
    rewards_out = []
    for _ in range(int(seconds / pm.HIGH_LEVEL_DT)):
        _, r, _, _ = task.step(np.zeros(2))
        rewards_out.append(r)
    return np.array(rewards_out)  # (K, 2): robot 0 in phase, robot 1 offset


def test_observation_has_the_eleven_elements_in_order():
    assert list(pm.OBSERVATION_LAYOUT) == ["step_frequency", "music_phase", "oscillator_phases"]
    assert pm.OBSERVATION_SIZE == 11
    phi = np.array([[0.1, 1.2, 2.3, 4.4]])
    obs = pm.modulator_observation([3.25], [0.7], phi)[0]
    assert obs.shape == (11,)
    assert obs[0] == pytest.approx((3.25 - 2.5) / 1.5)
    np.testing.assert_allclose(obs[1:3], [np.cos(0.7), np.sin(0.7)])
    np.testing.assert_allclose(obs[3:], np.ravel([[np.cos(p), np.sin(p)] for p in phi[0]]))
    assert pm.observation_index("music_phase") == slice(1, 3)
    assert pm.scale_step_frequency([1.0, 4.0]).tolist() == [-1.0, 1.0]


def test_task_observes_the_music_and_its_oscillators():
    bank = steady_bank(freq_hz=2.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 2,
                                     pm.ModulationConfig(low_level_randomization=False))
    obs = task.reset(starts=np.array([0, 37]))
    assert obs.shape == (2, 11)
    np.testing.assert_allclose(obs[:, 0], (2.0 - 2.5) / 1.5, atol=1e-9)
    np.testing.assert_allclose(obs[1, 1:3], [np.cos(bank.theta[37]), np.sin(bank.theta[37])])
    np.testing.assert_allclose(obs[:, 3:], osc.observation(task.low.core.phi))
    obs, *_ = task.step(np.zeros(2))
    # After one 50-ms step the music has moved five frames.
    np.testing.assert_allclose(obs[1, 1:3], [np.cos(bank.theta[42]), np.sin(bank.theta[42])])
    with pytest.raises(Exception, match="11 elements"):
        pm.check_observation(np.zeros((2, 53)))


def test_action_sets_omega_tilde_within_the_bound():
    bank = steady_bank(freq_hz=2.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 3,
                                     pm.ModulationConfig(low_level_randomization=False, delta_omega_max=2.0,
                                                         delta_omega_filter_s=0.0,
                                                         delta_omega_filter_cycles=0.0))
    task.reset(starts=np.zeros(3, dtype=int))
    task.step(np.array([-5.0, 0.25, 1.0]))
    omega_m = 2 * PI * 2.0
    np.testing.assert_allclose(task.delta_omega_command, [-2.0, 0.5, 2.0])
    np.testing.assert_allclose(task.delta_omega, [-2.0, 0.5, 2.0])
    np.testing.assert_allclose(task.omega_tilde, omega_m + task.delta_omega)
    np.testing.assert_allclose(task.low.core.freq_hz, task.omega_tilde / (2 * PI))


def test_rhythm_reward_in_phase_and_anti_phase():
    r = scripted_task("rhythm", PI)
    np.testing.assert_allclose(r[:, 0], 1.0, atol=1e-9)
    np.testing.assert_allclose(r[:, 1], np.exp(-4 * rewards.RHYTHM_SIGMA), atol=1e-9)


def test_reward1_pays_at_the_beats_when_the_rf_phase_is_at_three_halves_pi():
    r = scripted_task("reward1", PI)
    # In phase: B(t) at the beats (12 beats in 6 s; B peaks at 1, the 50-ms mean of the Gaussian less).
    assert r[:, 0].max() > 0.6 and r[:, 0].sum() > 10 * r[:, 1].sum()
    assert r[:, 1].max() < 0.05  # anti-phase: exp(-pi^2) at the beats


def test_reward2_penalizes_each_beat_without_a_footfall():
    r = scripted_task("reward2", PI)
    assert np.all(r[:, 0] == 1.0)  # every beat met by the G_RF peak at 3 pi / 2
    # Anti-phase: a -1 for every scored beat (the first beats come before the detector has
    # a first contact to compare with, so count from 1 s).
    misses = np.sum(r[20:, 1] == -1.0)
    assert 9 <= misses <= 11 and np.all(np.isin(r[:, 1], [-1.0, 1.0]))


def test_fold_beats():
    beats = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(pm.fold_beats(beats, 1.0), beats)
    np.testing.assert_allclose(pm.fold_beats(beats, 2.0), np.arange(0, 4.01, 0.5))
    np.testing.assert_allclose(pm.fold_beats(beats, 0.5), [0.0, 2.0, 4.0])
    with pytest.raises(ValueError):
        pm.fold_beats(beats, 3.0)


def test_music_bank_phase_and_segments():
    beats_a = np.arange(0.3, 20, 0.5)          # 120 BPM
    beats_b = np.arange(0.1, 15, 60 / 200.0)   # 200 BPM
    bank = pm.MusicBank.from_tracks([("a", beats_a, 20.0), ("b", beats_b, 15.0)])
    assert len(bank) == 3500 and list(bank.track_starts) == [0, 2000]
    k = int(round(beats_a[3] * 100))
    assert bank.theta[k] == pytest.approx(1.5 * PI, abs=1e-6)
    assert bank.step_freq_hz[100] == pytest.approx(2.0) and bank.step_freq_hz[2500] == pytest.approx(200 / 60)
    starts = bank.sample_starts(500, 1000, np.random.default_rng(0))
    in_a = starts < 2000
    assert np.all(starts[in_a] + 1000 < 2000) and np.all(starts[~in_a] + 1000 < 3500)
    slow = pm.MusicBank.from_tracks([("slow", np.arange(0.2, 20, 1.25), 20.0)])  # 48 BPM: fold 2
    assert slow.folds[0] == 2.0 and slow.step_freq_hz[500] == pytest.approx(2 * 48 / 60)


def test_vec_env_resets_at_the_end_of_a_segment():
    from mw_lib.tasks.phase_modulation import PhaseModulationVecEnv

    bank = steady_bank(seconds=12.0)
    cfg = pm.ModulationConfig(segment_seconds=0.5)
    env = PhaseModulationVecEnv(ZeroLowLevel(), bank, 2, cfg, seed=0, n_threads=1)
    obs = env.reset()
    assert obs.shape == (2, 11) and obs.dtype == np.float32
    for k in range(10):
        env.step_async(np.zeros((2, 1)))
        obs, reward, done, infos = env.step_wait()
    assert done.all() and infos[0]["TimeLimit.truncated"] and infos[0]["episode"]["l"] == 10
    assert env.task.steps.tolist() == [0, 0]


def test_dm_env_front_end_conforms_to_its_specs_and_is_deterministic():
    bank = steady_bank(seconds=12.0)
    cfg = pm.ModulationConfig(segment_seconds=1.0)

    def run(seed):
        env = pm.phase_modulation(ZeroLowLevel(), bank, cfg, seed=seed)
        ts = env.reset(start=10)
        spec = env.observation_spec()
        assert list(ts.observation) == list(spec) == list(pm.OBSERVATION_LAYOUT)
        for name, value in ts.observation.items():
            spec[name].validate(value)
        env.action_spec().validate(np.array([0.5]))
        out = []
        actions = np.sin(np.arange(20))
        for a in actions:
            ts = env.step([a])
            out.append(np.concatenate(list(ts.observation.values())))
        assert ts.last() and ts.discount == 1.0  # 20 steps of 50 ms: the 1-s segment ended
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))


def test_delta_omega_rate_cost_is_subtracted_from_the_reward():
    bank = steady_bank()
    cfg = pm.ModulationConfig(reward="rhythm", segment_seconds=2.0, low_level_randomization=False,
                              delta_omega_rate_cost=0.5, delta_omega_cost=0.0, delta_omega_max=2.0,
                              phase_potential_scale=0.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 1, cfg)
    theta0 = bank.theta[0]
    task.low = ScriptedLowLevel(1, phi0_rf=np.array([theta0]))
    task.reset(starts=np.zeros(1, dtype=int))
    _, r, _, _ = task.step(np.array([0.5]))  # delta_omega 0 -> 1 rad/s: cost 0.5 x 1^2
    assert task.last_terms["delta_omega_rate"][0] == pytest.approx(-0.5)
    assert r[0] == pytest.approx(task.last_terms["rhythm"][0] - 0.5)
    _, r, _, _ = task.step(np.array([0.5]))  # no change: no cost
    assert task.last_terms["delta_omega_rate"][0] == 0.0


def test_delta_omega_cost_is_subtracted_from_every_reward():
    bank = steady_bank()
    for reward in pm.REWARDS:
        cfg = pm.ModulationConfig(reward=reward, segment_seconds=2.0, low_level_randomization=False,
                                  delta_omega_rate_cost=0.0, delta_omega_cost=0.25, delta_omega_max=2.0, phase_potential_scale=0.0,
                                  delta_omega_filter_s=0.0,
                                  delta_omega_filter_cycles=0.0)
        task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 2, cfg)
        task.low = ScriptedLowLevel(2, phi0_rf=np.full(2, bank.theta[0]))
        task.reset(starts=np.zeros(2, dtype=int))
        _, r, _, _ = task.step(np.array([0.5, -1.0]))  # delta_omega 1 and -2 rad/s
        np.testing.assert_allclose(task.last_terms["delta_omega"], [-0.25, -1.0])
        np.testing.assert_allclose(r, task.last_terms[reward] + task.last_terms["delta_omega"])
        assert "delta_omega_rate" not in task.last_terms


def test_delta_omega_filter_low_passes_the_command():
    bank = steady_bank()
    tau = 0.2
    cfg = pm.ModulationConfig(reward="rhythm", segment_seconds=2.0, low_level_randomization=False,
                              delta_omega_rate_cost=0.5, delta_omega_cost=0.0, delta_omega_filter_s=tau, delta_omega_max=2.0,
                              delta_omega_filter_cycles=0.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 1, cfg)
    task.low = ScriptedLowLevel(1, phi0_rf=np.array([bank.theta[0]]))
    task.reset(starts=np.zeros(1, dtype=int))
    alpha = 1 - np.exp(-pm.HIGH_LEVEL_DT / tau)
    task.step(np.array([0.5]))  # command 1 rad/s
    assert task.delta_omega[0] == pytest.approx(alpha)
    assert task.last_terms["delta_omega_rate"][0] == pytest.approx(-0.5)  # on the command
    task.step(np.array([0.5]))
    assert task.delta_omega[0] == pytest.approx(1 - (1 - alpha) ** 2)
    assert task.last_terms["delta_omega_rate"][0] == 0.0
    f_m = task._music(task.frame())[0][0]
    assert task.omega_tilde[0] == pytest.approx(2 * np.pi * f_m + task.delta_omega[0], abs=0.05)


def test_footfall_calibration_shifts_the_phase_targets():
    bank = steady_bank()
    offset = 0.4
    cfg = pm.ModulationConfig(reward="rhythm", segment_seconds=2.0, low_level_randomization=False,
                              kinematic_phase_hz=(1.0, 4.0),
                              kinematic_phase_rad=(1.5 * PI + offset, 1.5 * PI + offset))
    assert pm.phase_shift(cfg, [2.0])[0] == pytest.approx(offset)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 1, cfg)
    task.low = ScriptedLowLevel(1, phi0_rf=np.array([bank.theta[0] + offset]))
    obs = task.reset(starts=np.zeros(1, dtype=int))
    np.testing.assert_allclose(obs[0, 1:3], [np.cos(bank.theta[0] + offset), np.sin(bank.theta[0] + offset)])
    _, r, _, _ = task.step(np.zeros(1))
    assert r[0] == pytest.approx(1.0)  # phi_RF leads theta by exactly the calibrated offset


def test_cycle_mean_filter_nulls_a_ripple_at_the_step_frequency():
    f_m = 2.0  # Hz: one cycle is 10 samples of 50 ms
    filt = pm.DeltaOmegaFilter(2, pm.ModulationConfig(delta_omega_filter_s=0.0,
                                                      delta_omega_filter_cycles=1.0))
    assert filt.window_samples(f_m) == pytest.approx(10.0)
    t = np.arange(60) * pm.HIGH_LEVEL_DT
    ripple = 0.5 + 0.3 * np.sin(2 * np.pi * f_m * t + 0.7) + 0.1 * np.cos(4 * np.pi * f_m * t)
    out = np.array([filt(np.array([r, 0.5]), np.full(2, f_m)) for r in ripple])
    # From the first full cycle on, the ripple and its harmonic average out to the mean command.
    np.testing.assert_allclose(out[9:, 0], 0.5, atol=1e-12)
    # A step in the command ramps in over one cycle (0.1 per sample), then passes unchanged.
    np.testing.assert_allclose(out[:10, 1], 0.05 * np.arange(1, 11), atol=1e-12)
    np.testing.assert_allclose(out[10:, 1], 0.5, atol=1e-12)


def test_cycle_mean_filter_window_is_fractional_and_follows_the_tempo():
    filt = pm.DeltaOmegaFilter(1, pm.ModulationConfig(delta_omega_filter_s=0.0,
                                                      delta_omega_filter_cycles=1.0))
    # 1.5 Hz: 13.33 samples; a unit step has weight 1 per sample, 1/3 for the 14th.
    out = [filt(np.ones(1), np.array([1.5]))[0] for _ in range(15)]
    np.testing.assert_allclose(out[:13], np.arange(1, 14) / (40 / 3))
    assert out[13] == pytest.approx(1.0) and out[14] == pytest.approx(1.0)
    # A faster tempo shortens the window at once (4 Hz: 5 samples).
    assert filt.window_samples(4.0) == pytest.approx(5.0)
    filt.reset()
    assert np.all(filt.history == 0) and filt.applied[0] == 0.0


def test_cycle_mean_filter_runs_in_the_task_before_the_low_pass():
    bank = steady_bank()
    tau = 0.2
    cfg = pm.ModulationConfig(reward="rhythm", segment_seconds=2.0, low_level_randomization=False,
                              delta_omega_filter_s=tau, delta_omega_filter_cycles=1.0,
                              delta_omega_max=2.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 1, cfg)
    task.low = ScriptedLowLevel(1, phi0_rf=np.array([bank.theta[0]]))
    task.reset(starts=np.zeros(1, dtype=int))
    f_m = task._music(task.frame())[0][0]
    length = 1.0 / (f_m * pm.HIGH_LEVEL_DT)
    alpha = 1 - np.exp(-pm.HIGH_LEVEL_DT / tau)
    task.step(np.array([0.5]))  # command 1 rad/s: the moving average passes 1 / L of it
    assert task.delta_omega[0] == pytest.approx(alpha / length)
    task.reset(starts=np.zeros(1, dtype=int))
    assert task.delta_omega[0] == 0.0 and np.all(task._filter.history == 0)


def test_phase_jump_skips_the_music_ahead_once_inside_the_window():
    bank = steady_bank(freq_hz=2.0)
    cfg = pm.ModulationConfig(reward="rhythm", segment_seconds=8.0, low_level_randomization=False,
                              phase_jump_prob=1.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 4, cfg, seed=3)
    task.low = ScriptedLowLevel(4, phi0_rf=np.full(4, bank.theta[0]))
    task.reset()
    start0 = task.start.copy()
    lo, hi = (w / pm.HIGH_LEVEL_DT for w in pm.PHASE_JUMP_WINDOW_S)
    assert np.all((task.jump_step >= lo) & (task.jump_step < hi))
    period_frames = pm.MUSIC_FPS / 2.0
    for _ in range(int(hi) + 2):
        task.step(np.zeros(4))
    skipped = task.start - start0
    assert np.all((skipped >= 0.25 * period_frames - 1) & (skipped <= 0.75 * period_frames + 1))
    # The segment and its jump stay inside the track.
    assert np.all(task.start + task.segment_frames <= len(bank))
    cfg_off = dataclasses.replace(cfg, phase_jump_prob=0.0)
    task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 4, cfg_off, seed=3)
    task.low = ScriptedLowLevel(4, phi0_rf=np.full(4, bank.theta[0]))
    task.reset()
    start0 = task.start.copy()
    for _ in range(int(hi) + 2):
        task.step(np.zeros(4))
    np.testing.assert_array_equal(task.start, start0)


def test_phase_potential_shapes_the_rhythm_reward_only():
    bank = steady_bank(freq_hz=2.0)
    offsets = np.array([0.0, 2.5, -3.0])
    gamma = 0.99
    for reward in pm.REWARDS:
        cfg = pm.ModulationConfig(reward=reward, segment_seconds=2.0, low_level_randomization=False,
                                  delta_omega_rate_cost=0.0, phase_potential_scale=1.0,
                                  phase_potential_gamma=gamma)
        task = pm.BatchedPhaseModulation(ZeroLowLevel(), bank, 3, cfg)
        task.low = ScriptedLowLevel(3, phi0_rf=bank.theta[0] + offsets)
        task.reset(starts=np.zeros(3, dtype=int))
        _, r, _, _ = task.step(np.zeros(3))  # the phases run at f_m: the phase error stays put
        if reward != "rhythm":
            assert "phase_potential" not in task.last_terms
            np.testing.assert_allclose(r, task.last_terms[reward])
            continue
        # Phi = -|error| / pi, constant here: gamma Phi - Phi = (gamma - 1) Phi.
        phi_potential = -np.abs(offsets) / np.pi
        np.testing.assert_allclose(task.last_terms["phase_potential"], (gamma - 1) * phi_potential, atol=1e-3)
        np.testing.assert_allclose(r, task.last_terms["rhythm"] + task.last_terms["phase_potential"])


def test_phase_error_potential_has_one_slope_up_to_antiphase():
    theta = np.zeros(4)
    phi = np.array([0.0, 1.0, np.pi - 0.01, -(np.pi - 0.01)])
    np.testing.assert_allclose(rewards.phase_error_potential(phi, theta, 2.0),
                               -2.0 * np.abs(phi) / np.pi)
