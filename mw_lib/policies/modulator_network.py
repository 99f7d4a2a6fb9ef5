"""The modulator's feature layer: the 11-element observation plus each oscillator's phase relative to
the music, computed inside the network (the observation itself is unchanged, docs/conventions.md, observations).

What r_Rhythm asks of the modulator depends on the phase error phi_RF - theta, but the observation
holds the two phases separately as points on the unit circle, and a small tanh MLP has to learn the
bilinear cos(phi - theta) = cos phi cos theta + sin phi sin theta from them. Our plain 64-64
modulators learned it poorly far from the beat: started 2.3-2.5 rad from it (a validation start, and
the mJS4 stand-in for the previous shipped rhythm seed), their command followed the gait's position in
its cycle (a +-0.3 ripple) more than the error, its cycle mean was close to zero, and they lingered
there for seconds. `RelativePhaseFeatures` appends (cos, sin) of phi_i - theta for the four legs, so
the error is an input, and the rotation the task is nearly invariant to (music and gait shifted
together) costs the network nothing to learn. It is an inductive bias of the architecture, the same
for every reward: Reward1 and Reward2 see exactly the features r_Rhythm's modulator sees.

Validation starts (5 tempos x 8 start phases) with a worst beat over 50 ms, seeds 1 / 2
(results/tables/modulator_probes.md, column relative_phases; runs/selection scores for the plain
rate-1.0 seeds): plain MLP, rate cost 1.0: 0 / 3; plain, 0.25: 2 / 0 (norel_rate025_s*); layer, 1.0:
0 / 1 (rel_cyc1_b3_s*); layer, 0.25: 0 / 0 (rel_rate025_s*), and 0 for seed 3 as well. Neither
change alone was consistent over seeds; together (the defaults) they were, on three seeds.

The layer reads raw observations (every element is already in [-1, 1]), so modulators built with it
are trained without VecNormalize's observation scaling (`HighLevelConfig.relative_phase_features`).
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from mw_lib.tasks import phase_modulation as pm

_MUSIC = pm.observation_index("music_phase")
_PHASES = pm.observation_index("oscillator_phases")
N_LEGS = (_PHASES.stop - _PHASES.start) // 2
# Features out: the observation, then cos(phi_i - theta) for RF, LF, RH, LH, then sin(phi_i - theta).
FEATURES_SIZE = pm.OBSERVATION_SIZE + 2 * N_LEGS  # 19


def relative_phases(obs: torch.Tensor) -> torch.Tensor:
    """Returns (cos(phi_i - theta) for the 4 legs, sin(phi_i - theta) for the 4 legs), (n, 8), from
    raw observations (n, 11)."""
    c_th, s_th = obs[:, _MUSIC.start:_MUSIC.start + 1], obs[:, _MUSIC.start + 1:_MUSIC.stop]
    legs = obs[:, _PHASES].reshape(-1, N_LEGS, 2)
    c_phi, s_phi = legs[..., 0], legs[..., 1]
    return torch.cat([c_phi * c_th + s_phi * s_th, s_phi * c_th - c_phi * s_th], dim=1)


class RelativePhaseFeatures(BaseFeaturesExtractor):
    """SB3 features extractor: raw observation (n, 11) -> [observation, relative phases] (n, 19)."""

    def __init__(self, observation_space: gym.spaces.Box):
        if observation_space.shape != (pm.OBSERVATION_SIZE,):
            raise ValueError(f"RelativePhaseFeatures reads the modulator's ({pm.OBSERVATION_SIZE},) "
                             f"observation, got {observation_space.shape}")
        super().__init__(observation_space, features_dim=FEATURES_SIZE)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return torch.cat([observations, relative_phases(observations)], dim=1)
