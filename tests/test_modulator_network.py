"""Tests of the modulator's relative-phase feature layer (mw_lib.policies.modulator_network)."""

import numpy as np
import pytest
import torch

from mw_lib.policies import modulator_network as mn
from mw_lib.tasks import phase_modulation as pm


def _obs(theta, phi, freq_hz=2.0):
    return torch.as_tensor(pm.modulator_observation([freq_hz], [theta], [phi]), dtype=torch.float32)


def test_relative_phases_are_the_oscillator_phases_minus_the_music_phase():
    theta, phi = 1.0, np.array([0.2, 0.2 + np.pi, 2.5, -3.0])
    rel = mn.relative_phases(_obs(theta, phi)).numpy()[0]
    np.testing.assert_allclose(rel[:4], np.cos(phi - theta), atol=1e-6)
    np.testing.assert_allclose(rel[4:], np.sin(phi - theta), atol=1e-6)


def test_relative_phases_ignore_a_common_rotation_of_music_and_gait():
    phi = np.array([0.3, 0.3 + np.pi, 0.3 + np.pi, 0.3])
    a = mn.relative_phases(_obs(0.7, phi))
    b = mn.relative_phases(_obs(0.7 + 2.0, phi + 2.0))
    torch.testing.assert_close(a, b, atol=1e-6, rtol=0)


def test_in_phase_and_antiphase_rf():
    rel = mn.relative_phases(_obs(1.5 * np.pi, [1.5 * np.pi, 0.5 * np.pi, 0.5 * np.pi, 1.5 * np.pi]))
    assert rel[0, 0] == pytest.approx(1.0) and rel[0, 1] == pytest.approx(-1.0)  # RF on, LF off the beat


def test_extractor_keeps_the_observation_and_appends_eight_features():
    import gymnasium as gym

    space = gym.spaces.Box(-np.inf, np.inf, (pm.OBSERVATION_SIZE,), np.float32)
    layer = mn.RelativePhaseFeatures(space)
    obs = _obs(0.4, [0.1, 1.1, 2.1, 3.1])
    out = layer(obs)
    assert layer.features_dim == mn.FEATURES_SIZE == 19 and out.shape == (1, 19)
    torch.testing.assert_close(out[:, :pm.OBSERVATION_SIZE], obs)
    with pytest.raises(ValueError, match="observation"):
        mn.RelativePhaseFeatures(gym.spaces.Box(-1, 1, (12,), np.float32))


def test_a_modulator_trained_with_the_layer_loads_and_acts_on_raw_observations(tmp_path):
    from mw_lib.policies.high_level import load_high_level
    from mw_lib.training.high_level import HighLevelConfig, train_high_level

    cfg = HighLevelConfig(total_steps=256, n_envs=4, n_steps=64, batch_size=64, n_epochs=1,
                          n_synthetic=2, n_standins=0, final_eval=False, calibrate_footfall=False,
                          n_threads=1)
    train_high_level(cfg, pm.ModulationConfig(segment_seconds=2.0), tmp_path)
    high = load_high_level(folder=tmp_path)
    assert not high.norm_obs
    assert isinstance(high.sb3_policy.features_extractor, mn.RelativePhaseFeatures)
    obs = pm.modulator_observation([2.0, 3.0], [0.0, 1.0], np.zeros((2, 4)))
    z = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        expected = np.clip(high.sb3_policy._predict(z, deterministic=True).numpy(), -1, 1)
    np.testing.assert_allclose(high(obs), expected.reshape(-1, 1))


def test_the_shipped_modulators_act_as_sb3_predicts():
    """`HighLevelPolicy` computes the actor's mean directly: the same actions as SB3's
    `_predict(deterministic=True)` for the shipped modulators, on observations far from any."""
    from mw_lib.policies.high_level import HIGH_LEVEL_DIRS, load_high_level

    rng = np.random.default_rng(0)
    f, theta = rng.uniform(1.0, 4.0, 64), rng.uniform(-np.pi, np.pi, 64)
    obs = pm.modulator_observation(f, theta, rng.uniform(-np.pi, np.pi, (64, 4)))
    shipped = [r for r, d in HIGH_LEVEL_DIRS.items() if (d / "policy.zip").exists()]
    assert shipped, "no shipped modulator"
    for reward in shipped:
        high = load_high_level(reward)
        z = obs if not high.norm_obs else np.clip((obs - high.obs_mean) / np.sqrt(high.obs_var + high.epsilon),
                                                  -high.clip_obs, high.clip_obs)
        with torch.no_grad():
            ref = high.sb3_policy._predict(torch.as_tensor(z, dtype=torch.float32), deterministic=True)
        np.testing.assert_allclose(high(obs), np.clip(ref.numpy().reshape(-1, 1), -1, 1), atol=1e-6)
        assert high._mean_is_action  # the direct path was the one taken
