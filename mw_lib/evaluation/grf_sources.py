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
- `feedback_diagnosis`: a predicted-G policy at given frequencies with its oscillators fed G_pred
  and, the same policy, G_sim, beside the estimator's error: whose is a frequency error?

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


# Columns of `feedback_diagnosis` rows.
DIAGNOSIS_COLUMNS = ("policy", "freq_hz_cmd", "oscillators_fed", "freq_hz_measured", "deviation_mean_hz",
                     "fell", "mse_estimator", "stance_g_sim_mean", "stance_g_pred_mean", "swing_g_pred_mean")


def feedback_diagnosis(policies: dict, freqs_hz, seconds: float = 12.0, warmup_s: float = 3.0,
                       stance_g: float = 0.05, seed: int = 0):
    """Is a predicted-G policy's frequency error the estimator's or the policy's? For every
    {name: predicted-G policy} and f: the Fig. 6 protocol (v = 0.8 m/s, no randomization) with the
    oscillators fed G_pred (deployment) and, the same policy, fed G_sim; and in the G_pred run the
    estimator's MSE against G_sim and its mean in stance (G_sim > `stance_g`) and swing. An
    error that stays when the oscillators read G_sim is the policy's gait, not the estimate."""
    import pandas as pd

    from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
    from mw_lib.policies.grf_estimator import rollout_predictions

    rows = []
    for name, policy in policies.items():
        if policy.grf_estimator is None:
            raise ValueError(f"policy {name!r} has no GRF estimator")
        for f in freqs_hz:
            for source in ("predicted", "sim"):
                ev = evaluate_frequency_tracking(policy, [f], seconds=seconds, warmup_s=warmup_s, seed=seed,
                                                 grf_source=source, with_traces=False)["per_freq"][0]
                row = {"policy": name, "freq_hz_cmd": f, "oscillators_fed": f"G_{'pred' if source == 'predicted' else 'sim'}",
                       "freq_hz_measured": ev["freq_hz_measured"], "deviation_mean_hz": ev["deviation_mean_hz"],
                       "fell": bool(ev["fell"])}
                if source == "predicted":
                    tr = rollout_predictions(policy, policy.grf_estimator, freq_hz=f, seconds=seconds,
                                             grf_source=source, seed=seed)
                    keep = tr["t"] >= warmup_s
                    g_sim, g_pred = tr["g_sim"][keep], tr["g_pred"][keep]
                    stance = g_sim > stance_g
                    row.update(mse_estimator=float(np.mean((g_pred - g_sim) ** 2)),
                               stance_g_sim_mean=float(g_sim[stance].mean()),
                               stance_g_pred_mean=float(g_pred[stance].mean()),
                               swing_g_pred_mean=float(g_pred[~stance].mean()))
                rows.append(row)
    return pd.DataFrame(rows, columns=list(DIAGNOSIS_COLUMNS))
