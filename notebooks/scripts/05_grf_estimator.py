# %% [markdown]
# # 05 · The GRF estimator and the three G sources
#
# The paper's section III-C. The oscillators need each foot's normalized ground reaction force
# G_i = min(N_i / (g M), 1), which a real Go1 does not measure reliably. Two ways out:
#
# - **constant**: G = 0.25 for every leg, which turns the oscillators into feedback-free clocks;
# - **predicted**: a small network estimates G from proprioception (joint angles and velocities
#   and a binary foot-contact indicator per foot, the paper's s and I) at 100 Hz. It is trained
#   online during PPO with MSE against the simulator's G while the oscillators are fed the mixture
#   G = min((1 - rho) G_sim + rho G_pred, 1), rho = iteration / N, so the policy meets the predicted
#   feedback gradually.
#
# Our estimator (`mw_lib/policies/grf_estimator.py`) is an MLP (84 -> 128 -> 128 -> 4, ELU, sigmoid output)
# whose input is the last three 10-ms frames of (joint angles - home, joint velocities, contact);
# contact means the foot's touch sensor reads more than 1 N, like a foot switch. The curriculum is
# `mw_lib.training.grf.GrfCurriculumCallback`. **A departure, and why**: on this repository's two CPU
# cores the predicted and constant policies are *fine-tuned* from a sim policy (notebook 03) for a
# few million steps rather than trained from scratch, starting with an untrained estimator. The
# predicted policy follows `grf.PREDICTED_SLOW_GAIT_RECIPE` (issue 18): seed S fine-tunes the
# slow-gait sim policy of seed S for 4 M steps at 128 x 64 with rho = iteration / 250 (rho reaches
# 1 after about 2 M steps; the policy and the estimator then train on G_pred alone). Seeds 1-3 ship
# as `low_level_predicted_slow_gait[_sS]`; seed 3 was chosen among them and the earlier fine-tune
# (3 M steps from `low_level_sim`) on validation data only (`python -m mw_lib select-low --grf
# predicted --validation-freqs slow-band`, `results/tables/low_level_selection_predicted_slow_gait.md`).
# The shipped `low_level_predicted` is seed 3 fine-tuned 2 M steps more at rho = 1 in the rough sim
# policy's randomization (wide ranges, slopes of 0-8 deg, bumps up to 5 cm) with its estimator frozen
# (`grf.PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE`), chosen over seed 3 itself on 100 randomized
# validation episodes per set (5 falls in 400 against 11; `results/tables/low_level_selection_predicted_100ep.md`).
# The constant policy is fine-tuned from `low_level_sim`.
#
# This notebook measures: the estimator's MSE on held-out rollouts and a predicted-versus-true
# trace; the paper's Fig. 6 protocol (v = 0.8 m/s, f = 1.5 ... 4.0 Hz) for the three G sources side
# by side; and how long the gait takes to settle into a steady trot after a walk command from
# standing, with and without the M-based initial phases (`mw_lib/evaluation/settling.py` defines
# "steady trot" precisely).
#
# By default (`TRAIN = False`) it loads the shipped policies from
# `results/checkpoints/low_level_{sim,predicted,constant}/`; `TRAIN = True` fine-tunes the predicted
# one again by the shipped policy's recipe (its last stage: the 2-M-step fine-tune from the shipped
# seed 3, `low_level_predicted_slow_gait_s3`, whose own `policy.json` holds the command that made it;
# about 30 minutes here; the shell equivalent is the `command` in its `policy.json`) and the constant
# one (`TRAIN_STEPS`). Produces
# `results/figures/05_*.png`, `results/tables/05_*.csv` and the metrics `results/metrics/05_grf_estimator.json`. A smoke run fine-tunes for a thousand steps into a scratch
# folder and never touches `results/`.

# %% tags=["parameters"]
SMOKE = False
TRAIN = False                       # fine-tune the predicted and constant policies again
TRAIN_STEPS = 2_000_000             # environment steps of the constant fine-tune (10 ms each; the
                                    # predicted one follows its recipe: 4 M)
HELDOUT_ENVS = 16                   # robots of the held-out rollouts for the estimator's MSE
HELDOUT_SECONDS = 10.0              # simulated seconds of those rollouts
TRACE_FREQ_HZ = 2.0                 # the predicted-versus-true trace: frequency (Hz) ...
TRACE_SECONDS = 3.0                 # ... and length (s)
FIG6_SECONDS = 20.0                 # Fig. 6 protocol: simulated seconds per frequency (3-s warm-up)
SETTLE_FREQS_HZ = [1.5, 2.0, 3.0, 4.0]  # settling: commanded frequencies (Hz) ...
SETTLE_SEEDS = 8                    # ... robots per frequency ...
SETTLE_SECONDS = 10.0               # ... seconds after the walk command ...
STAND_SECONDS = 1.0                 # ... after standing this long
SEED = 0

# %%
# Derived sizes. A smoke run fine-tunes briefly into scratch and shrinks every experiment.
if SMOKE:
    TRAIN, TRAIN_STEPS = True, 1024
    HELDOUT_ENVS, HELDOUT_SECONDS, TRACE_SECONDS, FIG6_SECONDS = 4, 2.0, 1.5, 6.0
    SETTLE_FREQS_HZ, SETTLE_SEEDS, SETTLE_SECONDS = [2.0], 2, 3.0
print(f"SMOKE={SMOKE} TRAIN={TRAIN} TRAIN_STEPS={TRAIN_STEPS:,} HELDOUT={HELDOUT_ENVS}x{HELDOUT_SECONDS}s "
      f"FIG6={FIG6_SECONDS}s SETTLE={SETTLE_FREQS_HZ} x{SETTLE_SEEDS} x{SETTLE_SECONDS}s")

# %%
import dataclasses
import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from mw_lib.evaluation import grf_sources
from mw_lib.evaluation import settling as gait_settling
from mw_lib.evaluation.frequency_tracking import (PAPER_FREQS_HZ, frequency_tracking_by_source,
                                                  source_tracking_metrics)
from mw_lib.plots import grf as grf_plots
from mw_lib.policies.grf_estimator import rollout_predictions
from mw_lib.policies.registry import load_low_level, low_level_dir
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)
FIG_DIR, TABLE_DIR = OUT / "figures", OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
SOURCES = ("sim", "predicted", "constant")
metrics = {"smoke": SMOKE}

def save(fig, name):
    fig.savefig(FIG_DIR / name, dpi=120, bbox_inches="tight")
    display(fig)
    plt.close(fig)

def save_table(df, name):
    df.to_csv(TABLE_DIR / f"{name}.csv", index=False, float_format="%.4g")
    display(df)
print("outputs ->", OUT)

# %% [markdown]
# ## The three policies
#
# The sim policy is notebook 03's. With `TRAIN`, the predicted and constant ones are fine-tuned from
# it here (`mw_lib.training.grf.fine_tune`), otherwise loaded; each folder's `policy.json` records how it
# was made (initial policy, env steps, wall time, git commit).

# %%
folders = {s: low_level_dir(s) for s in SOURCES}
if TRAIN:
    from mw_lib import REPO_ROOT
    from mw_lib.training.grf import FINE_TUNE_PPO, PredictedRobustRecipe, fine_tune, recipe_of, refit_into

    # The predicted policy: the recipe (and seed) of the shipped one; the constant one: TRAIN_STEPS
    # from the sim policy. A smoke run shrinks both to a few rollouts of 8 robots.
    recipe = recipe_of(json.loads((folders["predicted"] / "policy.json").read_text()))
    small = dict(n_envs=8, n_steps=64, batch_size=256) if SMOKE else {}
    runs = {"predicted": (recipe.init_dir(), dataclasses.replace(recipe.ppo_config(progress_bar=False), **small,
                                                                 **(dict(total_steps=TRAIN_STEPS) if SMOKE else {})),
                          None if SMOKE else getattr(recipe, "rho_iterations", None)),
            "constant": (low_level_dir("sim"), dataclasses.replace(FINE_TUNE_PPO, total_steps=TRAIN_STEPS,
                                                                   progress_bar=False, **small), None)}
    robust = isinstance(recipe, PredictedRobustRecipe)  # a fine-tune of a finished predicted policy
    for source, (init, ppo_cfg, rho_iterations) in runs.items():
        folders[source] = OUT / "checkpoints" / f"low_level_{source}"
        if source == "predicted" and robust:
            fine_tune(source, init, folders[source], ppo_cfg, final_eval=not SMOKE, quiet=True,
                      randomization_from=REPO_ROOT / recipe.randomization_from,
                      estimator_from=recipe.init_dir(), freeze_estimator=recipe.freeze_estimator)
            continue
        fine_tune(source, init, folders[source], ppo_cfg, rho_iterations=rho_iterations,
                  final_eval=not SMOKE, quiet=True,
                  **({} if robust else {"estimator_cfg": recipe.estimator_config()}))
    if not robust and recipe.estimator_refit is not None:  # the recipe's estimator, fit again with its target lead
        refit = recipe.estimator_refit
        refit_into(folders["predicted"], folders["predicted"],
                   dataclasses.replace(refit, n_envs=2, seconds=0.5, epochs=1) if SMOKE else refit)
policies = {s: load_low_level(s, folders[s]) for s in SOURCES}
estimator = policies["predicted"].grf_estimator
display(grf_sources.policy_table(policies))

# %% [markdown]
# ## The curriculum
#
# Per PPO iteration (one rollout of 8192 steps), the estimator's MSE on the rollout just
# collected, before it is fitted on it (so on data it has not seen) and after, and rho. rho starts
# at 0 with an untrained estimator and rises by 1 / N per iteration to 1 (N = 250 in the recipe,
# about 2 M of its 4 M steps; the earlier fine-tune: N = 180 of its 367 iterations); the shipped
# policy then runs on G_pred alone (rho = 1). The shipped policy's last stage is a fine-tune at
# rho = 1 with the estimator frozen, so the curve is that of the seed-3 policy it started from.

# %%
from mw_lib.training.grf import PredictedRobustRecipe, recipe_of

curriculum_sidecar = policies["predicted"].sidecar
shipped_recipe = recipe_of(json.loads((low_level_dir("predicted") / "policy.json").read_text()))
if isinstance(shipped_recipe, PredictedRobustRecipe):  # a fine-tune at rho = 1 after the curriculum:
    # the curriculum is that of the policy it started from
    print("curriculum of", shipped_recipe.init_folder)
    curriculum_sidecar = json.loads((shipped_recipe.init_dir() / "policy.json").read_text())
curriculum = pd.DataFrame(curriculum_sidecar.get("curriculum", []))
if len(curriculum):
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.semilogy(curriculum["iteration"], curriculum["mse_before"], label="MSE on the new rollout, before fitting")
    ax.semilogy(curriculum["iteration"], curriculum["mse_after"], label="after fitting", alpha=0.7)
    ax.set_xlabel("PPO iteration"); ax.set_ylabel(r"MSE($G_{sim}$, $G_{pred}$) (body weights$^2$)")
    ax2 = ax.twinx(); ax2.plot(curriculum["iteration"], curriculum["rho"], color="k", ls=":", label=r"$\rho$")
    ax2.set_ylabel(r"$\rho$ = iteration / $N$"); ax2.set_ylim(0, 1.02)
    lines = ax.get_lines() + ax2.get_lines()  # one legend for both axes, above the data
    ax.legend(lines, [l.get_label() for l in lines], loc="lower left", bbox_to_anchor=(0, 1.02), ncol=3,
              fontsize=8, borderaxespad=0)
    save(fig, "05_curriculum.png")
    metrics["curriculum_iterations"] = len(curriculum)
    metrics["curriculum_mse_before_first"] = float(curriculum["mse_before"].iloc[0])
    metrics["curriculum_mse_before_last"] = float(curriculum["mse_before"].iloc[-1])


# %% [markdown]
# ## The estimator on held-out rollouts
#
# Fresh rollouts (a seed the training never used, the training distribution: random commands,
# domain randomization, falls reset) of two policies: the predicted policy running on its own G_pred
# (rho = 1, deployment) and the sim policy (whose oscillators follow G_sim, so the estimator sees a
# policy it was not trained with). The MSE is against the simulator's G of the same reading.
# Two baselines put the number in scale: the constant 0.25, and "contact x c", which predicts a
# single value c for every foot whose switch is closed (c fitted on the held-out data itself, so it
# is the best any contact-only rule of that form can do). `mw_lib.evaluation.grf_sources.heldout_mse`
# collects the rollouts and scores the estimator and the baselines.

# %%
mse_table = grf_sources.heldout_mse(policies, estimator, HELDOUT_ENVS, HELDOUT_SECONDS, seed=1000 + SEED)
save_table(mse_table, "05_estimator_mse")
metrics["estimator_heldout_mse"] = float(mse_table["mse_estimator"].iloc[0])
metrics["estimator_heldout_mse_sim_policy"] = float(mse_table["mse_estimator"].iloc[1])
metrics["heldout_mse_constant_baseline"] = float(mse_table["mse_constant_0.25"].iloc[0])

# %%
trace = rollout_predictions(policies["predicted"], estimator, freq_hz=TRACE_FREQ_HZ, seconds=TRACE_SECONDS + 2.0)
keep = trace["t"] >= min(2.0, trace["t"][-1] / 2)  # after the start-up
trace = {k: v[keep] for k, v in trace.items()}
axes = grf_plots.prediction_trace(trace)
axes[0].set_title(f"predicted policy at v = 0.8 m/s, f = {TRACE_FREQ_HZ} Hz, oscillators fed $G_{{pred}}$: "
                  f"$G_{{sim}}$ vs $G_{{pred}}$ (MSE {np.mean((trace['g_pred'] - trace['g_sim']) ** 2):.4f})", fontsize=9)
save(axes[0].figure, "05_grf_prediction_trace.png")

# %% [markdown]
# ## Frequency tracking with each G source (the paper's Fig. 6 protocol)
#
# v = 0.8 m/s, f = 1.5 ... 4.0 Hz, one robot per frequency, no randomization; touchdowns are rising
# edges of the simulated G_RF (the real foot, whatever fed the oscillators); the deviation is
# measured after a 3-s warm-up. Each policy runs with the G source it was trained with. The paper
# reports mean deviations under 0.05 Hz and variances under 0.01 for its (sim-fed) policy.
# `mw_lib.evaluation.frequency_tracking.frequency_tracking_by_source` runs the protocol per source.

# %%
table, fig6_traces = frequency_tracking_by_source(policies, PAPER_FREQS_HZ, seconds=FIG6_SECONDS,
                                                  warmup_s=3.0, seed=SEED)
axes = grf_plots.grf_rf_by_source(fig6_traces, freq_hz=2.0,
                                  n_samples=min(2500, int((FIG6_SECONDS - 3.0) / 0.002)))
save(axes[0].figure, "05_fig6a_grf_rf_by_source.png")
rows_by_source = {s: g.to_dict("records") for s, g in table.groupby("grf_source", sort=False)}
ax = grf_plots.deviation_by_source(rows_by_source)
ax.set_title("frequency deviation per G source (x: fell)", fontsize=9)
save(ax.figure, "05_fig6b_deviation_by_source.png")
save_table(table, "05_frequency_tracking_by_source")
metrics.update(source_tracking_metrics(table))

# %% [markdown]
# ## The predicted recipe across seeds
#
# Is the predicted-G result the recipe's or one seed's (issue 18)? `grf.PREDICTED_SLOW_GAIT_RECIPE`
# fine-tunes the slow-gait sim policy of seed S (notebook 03) with seed S: 4 M steps at 128 robots
# x 64 steps, rho = iteration / 250 (rho reaches 1 after about 2 M steps; the rest trains the policy
# and the estimator on G_pred alone), the final policy shipped as
# `results/checkpoints/low_level_predicted_slow_gait[_sS]/` (the estimator is saved only at the end,
# so no periodic checkpoint is a candidate). Each seed runs the Fig. 6 protocol above once, on its
# own G_pred, beside the sim policy it started from (notebook 03's `low_level_seeds.csv`, the same
# protocol). The curves are the fine-tunes' mean episode return with the seeds' spread.

# %%
from mw_lib import RESULTS_DIR
from mw_lib.evaluation import seed_spread
from mw_lib.plots import low_level as low_level_plots
from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR

SIM_SEEDS_RECIPE = "prior, slow-gait recipe (128 x 64, 8 M)"  # notebook 03's label of the inits
pred_dirs = seed_spread.seed_folders(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR)
sim_seed_rows = pd.read_csv(RESULTS_DIR / "tables" / "low_level_seeds.csv")
sim_seed_rows = sim_seed_rows[sim_seed_rows.recipe == SIM_SEEDS_RECIPE].drop(columns="recipe")
if sim_seed_rows.empty:
    raise RuntimeError(f"results/tables/low_level_seeds.csv has no rows of {SIM_SEEDS_RECIPE!r} (run notebook 03)")
pred_seed_rows = seed_spread.seed_rows(pred_dirs, seconds=FIG6_SECONDS, warmup_s=3.0)
seed_rows_all = pd.concat([sim_seed_rows.assign(grf_source="sim"), pred_seed_rows.assign(grf_source="predicted")],
                          ignore_index=True)
seed_sum = pd.concat([seed_spread.seed_summary(sim_seed_rows).assign(grf_source="sim (initial policy, notebook 03)"),
                      seed_spread.seed_summary(pred_seed_rows).assign(grf_source="predicted (this fine-tune)")],
                     ignore_index=True)
seed_sum = seed_sum[["grf_source"] + [c for c in seed_sum.columns if c != "grf_source"]]
save_table(seed_sum, "05_predicted_seeds")
seed_rows_all.to_csv(TABLE_DIR / "05_predicted_seeds_per_freq.csv", index=False, float_format="%.4g")
fig, (ax_dev, ax_curve) = plt.subplots(1, 2, figsize=(13, 3.8), gridspec_kw=dict(width_ratios=[1.3, 1]))
grf_plots.deviation_by_seed(seed_rows_all, ax=ax_dev)
ax_dev.set_title("Fig. 6 protocol per seed: sim-G initial policy (dotted) and its predicted-G fine-tune", fontsize=9)
if pred_dirs:
    low_level_plots.seed_learning_curves(seed_spread.learning_curves(pred_dirs), ax=ax_curve,
                                         label="predicted-G fine-tune", color=grf_plots.SOURCE_COLORS["predicted"])
    ax_curve.set_title("predicted-G fine-tunes over seeds", fontsize=9)
fig.tight_layout()
save(fig, "05_predicted_seeds.png")
pred_sum = seed_sum[seed_sum.grf_source.str.startswith("predicted")]
metrics["predicted_seeds"] = [int(v) for v in pred_sum["seed"]]
metrics["predicted_seeds_meeting_bounds"] = int(pred_sum["meets_paper_bounds"].sum())
metrics["predicted_seeds_freqs_within_bounds"] = [int(v) for v in pred_sum["freqs_within_bounds"]]

# %% [markdown]
# ## Settling into a trot from standing
#
# Each robot stands for `STAND_SECONDS` under the stand command (the stand-mode oscillators hold
# every phase near 3 pi / 2), then receives v = 0.8 m/s at f. **M-based**: the phases restart at
# pi / 2 for the lower-load diagonal pair M and 3 pi / 2 for the other pair (eq. 7), already a trot.
# **No intervention**: the phases stay where standing put them (all near 3 pi / 2, a pronk), and only
# the GRF feedback can pull the pairs apart.
#
# *Steady trot* (`mw_lib/evaluation/settling.py`): both diagonal pairs in phase and the pairs in
# anti-phase in *time*. Each leg's timing phase psi counts its cycles linearly in time between the
# moments its oscillator passes pi (the oscillator phase itself speeds up and slows down round the
# ring, so even a perfect trot ripples in phi); the trot error e(t) = max(|d(psi_RF - psi_LH)|,
# |d(psi_LF - psi_RH)|, |d(psi_RF - psi_LF - pi)|) (d wraps to (-pi, pi]) must stay below 45 degrees
# (pi / 4, an eighth of a cycle) for 1 s without a break; the settle time is the start of the first
# such second, counted from the walk command (before a leg's first crossing its timing phase is
# extended back at its first cycle's rate).
# The robots keep the task's physical randomization and sensor noise (no pushes), so runs differ.
# With G = 0.25 there is no feedback, all four oscillators obey the same equation, and the relative
# phases they start with never change: without intervention that policy can never trot.
# `mw_lib.evaluation.settling.settling_by_source` runs every (source, initial phases) pair.

# %%
settle_table, settle_results = gait_settling.settling_by_source(
    policies, SETTLE_FREQS_HZ, vx_mps=0.8, n_seeds=SETTLE_SEEDS, stand_s=STAND_SECONDS,
    seconds=SETTLE_SECONDS, seed=SEED)
ax_curve, ax_bar = grf_plots.settling(settle_results)
ax_curve.set_title("median (and quartiles) of the trot error over all runs", fontsize=9)
save(ax_curve.figure, "05_settling.png")
save_table(settle_table, "05_settling")
metrics.update(gait_settling.settling_metrics(settle_results))

# %%
path = record_metrics("05_grf_estimator", metrics, SMOKE)
print(json.dumps(metrics, indent=1, default=float))
print("metrics ->", path)

# %% [markdown]
# ## What this shows
#
# Printed from the tables above: the estimator's MSE on the held-out rollouts, the frequency
# tracking of each policy with the G source it was trained with (one robot per frequency, no
# randomization), and the settling runs from standing.

# %%
PAPER_MEAN_HZ = 0.05  # the paper's bound on |mean deviation|
m0 = mse_table.iloc[0]
print(f"- Estimator on {int(m0['samples']):,} held-out samples ({m0['rollouts_of']}): MSE {m0['mse_estimator']:.4f} "
      f"(R^2 {m0['r2_estimator']:.3f}), against {m0['mse_constant_0.25']:.4f} for the constant 0.25 and "
      f"{m0['mse_contact_x_c']:.4f} for contact x c; on the sim policy's rollouts {mse_table['mse_estimator'].iloc[1]:.4f}.")
for s in SOURCES:
    sel = table[table.grf_source == s].set_index("freq_hz_cmd")
    dev = sel["deviation_mean_hz"].abs()
    worst = f"{dev.max():.3f} Hz at {dev.idxmax():g} Hz" if dev.notna().any() else "n/a"
    print(f"- G = {s}, {FIG6_SECONDS:g} s per frequency: worst |mean deviation| {worst}, "
          f"{int((dev < PAPER_MEAN_HZ).sum())} of {len(sel)} frequencies under {PAPER_MEAN_HZ:g} Hz, "
          f"largest variance {sel['deviation_var'].max():.2g}, {int(sel['fell'].sum())} falls.")
for label, sel in seed_sum.groupby("grf_source", sort=False):
    print(f"- {label}, seeds {', '.join(str(v) for v in sel['seed'])}: the paper's bounds at "
          f"{' / '.join(str(v) for v in sel['freqs_within_bounds'])} of six frequencies, worst |mean deviation| "
          f"{' / '.join(f'{v:.3f}' for v in sel['max_abs_deviation_hz'])} Hz, {int(sel['falls'].sum())} falls.")
settled = settle_table.assign(n_settled=settle_table["settled_share"] * settle_table["runs"]).groupby(
    ["initial", "grf_source"], sort=False)[["n_settled", "runs", "fell"]].sum()
for initial, label in (("M", "M-based initial phases"), ("stand", "no intervention")):
    if initial in settled.index.get_level_values(0):
        parts = [f"{s} {int(round(r.n_settled))}/{int(r.runs)} (fell {int(r.fell)})"
                 for s, r in settled.loc[initial].iterrows()]
        print(f"- Settling from standing, {label}: steady trot within {SETTLE_SECONDS:g} s in "
              + ", ".join(parts) + f" runs at f = {', '.join(f'{f:g}' for f in SETTLE_FREQS_HZ)} Hz.")
