"""The three G sources of section III-C (sim, predicted, constant) and the GRF estimator, measured:
the loops of notebook 05 as functions returning data frames.

- `policy_table`: how each low-level policy was made (G source, env steps, wall time, the policy
  it was fine-tuned from, git commit), from the policies' sidecars.
- `estimator_mse`: one row of the estimator's error on a data set of (inputs, G_sim) pairs,
  beside two baselines that put it in scale: the constant 0.25 and "contact x c" (a single value
  c for every foot whose switch is closed, c fitted on the same data: the best any contact-only
  rule of that form can do).
- `heldout_mse`: fresh rollouts of the predicted policy (on its own G_pred, rho = 1) and of the
  sim policy (the estimator meets a policy it was not trained with), and `estimator_mse` of each.

Frequency tracking per G source is `frequency_tracking.frequency_tracking_by_source`; settling
per G source and initial phases is `settling.settling_by_source`.
"""

from __future__ import annotations

import numpy as np

from mw_lib.go1 import constants as c

# Legs in the paper's order (the estimator's outputs).
LEG_NAMES = ("RF", "LF", "RH", "LH")
# The constant G of the 'constant' source, used as a baseline.
CONSTANT_G = 0.25
# Columns of the newest frame's contact indicators in an estimator input (joint angles 12, joint
# velocities 12, contact 4; newest frame first).
CONTACT_COLUMNS = slice(2 * c.N_JOINTS, 2 * c.N_JOINTS + c.N_LEGS)
# The held-out rollouts of `heldout_mse`: (policy key, row label), in this order.
HELDOUT_ROLLOUTS = (("predicted", "predicted policy, G_pred (rho = 1)"),
                    ("sim", "sim policy, G_sim"))
# Columns of `estimator_mse` rows.
MSE_COLUMNS = ("rollouts_of", "samples", "mse_estimator", f"mse_constant_{CONSTANT_G:g}",
               "mse_contact_x_c", "r2_estimator", *(f"mse_{leg}" for leg in LEG_NAMES))
# Columns of `policy_table`.
POLICY_COLUMNS = ("policy", "grf_source", "env_steps", "wall_time_min", "env_steps_per_s",
                  "fine_tuned_from", "git_commit")


def policy_table(policies: dict):
    """Returns a DataFrame with one row per policy of `policies` ({name: LowLevelPolicy}), in
    order: POLICY_COLUMNS, read from each policy's task config and sidecar (NaN / None where the
    sidecar does not say; fine_tuned_from '-' for a policy trained from scratch)."""
    import pandas as pd

    rows = []
    for name, policy in policies.items():
        sc = policy.sidecar
        rows.append({"policy": name, "grf_source": policy.task_config.grf_source,
                     "env_steps": sc.get("env_steps"),
                     "wall_time_min": sc.get("wall_time_s", float("nan")) / 60,
                     "env_steps_per_s": sc.get("env_steps_per_s"),
                     "fine_tuned_from": (sc.get("fine_tuned_from") or {}).get("folder", "-"),
                     "git_commit": sc.get("git_commit")})
    return pd.DataFrame(rows, columns=list(POLICY_COLUMNS))


def estimator_mse(estimator, data: dict, name: str) -> dict:
    """Returns one row (MSE_COLUMNS) of `estimator`'s error on `data` ('inputs' (N, 28 H),
    'targets' (N, 4) G_sim, as from `collect_dataset`): the MSE of the estimator, of the constant
    0.25 and of contact x c (c fitted on `data`), the estimator's R^2 (1 - MSE / var(G_sim) over
    all legs) and its MSE per leg. `name` labels the row ('rollouts_of')."""
    x, y = data["inputs"], data["targets"]
    pred = estimator(x)
    contact = x[:, CONTACT_COLUMNS]
    c_best = float((y * contact).sum() / max(contact.sum(), 1))
    row = {"rollouts_of": name, "samples": len(y),
           "mse_estimator": float(np.mean((pred - y) ** 2)),
           f"mse_constant_{CONSTANT_G:g}": float(np.mean((CONSTANT_G - y) ** 2)),
           "mse_contact_x_c": float(np.mean((c_best * contact - y) ** 2)),
           "r2_estimator": float(1 - np.mean((pred - y) ** 2) / np.var(y))}
    for leg, leg_name in enumerate(LEG_NAMES):
        row[f"mse_{leg_name}"] = float(np.mean((pred[:, leg] - y[:, leg]) ** 2))
    return row


def heldout_mse(policies: dict, estimator, n_envs: int = 16, seconds: float = 10.0,
                seed: int = 1000, progress: bool = True):
    """Collects fresh rollouts (`collect_dataset`: the training distribution, random commands,
    domain randomization, falls reset) of `n_envs` robots for `seconds` with `seed`, of
    policies['predicted'] on its own G_pred (rho = 1) and policies['sim'] on G_sim, in that order
    (HELDOUT_ROLLOUTS), and returns a DataFrame of `estimator_mse` rows, one per rollout.
    Use a seed the training never used. `progress`: a tqdm bar over the two rollouts."""
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.policies.grf_estimator import collect_dataset

    rows = []
    for key, label in tqdm(HELDOUT_ROLLOUTS, desc="held-out rollouts", disable=not progress):
        data = collect_dataset(policies[key], n_envs, seconds, seed=seed,
                               history_steps=estimator.history_steps)
        rows.append(estimator_mse(estimator, data, label))
    return pd.DataFrame(rows, columns=list(MSE_COLUMNS))
