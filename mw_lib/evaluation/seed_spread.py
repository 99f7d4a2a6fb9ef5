"""The recipe or the seed? One low-level recipe trained with several seeds, each run's chosen
checkpoint measured by the paper's frequency-tracking protocol, and the learning curves' spread.

- `seed_rows({seed: folder})`: one row per (seed, paper frequency): the Fig. 6 protocol
  (`frequency_tracking.evaluate_frequency_tracking`: v = 0.8 m/s, 20 s, the first 3 s left
  out, no randomization), the same as notebook 04's table; each policy runs with the G source
  it was trained with (a predicted-G policy on its own estimator).
- `seed_summary(rows)`: per seed, the worst |mean deviation| (Hz), the largest variance
  (Hz^2), falls, and whether the paper's bounds (|mean| < `paper.FREQ_DEV_MEAN_HZ`, variance
  < `paper.FREQ_DEV_VAR`, no fall) hold at all six frequencies.
- `learning_curves({seed: folder})`: each shipped folder's SB3 log (progress.csv: environment
  steps, mean episode return) in one long table; `mw_lib.plots.low_level.seed_learning_curves`
  draws the mean and the spread.

Each seed's checkpoint is chosen on the validation frequencies (`low_level.select_checkpoint`,
as the recipe does); the six paper frequencies here are the test protocol, run once per shipped
folder.
"""

from __future__ import annotations

from pathlib import Path

from mw_lib.paper import FREQ_DEV_MEAN_HZ, FREQ_DEV_VAR

ROW_COLUMNS = ("seed", "freq_hz_cmd", "freq_hz_measured", "deviation_mean_hz", "deviation_var",
               "oscillator_freq_hz", "speed_mps", "fell")


def seed_folders(base, seeds=(1, 2, 3)) -> dict:
    """{seed: folder} of a recipe's shipped seeds that exist: seed 1 is `base` itself
    (e.g. results/checkpoints/low_level_plain), seed S its sibling `base`_sS."""
    base = Path(base)
    folders = {s: base if s == 1 else base.with_name(f"{base.name}_s{s}") for s in seeds}
    return {s: d for s, d in folders.items() if (d / "policy.zip").exists()}


def seed_rows(folders: dict, seconds: float = 20.0, warmup_s: float = 3.0, progress: bool = True,
              recipe: str | None = None):
    """Frequency tracking at the paper's six frequencies for every {seed: policy folder};
    `recipe` names the recipe in a first column (to compare recipes in one table)."""
    import pandas as pd
    from tqdm.auto import tqdm

    from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import attach_grf_estimator

    rows = []
    for seed, folder in tqdm(folders.items(), desc="seeds", disable=not progress):
        policy = LowLevelPolicy.load(Path(folder))
        # A predicted-G policy runs as deployed: on its own estimator (rho = 1).
        attach_grf_estimator(policy, Path(folder), required=policy.task_config.grf_source == "predicted")
        ev = evaluate_frequency_tracking(policy, seconds=seconds, warmup_s=warmup_s, with_traces=False)
        rows += [{"seed": int(seed), **{k: r[k] for k in ROW_COLUMNS[1:]}} for r in ev["per_freq"]]
    table = pd.DataFrame(rows, columns=list(ROW_COLUMNS))
    if recipe is not None:
        table.insert(0, "recipe", recipe)
    return table


def seed_summary(rows):
    """Per seed (per recipe and seed when `rows` has a recipe column, recipes in their order of
    appearance): worst |mean deviation|, largest variance, falls, and whether the paper's
    bounds hold at every frequency (`meets_paper_bounds`)."""
    import pandas as pd

    keys = ["recipe", "seed"] if "recipe" in rows.columns else ["seed"]
    out = []
    for key, sel in rows.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        dev = sel["deviation_mean_hz"].abs()
        worst = sel.loc[dev.idxmax()]
        falls = int(sel["fell"].sum())
        out.append({**({"recipe": key[0]} if len(keys) == 2 else {}),
                    "seed": int(key[-1]), "max_abs_deviation_hz": float(dev.max()),
                    "at_freq_hz": float(worst["freq_hz_cmd"]),
                    "max_deviation_var": float(sel["deviation_var"].max()), "falls": falls,
                    "freqs_within_bounds": int(((dev < FREQ_DEV_MEAN_HZ)
                                                & (sel["deviation_var"] < FREQ_DEV_VAR)
                                                & ~sel["fell"].astype(bool)).sum()),
                    "n_freqs": int(len(sel)),
                    "meets_paper_bounds": bool((dev < FREQ_DEV_MEAN_HZ).all()
                                               and (sel["deviation_var"] < FREQ_DEV_VAR).all()
                                               and falls == 0)})
    return pd.DataFrame(out)


def learning_curves(folders: dict):
    """{seed: folder} -> long table (seed, env_steps, ep_rew_mean) from each progress.csv."""
    import pandas as pd

    parts = []
    for seed, folder in folders.items():
        log = pd.read_csv(Path(folder) / "progress.csv")
        parts.append(pd.DataFrame({"seed": int(seed), "env_steps": log["time/total_timesteps"],
                                   "ep_rew_mean": log["rollout/ep_rew_mean"]}).dropna())
    return pd.concat(parts, ignore_index=True)
