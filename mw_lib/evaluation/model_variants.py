"""Does the low-level policy depend on one contact and actuator model? (docs/protocols.md, robustness)

`variant_sweep(policy)` runs the frequency-tracking protocol (the paper's six frequencies,
v_x = 0.8 m/s, no randomization) on models that each differ from the training model in exactly
one parameter (`VARIANTS`), and returns one row per variant: falls, the largest |mean deviation|
(Hz) and variance (Hz^2) over the frequencies, from `frequency_tracking.rollout_low_level`.
`apply_variant(env, name, value)` changes that one parameter in every compiled model of a
`BatchedPhaseTracking` (and the nominal values its per-episode randomization starts from), before
its first reset.
"""

from __future__ import annotations


import numpy as np

from mw_lib.errors import MwError
from mw_lib.go1 import constants as c

# (name, value) pairs; the training model's value of each is in `nominal_value`.
VARIANTS = (
    ("foot_condim", 6),           # Menagerie's torsional + rolling foot friction (training: 3)
    ("impratio", 100.0),          # Menagerie's (training: 1)
    ("joint_damping", 0.5),       # N m s / rad, every leg joint (training: 0.1)
    ("joint_damping", 2.0),       # Menagerie's hip/knee value
    ("joint_armature", 0.005),    # kg m^2 (training: 0.01)
    ("joint_armature", 0.02),
    ("joint_frictionloss", 0.0),  # N m (training: 0.2)
    ("joint_frictionloss", 0.4),
    ("pd_gain_scale", 0.8),       # Kp and Kd together (training: 1)
    ("pd_gain_scale", 1.2),
)


def nominal_value(name: str):
    """The training model's value of a swept parameter."""
    values = {"foot_condim": c.FOOT_CONDIM, "impratio": c.IMPRATIO,
              "joint_damping": c.JOINT_DAMPING["hip"], "joint_armature": c.JOINT_ARMATURE,
              "joint_frictionloss": c.JOINT_FRICTIONLOSS, "pd_gain_scale": 1.0}
    if name not in values:
        raise MwError(f"unknown model variant {name!r}; choose one of {sorted(values)}")
    return values[name]


def apply_variant(env, name: str, value) -> None:
    """Sets parameter `name` to `value` in every model of `env` (leg joints: every dof but the
    free joint's six)."""
    nominal_value(name)  # validates the name
    legs = slice(6, None)
    for m in env.models:
        if name == "foot_condim":
            m.geom_condim[env.layout.foot_geoms] = int(value)
        elif name == "impratio":
            m.opt.impratio = float(value)
        elif name == "joint_damping":
            m.dof_damping[legs] = float(value)
        elif name == "joint_armature":
            m.dof_armature[legs] = float(value)
        elif name == "joint_frictionloss":
            m.dof_frictionloss[legs] = float(value)
        elif name == "pd_gain_scale":
            pass  # through the nominal gains below, which every reset applies
    if name == "pd_gain_scale":
        env._nominal_gain = env._nominal_gain * float(value)
        env._nominal_bias = env._nominal_bias * float(value)
        for m in env.models:
            m.actuator_gainprm[:, 0] = env._nominal_gain
            m.actuator_biasprm[:, :3] = env._nominal_bias


def variant_sweep(policy, variants=VARIANTS, freqs_hz=None, seconds: float = 20.0, warmup_s: float = 3.0,
                  seed: int = 0, progress: bool = True):
    """Frequency tracking on each model variant (and the training model first); a DataFrame with
    variant, value, nominal, falls, max_abs_deviation_hz, max_deviation_var, n_freqs."""
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.evaluation.frequency_tracking import (PAPER_FREQS_HZ, frequency_tracking_metrics,
                                                      rollout_low_level)

    freqs = np.asarray(PAPER_FREQS_HZ if freqs_hz is None else freqs_hz, float)
    rows = []
    for name, value in tqdm([(None, None), *variants], desc="model variants", disable=not progress):
        prepare = None if name is None else (lambda env, n=name, v=value: apply_variant(env, n, v))
        traces = rollout_low_level(policy, freqs, seconds=seconds, seed=seed, prepare=prepare)
        per = pd.DataFrame(frequency_tracking_metrics(traces, warmup_s=warmup_s))
        rows.append({"variant": name or "training model", "value": value,
                     "nominal": None if name is None else nominal_value(name),
                     "falls": int(per["fell"].sum()),
                     "max_abs_deviation_hz": float(per["deviation_mean_hz"].abs().max()),
                     "max_deviation_var": float(per["deviation_var"].max()), "n_freqs": len(freqs)})
    return pd.DataFrame(rows)

