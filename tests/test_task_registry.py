"""`mw_lib.tasks.load` and the gymnasium registration of both tasks."""

import gymnasium as gym
import numpy as np
import pytest

import mw_lib.tasks as tasks
from mw_lib.errors import MwError
from mw_lib.policies.registry import low_level_dir


def test_load_phase_tracking_steps_as_dm_env():
    env = tasks.load("phase_tracking")
    ts = env.reset()
    assert ts.first()
    ts = env.step(np.zeros(env.action_spec().shape))
    assert np.isfinite(ts.reward)


def test_unknown_task_is_named():
    with pytest.raises(MwError, match="unknown task 'nope'"):
        tasks.load("nope")


def test_gym_make_phase_tracking():
    env = gym.make("mw_lib/PhaseTracking-v0")
    obs, _ = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
    obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert np.isfinite(reward) and not terminated


@pytest.mark.skipif(not (low_level_dir("sim") / "policy.zip").exists(), reason="no shipped low level")
def test_gym_make_phase_modulation():
    env = gym.make("mw_lib/PhaseModulation-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (11,)
    obs, reward, *_ = env.step(np.zeros(1, np.float32))
    assert obs.shape == (11,) and np.isfinite(reward)
