"""The high-level phase modulator as a policy: `HighLevelPolicy` (a trained SB3 modulator with its
observation scaling), `ZeroModulator` (delta_omega = 0), and where the shipped ones live
(`HIGH_LEVEL_DIRS`, `seed_dir` for every arm and seed)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError
from mw_lib.policies.registry import CHECKPOINTS_DIR
from mw_lib.tasks import phase_modulation as pm

# Where the shipped modulators live, one per reward.
HIGH_LEVEL_DIRS = {r: CHECKPOINTS_DIR / f"high_level_{r}" for r in pm.REWARDS}
# Every shipped training seed of a modulator: high_level_{reward}_s{seed}; HIGH_LEVEL_DIRS hold a
# copy of the seed chosen on the validation tracks (`mw_lib.training.modulator_selection`).
SEED_DIR = "high_level_{reward}_s{seed}"
# The paper arm's modulators (mw_lib.training.high_level.arm_configs('paper', ...)).
PAPER_SEED_DIR = "high_level_paper_{reward}_s{seed}"


class HighLevelPolicy:
    """A trained modulator: raw observations (n, 11) -> deterministic actions (n, 1) in [-1, 1]."""

    def __init__(self, sb3_policy, obs_mean, obs_var, clip_obs, epsilon, sidecar=None, norm_obs=True):
        self.sb3_policy = sb3_policy
        self.norm_obs = bool(norm_obs)  # False for modulators trained on raw observations
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_var, dtype=np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self.sidecar = sidecar or {}
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy

        # A diagonal-Gaussian actor-critic's deterministic action is its mean (`_deterministic`).
        self._mean_is_action = (isinstance(sb3_policy, ActorCriticPolicy) and not sb3_policy.squash_output
                                and type(sb3_policy.action_dist) is DiagGaussianDistribution)

    @classmethod
    def from_model(cls, model, vec_normalize, sidecar=None) -> "HighLevelPolicy":
        if not vec_normalize.norm_obs:  # trained on raw observations (no running statistics kept)
            zeros, ones = np.zeros(pm.OBSERVATION_SIZE), np.ones(pm.OBSERVATION_SIZE)
            return cls(model.policy, zeros, ones, vec_normalize.clip_obs, vec_normalize.epsilon, sidecar,
                       norm_obs=False)
        rms = vec_normalize.obs_rms
        return cls(model.policy, rms.mean.copy(), rms.var.copy(), vec_normalize.clip_obs,
                   vec_normalize.epsilon, sidecar)

    @classmethod
    def load(cls, folder) -> "HighLevelPolicy":
        """Loads policy.zip, vecnormalize.pkl and (if present) the sidecar policy.json of a folder."""
        from mw_lib.policies.registry import read_checkpoint

        model, vec_normalize, sidecar = read_checkpoint(folder, "modulator", pm.OBSERVATION_SIZE)
        return cls.from_model(model, vec_normalize, sidecar)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        import torch

        obs = pm.check_observation(obs)
        z = obs
        if self.norm_obs:
            z = np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                        -self.clip_obs, self.clip_obs)
        with torch.no_grad():
            action = self._deterministic(torch.as_tensor(z, dtype=torch.float32)).numpy()
        return np.clip(action.reshape(-1, pm.ACTION_SIZE), -1.0, 1.0)

    def _deterministic(self, z):
        """The deterministic action of normalized observations z (tensor). For SB3's diagonal
        Gaussian actor-critic (every modulator here) that is the actor's mean, computed directly:
        `_predict(deterministic=True)` builds a torch Normal distribution around it first, which
        costs more than the network at one observation per call (the real-time loop's 20-Hz step).
        Any other policy goes through `_predict`."""
        p = self.sb3_policy
        if not self._mean_is_action:
            return p._predict(z, deterministic=True)
        # Box observations: SB3's preprocessing is a float cast, z is float32 already.
        return p.action_net(p.mlp_extractor.forward_actor(p.pi_features_extractor(z)))


class ZeroModulator:
    """The baseline modulator: delta_omega = 0 (the oscillators run at the music's frequency)."""

    sidecar: dict = {}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(np.atleast_2d(obs)), pm.ACTION_SIZE))


def load_high_level(reward: str = "rhythm", folder=None) -> HighLevelPolicy:
    """Returns the shipped (or given) modulator trained with `reward`."""
    if reward not in HIGH_LEVEL_DIRS:
        raise CheckpointError(f"unknown reward {reward!r}; choose one of {sorted(HIGH_LEVEL_DIRS)}")
    folder = Path(folder) if folder is not None else HIGH_LEVEL_DIRS[reward]
    if not (folder / "policy.zip").exists():
        raise CheckpointError(f"no {reward} modulator at {folder}; train it with notebook 06 "
                              "(python -m mw_lib.training.high_level)")
    return HighLevelPolicy.load(folder)


def seed_dir(reward: str, seed: int, arm: str = "ours") -> Path:
    """Returns the folder of the modulator of one arm ('ours' or 'paper') trained with `reward`
    and `seed`."""
    if arm not in ("ours", "paper"):
        raise CheckpointError(f"unknown arm {arm!r}; 'ours' or 'paper'")
    pattern = SEED_DIR if arm == "ours" else PAPER_SEED_DIR
    return CHECKPOINTS_DIR / pattern.format(reward=reward, seed=seed)


def modulation_config_for(high_policy, **overrides) -> pm.ModulationConfig:
    """Returns the task config a modulator was trained with (from its sidecar: reward, bound,
    footfall calibration), with `overrides` applied; the default config for a policy without one."""
    d = dict((getattr(high_policy, "sidecar", None) or {}).get("modulation_config", {}))
    for key in ("kinematic_phase_hz", "kinematic_phase_rad"):
        if key in d:
            d[key] = tuple(d[key])
    known = {f.name for f in dataclasses.fields(pm.ModulationConfig)}
    d = {k: v for k, v in d.items() if k in known}
    if d:
        # A sidecar written before a regularizer existed was trained without it.
        d.setdefault("delta_omega_filter_s", 0.0)
        d.setdefault("delta_omega_cost", 0.0)
        d.setdefault("delta_omega_filter_cycles", 0.0)
    d.update(overrides)
    return pm.ModulationConfig(**d)
