"""TorchScript forms of the 100-Hz networks, as the paper deploys them (section IV-C).

- `low_level_torchscript(policy, folder)`: the phase tracker as TorchScript (observation
  normalization inside), numpy (n, 53) -> (n, 12). It uses the folder's shipped
  `policy_torchscript.pt` when that is at least as new as `policy.zip`, else exports one
  (`mw_lib.policies.export`) into a temporary file; either way it is checked against the SB3 policy.
- `grf_estimator_torchscript(estimator)`: the GRF estimator's MLP (input normalization and the
  sigmoid inside) as TorchScript, with the same interface as `GrfEstimator` (`new_history`,
  numpy (n, 28 H) -> (n, 4)), so it can also be set as the 'predicted' G source of the task.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from mw_lib.errors import CheckpointError

# Name of a shipped TorchScript export inside a policy folder.
TORCHSCRIPT_FILE = "policy_torchscript.pt"
# Largest difference allowed between the TorchScript and the reference outputs (float32).
_MAX_ABS_DIFF = 1e-4


def _probe(n_inputs: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 1.0, (8, n_inputs))


def low_level_torchscript(policy, folder=None):
    """Returns the low-level policy as a TorchScript callable (n, 53) -> (n, 12); also its source."""
    from mw_lib.policies.export import export_torchscript, load_torchscript

    source = None
    if folder is not None:
        folder = Path(folder)
        ts, zp = folder / TORCHSCRIPT_FILE, folder / "policy.zip"
        if ts.exists() and (not zp.exists() or ts.stat().st_mtime >= zp.stat().st_mtime):
            act, source = load_torchscript(ts), str(ts)
    if source is None:
        with tempfile.TemporaryDirectory() as tmp:
            path = export_torchscript(policy, Path(tmp) / TORCHSCRIPT_FILE)
            act, source = load_torchscript(path), "exported at start-up (mw_lib.policies.export)"
    probe = _probe(53)
    diff = float(np.max(np.abs(act(probe) - policy(probe))))
    if diff > _MAX_ABS_DIFF:
        raise CheckpointError(f"the TorchScript low-level policy ({source}) differs from the SB3 "
                              f"policy by {diff:.2e}: it is stale; re-export it (mw_lib.policies.export)")
    act.source = source
    return act


class TorchScriptGrfEstimator:
    """A `GrfEstimator` run through TorchScript (same inputs, outputs and input history)."""

    def __init__(self, estimator):
        import torch

        self.estimator = estimator
        self.input_size = estimator.input_size
        self.history_steps = estimator.history_steps
        net = estimator.net

        class _Deployed(torch.nn.Module):
            def __init__(self):
                super().__init__()
                self.mean = torch.nn.Parameter(torch.as_tensor(estimator.in_mean), requires_grad=False)
                self.inv_std = torch.nn.Parameter(torch.as_tensor(1.0 / estimator.in_std),
                                                  requires_grad=False)
                self.net = net

            def forward(self, x: torch.Tensor) -> torch.Tensor:
                return torch.sigmoid(self.net((x - self.mean) * self.inv_std))

        self.module = torch.jit.script(_Deployed().eval())
        probe = _probe(self.input_size).astype(np.float32)
        diff = float(np.max(np.abs(self(probe) - estimator(probe))))
        if diff > _MAX_ABS_DIFF:
            raise CheckpointError(f"the TorchScript GRF estimator differs from the numpy one by {diff:.2e}")

    def new_history(self, n: int):
        return self.estimator.new_history(n)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            x = torch.as_tensor(np.asarray(inputs, dtype=np.float32)).reshape(-1, self.input_size)
            return self.module(x).numpy().astype(float)


def grf_estimator_torchscript(estimator) -> TorchScriptGrfEstimator:
    """Returns the GRF estimator as TorchScript (see `TorchScriptGrfEstimator`)."""
    return TorchScriptGrfEstimator(estimator)
