"""Adapters of the batched phase-tracking task for stable-baselines3 and gymnasium.

- `PhaseTrackingVecEnv`: an SB3 `VecEnv` over one `BatchedPhaseTracking` (all environments in one
  process; `mujoco.rollout` spreads the physics over `n_threads` C++ threads, so two cores are
  used without pickling dm_control objects into subprocesses).
- `PhaseTrackingGymEnv`: one environment as a `gymnasium.Env` (flat 53-vector), e.g. for `check_env`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from mw_lib.tasks.phase_tracking import (ACTION_SIZE, OBSERVATION_SIZE, BatchedPhaseTracking,
                                         TaskConfig)

OBSERVATION_SPACE = gym.spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float32)
ACTION_SPACE = gym.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)


class BatchedTaskVecEnv(VecEnv):
    """SB3's VecEnv over a batched task (all robots in one process), with auto-reset.

    The task provides `reset(idx=None) -> obs (n, d)` and `step(actions) -> (obs, reward,
    terminated, truncated)`. `infos[i]` carries 'terminal_observation' and 'TimeLimit.truncated'
    at episode ends, and 'episode' (return 'r', length 'l') so SB3's logger reports episodes.
    """

    def __init__(self, task, observation_space, action_space, seed: int = 0):
        self.task = task
        self.render_mode = None
        super().__init__(task.n, observation_space, action_space)
        self._action_shape = (task.n,) + tuple(action_space.shape)
        self._actions = np.zeros(self._action_shape)
        self._returns = np.zeros(task.n)
        self._lengths = np.zeros(task.n, dtype=int)
        self._seed = seed

    def reset(self):
        self._returns[:] = 0
        self._lengths[:] = 0
        return self.task.reset().astype(np.float32)

    def step_async(self, actions):
        self._actions = np.asarray(actions, dtype=float).reshape(self._action_shape)

    def step_wait(self):
        obs, reward, terminated, truncated = self.task.step(self._actions)
        self._returns += reward
        self._lengths += 1
        done = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(done)
        if len(ended):
            for i in ended:
                infos[i]["terminal_observation"] = obs[i].astype(np.float32)
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
                infos[i]["episode"] = {"r": float(self._returns[i]), "l": int(self._lengths[i])}
            obs = self.task.reset(ended)
            self._returns[ended] = 0
            self._lengths[ended] = 0
        return obs.astype(np.float32), reward.astype(np.float32), done, infos

    def close(self):
        pass

    def seed(self, seed=None):  # SB3 API; the task's generator was seeded at construction
        return [self._seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


class PhaseTrackingVecEnv(BatchedTaskVecEnv):
    """`n_envs` phase-tracking robots behind SB3's VecEnv interface (see `BatchedTaskVecEnv`)."""

    def __init__(self, n_envs: int, config: TaskConfig = TaskConfig(), seed: int = 0,
                 n_threads: int = 2):
        task = BatchedPhaseTracking(n_envs, config, seed=seed, n_threads=n_threads)
        super().__init__(task, OBSERVATION_SPACE, ACTION_SPACE, seed)


class PhaseTrackingGymEnv(gym.Env):
    """One phase-tracking robot as a gymnasium environment (flat float32 observations)."""

    metadata = {"render_modes": []}

    def __init__(self, config: TaskConfig = TaskConfig(), seed: int = 0):
        self.config = config
        self.observation_space = OBSERVATION_SPACE
        self.action_space = ACTION_SPACE
        self._seed = seed
        self.task = BatchedPhaseTracking(1, config, seed=seed)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.task = BatchedPhaseTracking(1, self.config, seed=seed)
        obs = self.task.reset()[0].astype(np.float32)
        return obs, {}

    def step(self, action):
        obs, reward, terminated, truncated = self.task.step(np.asarray(action, float)[None])
        info = {"reward_terms": {k: float(v[0]) for k, v in self.task.last_terms.items()}}
        return obs[0].astype(np.float32), float(reward[0]), bool(terminated[0]), bool(truncated[0]), info
