"""The trained low-level policy as a plain callable: normalized observation -> deterministic action.

`LowLevelPolicy.load(folder)` reads `policy.zip`, `vecnormalize.pkl` and the sidecar
`policy.json` (whose task config must match the network's observation and action sizes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.tasks.phase_tracking import (ACTION_SIZE, OBSERVATION_SIZE, TaskConfig,
                                         check_observation)


def task_config_from_dict(d: dict) -> TaskConfig:
    """Rebuilds a TaskConfig from its sidecar dict (nested reward and randomization configs)."""
    from mw_lib.tasks.phase_tracking import DomainRandomization
    from mw_lib.tasks.rewards import RewardConfig

    d = dict(d)
    d["reward"] = RewardConfig(**d["reward"])
    d["randomization"] = DomainRandomization(**{k: tuple(v) if isinstance(v, list) else v
                                                for k, v in d["randomization"].items()})
    return TaskConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


class LowLevelPolicy:
    """Deterministic phase-tracker policy with its observation normalization."""

    def __init__(self, sb3_policy, obs_mean, obs_var, clip_obs, epsilon, task_config: TaskConfig):
        self.sb3_policy = sb3_policy
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.task_config = task_config

    @classmethod
    def from_model(cls, model, vec_normalize, task_config: TaskConfig) -> "LowLevelPolicy":
        rms = vec_normalize.obs_rms
        return cls(model.policy, rms.mean.copy(), rms.var.copy(), vec_normalize.clip_obs,
                   vec_normalize.epsilon, task_config)

    @classmethod
    def load(cls, folder, task_config: TaskConfig | None = None) -> "LowLevelPolicy":
        """Loads a policy folder; a periodic checkpoint (no policy.json) needs `task_config`."""
        from mw_lib.policies.registry import read_checkpoint

        folder = Path(folder)
        model, vec_normalize, sidecar = read_checkpoint(folder, "phase tracker", OBSERVATION_SIZE, ACTION_SIZE,
                                                        need_sidecar=task_config is None)
        if sidecar:
            task_config = task_config_from_dict(sidecar["task_config"])
        if vec_normalize.obs_rms.mean.shape != (OBSERVATION_SIZE,):
            raise CheckpointError(f"{folder / 'vecnormalize.pkl'} normalizes {vec_normalize.obs_rms.mean.shape} "
                                  f"observations, not ({OBSERVATION_SIZE},)")
        policy = cls.from_model(model, vec_normalize, task_config)
        policy.sidecar = sidecar
        return policy

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Returns the observations normalized and clipped as during training."""
        z = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Returns deterministic actions (n, 12) in [-1, 1] for raw observations (n, 53)."""
        import torch

        obs = check_observation(obs)
        with torch.no_grad():
            z = torch.as_tensor(self.normalize(obs), dtype=torch.float32)
            action = self.sb3_policy._predict(z, deterministic=True).numpy()
        return np.clip(action, -1.0, 1.0)
