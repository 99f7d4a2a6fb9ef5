"""Export of the low-level policy with its observation normalization to TorchScript.

The exported module maps raw observations (n, 53) to deterministic actions (n, 12) in [-1, 1]:
normalize with the training-time running mean and variance, clip, run the actor MLP, clip. It
needs only torch (no SB3), which is what a robot-side deployment loads (the paper exports its
policies as TorchScript for its C++ controller).
"""

from __future__ import annotations

from pathlib import Path

import torch

from mw_lib.policies.low_level import LowLevelPolicy


class _DeployedPolicy(torch.nn.Module):
    def __init__(self, policy: LowLevelPolicy):
        super().__init__()
        sb3 = policy.sb3_policy
        self.mean = torch.nn.Parameter(torch.as_tensor(policy.obs_mean, dtype=torch.float32), requires_grad=False)
        self.inv_std = torch.nn.Parameter(
            torch.as_tensor(1.0 / (policy.obs_var + policy.epsilon) ** 0.5, dtype=torch.float32),
            requires_grad=False)
        self.clip_obs = policy.clip_obs
        self.features = sb3.mlp_extractor.policy_net
        self.action_net = sb3.action_net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = torch.clamp((obs - self.mean) * self.inv_std, -self.clip_obs, self.clip_obs)
        return torch.clamp(self.action_net(self.features(z)), -1.0, 1.0)


def export_torchscript(policy: LowLevelPolicy, path) -> Path:
    """Writes the policy as a TorchScript file and returns its path."""
    module = torch.jit.script(_DeployedPolicy(policy).eval())
    path = Path(path)
    module.save(str(path))
    return path


def load_torchscript(path):
    """Returns a callable numpy (n, 53) -> numpy (n, 12) around a saved TorchScript policy."""
    module = torch.jit.load(str(path)).eval()

    def act(obs):
        with torch.no_grad():
            return module(torch.as_tensor(obs, dtype=torch.float32).reshape(-1, 53)).numpy()

    return act
