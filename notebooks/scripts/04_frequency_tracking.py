# %% [markdown]
# # 04 · Frequency tracking with the low-level policy (paper Fig. 5, 6, 7)
#
# The paper's first experiment: only the low-level phase tracker and the oscillators, on flat
# ground, commanded to walk at v = 0.8 m/s at six nominal frequencies f in {1.5, 2.0, ..., 4.0} Hz.
# The stepping frequency is read off the RF leg's normalized GRF sampled at 500 Hz: a touchdown is a
# rising crossing of a small threshold, a gait cycle the time between consecutive touchdowns, the
# deviation the per-cycle frequency minus f (mean and variance over the window after a warm-up).
# The paper reports |mean deviation| < 0.05 Hz and variance < 0.01 at every f, and a base whose
# height varies less at higher f.
#
# Targets we hold ourselves to: the paper's numbers (aiming under 0.02 Hz), forward speed within
# 0.1 m/s of 0.8, no fall in 20 s at any f, and a gait that visibly changes with f.

# %% tags=["parameters"]
SMOKE = False
FREQS_HZ = [1.5, 2.0, 2.5, 3.0, 3.5, 4.0]  # commanded stepping frequencies
VX_MPS = 0.8                              # forward velocity command
SECONDS = 20.0                            # simulated time per frequency
WARMUP_S = 3.0                            # excluded from the metrics
WINDOW_S = 5.0                            # base-height window (2500 samples at 500 Hz), as the paper
GRF = "sim"                               # which shipped policy / G source
SEED = 0
# Randomized worlds (python -m mw_lib robustness): episodes per policy and set, their length,
# the sets, the policies (G sources) and the seed of the draws (the test draws, run once).
ROBUST_EPISODES = 100
ROBUST_SECONDS = 20.0
ROBUST_SETS = ["train", "wide", "slope", "slope-level", "rough"]  # one cell per set (each well
# inside the runner's 30-min cell limit)
# label -> (G source, folder; None: the shipped policy of that source); a missing folder is skipped
ROBUST_POLICIES = {"sim": ("sim", None), "predicted": ("predicted", None),
                   "sim robust": ("sim", "results/checkpoints/low_level_sim_robust"),
                   "sim rough": ("sim", "results/checkpoints/low_level_sim_rough")}
ROBUST_SEED = 2026

# %%
# Derived sizes: a smoke run simulates 8 s per frequency.
if SMOKE:
    SECONDS = 8.0
    ROBUST_EPISODES, ROBUST_SECONDS = 2, 5.0
    FREQS_VARIANTS = [2.0]
else:
    FREQS_VARIANTS = FREQS_HZ
print(f"SMOKE={SMOKE}: {len(FREQS_HZ)} frequencies x {SECONDS} s at v = {VX_MPS} m/s")

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib.evaluation.frequency_tracking import film_strip_frames, frequency_tracking_metrics, rollout_low_level
from mw_lib.plots import low_level as low_level_plots
from mw_lib.policies.registry import load_low_level
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)
FIG_DIR, TABLE_DIR = OUT / "figures", OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
policy = load_low_level(GRF)

# %% [markdown]
# ## Run the six frequencies
#
# One robot per frequency, simulated together, no domain randomization, oscillators fed the
# simulated GRF.

# %%
traces = rollout_low_level(policy, FREQS_HZ, VX_MPS, seconds=SECONDS, seed=SEED)
rows = frequency_tracking_metrics(traces, warmup_s=WARMUP_S, window_s=WINDOW_S)
for r in rows:  # stride length and duty factor show how the gait changes with f
    i = FREQS_HZ.index(r["freq_hz_cmd"])
    g = traces["grf"][i, int(WARMUP_S / traces["dt"]):, 0]
    r["duty_factor"] = float(np.mean(g > 0.05))
    r["stride_m"] = r["speed_mps"] / r["freq_hz_measured"] if r["freq_hz_measured"] else float("nan")
table = pd.DataFrame(rows).set_index("freq_hz_cmd")
table

# %% [markdown]
# ## Fig. 6 (a): the RF leg's normalized GRF at 2.0 Hz, 2500 samples at 500 Hz
#
# Red dashed lines: touchdowns (the first upward crossing of each cycle).

# %%
i2 = FREQS_HZ.index(2.0) if 2.0 in FREQS_HZ else 0
start = int(WARMUP_S / traces["dt"])
low_level_plots.grf_with_touchdowns(traces["grf"][i2, start:, 0], traces["dt"], freq_hz=FREQS_HZ[i2])
plt.tight_layout(); plt.savefig(FIG_DIR / "fig6a_grf_touchdowns.png", dpi=120); plt.show()

# %% [markdown]
# ## Fig. 6 (b): frequency deviation per commanded frequency
#
# Mean (dots) and standard deviation (bars) of per-cycle frequency minus command; the green band is
# the paper's |mean| < 0.05 Hz.

# %%
low_level_plots.frequency_deviation(rows)
plt.tight_layout(); plt.savefig(FIG_DIR / "fig6b_frequency_deviation.png", dpi=120); plt.show()

# %% [markdown]
# ## Fig. 7: base height at 2.0 Hz over 5 s, and its range against f

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 3.5), gridspec_kw={"width_ratios": [2, 1]})
window = slice(start, start + int(WINDOW_S / traces["dt"]))
low_level_plots.base_height_trace(traces["base_height"][i2, window], traces["dt"], ax=axes[0], freq_hz=FREQS_HZ[i2])
low_level_plots.base_height_range(rows, ax=axes[1])
plt.tight_layout(); plt.savefig(FIG_DIR / "fig7_base_height.png", dpi=120); plt.show()

# %% [markdown]
# ## Fig. 5: film strips at 4.0 and 1.5 Hz
#
# Five frames, every 10th frame of a 60-fps video (1/6 s apart), the RF leg lit. At 4.0 Hz the robot
# takes short quick steps; at 1.5 Hz long slow strides.

# %%
fig, axes = plt.subplots(2, 5, figsize=(14, 4.4))
for row, f in zip(axes, (4.0, 1.5)):
    frames, times = film_strip_frames(policy, f, VX_MPS, start_s=4.0, seed=SEED)
    low_level_plots.film_strip(frames, axes=row, title=f"{f} Hz")
plt.tight_layout(); plt.savefig(FIG_DIR / "fig5_film_strips.png", dpi=110); plt.show()

# %% [markdown]
# ## The table, and the targets
#
# Written to `results/tables/frequency_tracking.{csv,md}`.

# %%
cols = ["freq_hz_measured", "deviation_mean_hz", "deviation_var", "speed_mps", "base_height_mean_m",
        "base_height_range_m", "duty_factor", "stride_m", "n_cycles", "fell"]
out_table = table[cols]
out_table.to_csv(TABLE_DIR / "frequency_tracking.csv")
(TABLE_DIR / "frequency_tracking.md").write_text(out_table.to_markdown(floatfmt=".4f"))
checks = {
    "|mean deviation| < 0.05 Hz at every f": bool((out_table.deviation_mean_hz.abs() < 0.05).all()),
    "|mean deviation| < 0.02 Hz at every f": bool((out_table.deviation_mean_hz.abs() < 0.02).all()),
    "deviation variance < 0.01 at every f": bool((out_table.deviation_var < 0.01).all()),
    "speed within 0.1 m/s of 0.8 at every f": bool(((out_table.speed_mps - VX_MPS).abs() < 0.1).all()),
    f"no falls in {SECONDS:.0f} s": bool(not out_table.fell.any()),
}
pd.Series(checks, name="met")

# %% [markdown]
# ## Ablation: plain joint targets (no foot-trajectory prior)
#
# The same protocol on the plain variant (actions are offsets from the default pose; see notebook 03
# for its budget). Written to `results/tables/frequency_tracking_plain.{csv,md}`.

# %%
from mw_lib.policies.registry import LOW_LEVEL_PLAIN_DIR

if (LOW_LEVEL_PLAIN_DIR / "policy.zip").exists():
    plain = load_low_level(folder=LOW_LEVEL_PLAIN_DIR)
    plain_rows = frequency_tracking_metrics(rollout_low_level(plain, FREQS_HZ, VX_MPS, seconds=SECONDS, seed=SEED),
                                            warmup_s=WARMUP_S, window_s=WINDOW_S)
    plain_table = pd.DataFrame(plain_rows).set_index("freq_hz_cmd")
    plain_table.to_csv(TABLE_DIR / "frequency_tracking_plain.csv")
    (TABLE_DIR / "frequency_tracking_plain.md").write_text(plain_table.to_markdown(floatfmt=".4f"))
    print(f"plain variant: {plain.sidecar['env_steps']:,} env steps of training")
    display(plain_table)
else:
    plain_rows = None
    print(f"no plain-variant policy shipped at {LOW_LEVEL_PLAIN_DIR}")

# %% [markdown]
# ## Randomized worlds, slopes and model variants
#
# The paper's robot walks outdoors; the frequency-tracking protocol above is one flat, nominal world.
# Here each shipped policy walks `ROBUST_EPISODES` episodes of `ROBUST_SECONDS` s at v = 0.8 m/s and
# f drawn uniformly in 1.5-4 Hz, in four sets of worlds (docs/protocols.md, robustness): the
# standard training randomization (the shipped sim policy's), a wider one (friction x0.4-1.5, trunk mass -1 to +2.5 kg, motors
# x0.8-1.2, latency 0-40 ms, pushes up to 0.5 m/s every ~3 s), and slopes of 0-6 degrees in any
# direction with the IMU reading the true gravity (`slope`) or gravity against the ground's normal
# (`slope-level`, biased by the slope angle). A fifth set, mildly rough ground (`rough`: bumps
# 0.2 m apart, 0-4 cm peak to peak, `mw_lib.go1.terrain`), runs from
# `python -m mw_lib robustness --randomization rough` too. `sim robust` is the sim policy fine-tuned
# with the wide randomization and slopes; `sim rough` is `sim robust` fine-tuned 2 M steps more with
# bumps of 0-5 cm added (training draws), chosen on validation draws
# (`results/tables/low_level_selection_sim_rough.md`). Each set runs in a cell of its own (all of
# them in one cell ran past the runner's 30-min cell limit on two busy cores). The goal set for them:
# 0 falls in 100 episodes with the training randomization, at most 2 with the wide one, none on slopes
# or mildly rough ground, median |deviation| < 0.03 Hz. These are the test draws (seed 2026);
# choices are made on other seeds.

# %%
from mw_lib.evaluation.model_variants import variant_sweep
from mw_lib.evaluation.robustness import robustness_table

from mw_lib import REPO_ROOT

robust_policies = {label: load_low_level(g, None if folder is None else REPO_ROOT / folder)
                   for label, (g, folder) in ROBUST_POLICIES.items()
                   if folder is None or (REPO_ROOT / folder / "policy.zip").exists()}
print("policies:", list(robust_policies))
robust_parts = {}


def run_set(name):
    """Every policy in one randomization set (a cell each: the runner limits a cell to 30 min)."""
    robust_parts[name] = robustness_table(robust_policies, [name], ROBUST_EPISODES,
                                          seconds=ROBUST_SECONDS, seed=ROBUST_SEED)
    return robust_parts[name][0][["policy", "randomization", "episodes", "falls",
                                  "deviation_abs_median_hz"]]

# %%
run_set(ROBUST_SETS[0])

# %%
run_set(ROBUST_SETS[1])

# %%
run_set(ROBUST_SETS[2])

# %%
run_set(ROBUST_SETS[3])

# %%
run_set(ROBUST_SETS[4])

# %% [markdown]
# All sets together, the policies in the order above:

# %%
robust_summary = pd.concat([robust_parts[n][0] for n in ROBUST_SETS], ignore_index=True)
robust_episodes = pd.concat([robust_parts[n][1] for n in ROBUST_SETS], ignore_index=True)
order = {label: i for i, label in enumerate(robust_policies)}
robust_summary = robust_summary.sort_values("policy", key=lambda c: c.map(order), kind="stable")
robust_episodes = robust_episodes.sort_values("policy", key=lambda c: c.map(order), kind="stable")
robust_summary.to_csv(TABLE_DIR / "robustness.csv", index=False)
robust_episodes.to_csv(TABLE_DIR / "robustness_episodes.csv", index=False)
(TABLE_DIR / "robustness.md").write_text(robust_summary.to_markdown(index=False, floatfmt=".4f"))
display(robust_summary[["policy", "randomization", "episodes", "falls", "falls_by_freq_hz",
                        "deviation_abs_median_hz", "deviation_abs_p90_hz"]])

# %%
low_level_plots.robustness(robust_episodes)
plt.tight_layout(); plt.savefig(FIG_DIR / "robustness.png", dpi=120, bbox_inches="tight"); plt.show()

# %% [markdown]
# The same policy on models that each differ from the training model in one contact or actuator
# parameter (foot condim, impratio, joint damping, armature, frictionloss, PD gains), at the six
# paper frequencies, flat and nominal otherwise: a policy that depends on one contact model shows
# here.

# %%
variants = variant_sweep(robust_policies[GRF], freqs_hz=FREQS_VARIANTS, seconds=SECONDS, warmup_s=WARMUP_S,
                         seed=SEED)
variants.to_csv(TABLE_DIR / "model_variants.csv", index=False)
(TABLE_DIR / "model_variants.md").write_text(variants.to_markdown(index=False, floatfmt=".4f"))
display(variants)

# %%
record_metrics("04_frequency_tracking", {"per_freq": rows, "checks": checks, "seconds": SECONDS,
                                         "plain_per_freq": plain_rows,
                                         "robustness": robust_summary.to_dict(orient="records"),
                                         "model_variants": variants.to_dict(orient="records")}, SMOKE)

# %% [markdown]
# ## What this shows
#
# Printed from the table above: one robot per commanded frequency, the shipped low-level policy,
# flat ground, no randomization, metrics after the warm-up. The paper's bounds are the ones the
# checks above use.

# %%
PAPER_MEAN_HZ, PAPER_VAR = 0.05, 0.01  # the paper's |mean deviation| and variance bounds
n_f = len(out_table)
dev = out_table["deviation_mean_hz"].abs()
var = out_table["deviation_var"]
def where_max(s, unit=""):
    return f"{s.max():.4g}{unit} (at {s.idxmax():g} Hz)" if s.notna().any() else "n/a (no cycles measured)"
print(f"- Measured: the '{GRF}' policy at v = {VX_MPS:g} m/s, {n_f} frequencies from {out_table.index.min():g} to "
      f"{out_table.index.max():g} Hz, {SECONDS:g} s each, metrics after a {WARMUP_S:g}-s warm-up.")
print(f"- Worst |mean deviation| {where_max(dev, ' Hz')}; largest variance {where_max(var)}.")
print(f"- The paper's bounds: |mean| < {PAPER_MEAN_HZ:g} Hz held at {int((dev < PAPER_MEAN_HZ).sum())} of {n_f} "
      f"frequencies, variance < {PAPER_VAR:g} at {int((var < PAPER_VAR).sum())} of {n_f}; checks above not met: "
      f"{'; '.join(k for k, ok in checks.items() if not ok) or 'none'}.")
print(f"- Speed {out_table['speed_mps'].min():.2f}-{out_table['speed_mps'].max():.2f} m/s; falls: "
      f"{int(out_table['fell'].sum())} of {n_f} runs; base-height range {out_table['base_height_range_m'].iloc[0]:.3f} m "
      f"at {out_table.index[0]:g} Hz, {out_table['base_height_range_m'].iloc[-1]:.3f} m at {out_table.index[-1]:g} Hz.")
if plain_rows:
    plain_dev = plain_table["deviation_mean_hz"].abs()
    print(f"- Plain variant (no foot-trajectory prior), same protocol: worst |mean deviation| {where_max(plain_dev, ' Hz')}, "
          f"{int(plain_table['fell'].sum())} falls in {len(plain_table)} runs.")
for r in robust_summary.itertuples():
    print(f"- Randomized worlds, {r.policy} policy, {r.randomization}: {r.falls} falls in {r.episodes} episodes "
          f"(commands {r.fall_freqs_hz} Hz), median |deviation| {r.deviation_abs_median_hz:.3f} Hz.")
worst = variants.iloc[1:].sort_values("max_abs_deviation_hz").iloc[-1]
print(f"- Model variants ({len(variants) - 1}): {int(variants['falls'].iloc[1:].sum())} falls in all; the largest "
      f"|mean deviation| {worst['max_abs_deviation_hz']:.3f} Hz with {worst['variant']} = {worst['value']:g} "
      f"(training model: {variants['max_abs_deviation_hz'].iloc[0]:.3f} Hz).")
