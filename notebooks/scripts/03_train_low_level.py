# %% [markdown]
# # 03 · Training the low-level phase tracker
#
# Stage 1 of the paper (section III-B): a PPO policy π_l(a | s, φ) that makes the Go1's legs follow
# four phase oscillators at any commanded velocity v and stepping frequency f. The oscillators are
# integrated at 1 kHz inside the 500-Hz physics loop from the feet's normalized ground reaction
# forces; the policy sees their phases (cos, sin) and acts at 100 Hz; r_Phase rewards load in stance
# (φ in [π, 2π)) and penalizes it in swing. Velocity and frequency commands are randomized
# independently (v_x in [0.6, 1.0] m/s, f in [1, 4] Hz, 10% "stand" commands), with domain
# randomization of friction, trunk mass, motor strength, action latency (0-20 ms), sensor noise and
# pushes.
#
# **A departure, and why.** Within the budget this repository sets itself (a 2-core CPU, at most two
# hours of training), plain joint-target PPO learned 2.5-4 Hz but not the slow end reliably in a
# feasibility probe. So the shipped policy acts as a *residual* on a phase-driven foot-trajectory
# prior (`mw_lib.go1.gait_prior`, in the spirit of policies modulating trajectory generators): the
# oscillator phase sets where each foot goes (swing arc / stance stroke), the policy learns balance
# and how to load the feet. The plain variant (actions = offsets from the default pose) is the
# ablation (`PLAIN = True`).
#
# **How the shipped policy is made** (`mw_lib.training.low_level.LowLevelRecipe`, run by `train_recipe`): 8 M
# steps from scratch (seed 1), checkpoints every 2 M; each checkpoint is scored on *validation*
# frequencies between the test ones (1.25, 1.75, ..., 3.75 Hz: worst mean deviation + falls + speed
# error) and the best is shipped. Late in training the policy learned to put the RF foot down again
# shortly after lift-off in slow gaits — an extra step that the validation catches without looking
# at the test protocol of notebook 04. (A fine-tune with a cost on any swing contact, tried to
# remove it, taught the feet to graze the ground instead and was dropped.)
#
# By default (`TRAIN = False`) the notebook loads the shipped policy from
# `results/checkpoints/low_level_sim/` and shows how it was trained; `TRAIN = True` reruns the whole
# recipe (about an hour here). A smoke run trains for a few thousand steps into a scratch folder and
# never touches `results/`.

# %% tags=["parameters"]
SMOKE = False
TRAIN = False             # retrain instead of loading the shipped policy
PLAIN = False             # the ablation: no foot-trajectory prior
TOTAL_STEPS = 8_000_000   # environment steps (10 ms each)
N_ENVS = 32               # robots simulated together (mujoco.rollout on 2 threads)
N_STEPS = 256             # steps per robot per rollout (the shipped run: 32 x 256)
SEED = 1                  # seed of the task, PPO and torch

# %%
# Derived sizes. A smoke run trains briefly, always into scratch.
if SMOKE:
    TRAIN, TOTAL_STEPS, N_ENVS = True, 8192, 8
print(f"SMOKE={SMOKE} TRAIN={TRAIN} PLAIN={PLAIN} TOTAL_STEPS={TOTAL_STEPS:,} N_ENVS={N_ENVS} SEED={SEED}")

# %%
import dataclasses
import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import REPO_ROOT
from mw_lib.plots import low_level as low_level_plots
from mw_lib.policies.export import export_torchscript, load_torchscript
from mw_lib.policies.low_level import LowLevelPolicy
from mw_lib.policies.registry import (LOW_LEVEL_DIRS, LOW_LEVEL_FAST_PATH_DIR, LOW_LEVEL_PLAIN_DIR,
                                     LOW_LEVEL_PLAIN_SLOW_GAIT_DIR, LOW_LEVEL_SLOW_GAIT_DIR)
from mw_lib.runner import output_dir, record_metrics
from mw_lib.tasks.phase_tracking import TaskConfig
from mw_lib.training.low_level import LowLevelRecipe, PPOConfig, ship, train_low_level, train_recipe

OUT = output_dir(SMOKE)
FIG_DIR = OUT / "figures"
FIG_DIR.mkdir(parents=True, exist_ok=True)
shipped_dir = LOW_LEVEL_PLAIN_DIR if PLAIN else LOW_LEVEL_DIRS["sim"]
task_cfg = TaskConfig(trajectory_prior=not PLAIN,
                      action_scale=(0.2, 0.5, 0.5) if PLAIN else TaskConfig.action_scale)
ppo_cfg = PPOConfig(total_steps=TOTAL_STEPS, seed=SEED, n_envs=N_ENVS, n_steps=N_STEPS,
                    progress_bar=True)
if SMOKE:
    ppo_cfg = dataclasses.replace(ppo_cfg, n_steps=256, batch_size=1024, eval_every=4096,
                                  checkpoint_every=4096)

# %% [markdown]
# ## The configuration
#
# Every number of the run: PPO's hyper-parameters and the task's commands, reward scales, action
# scaling and randomization. The same dataclasses are written into the policy's sidecar.

# %%
pd.DataFrame({"value": {k: str(v) for k, v in dataclasses.asdict(ppo_cfg).items()}})

# %%
cfg = dataclasses.asdict(task_cfg)
reward_scales = {k: v for k, v in cfg.pop("reward").items()}
pd.concat([pd.DataFrame({"task": {k: str(v) for k, v in cfg.items() if k != "randomization"}}),
           pd.DataFrame({"randomization": {k: str(v) for k, v in cfg["randomization"].items()}}),
           pd.DataFrame({"reward": {k: str(v) for k, v in reward_scales.items()}})], axis=1).fillna("")

# %% [markdown]
# ## Train, or load the shipped policy
#
# Training writes into a run folder (`runs/...`, not committed: TensorBoard logs, periodic
# checkpoints) and then ships the final policy, its observation normalization, its sidecar and its
# training log into `results/checkpoints/`. Throughput (environment steps per second with PPO in the
# loop) is recorded in the sidecar.

# %%
if TRAIN and not SMOKE and not PLAIN:
    recipe = LowLevelRecipe(total_steps=TOTAL_STEPS, seed=SEED, n_envs=N_ENVS, n_steps=N_STEPS)
    train_recipe(recipe, REPO_ROOT / "runs", shipped_dir)
    policy_dir = shipped_dir
elif TRAIN:
    run_dir = (OUT / "runs" if SMOKE else REPO_ROOT / "runs") / f"low_level_{'plain' if PLAIN else 'prior'}_s{SEED}"
    sidecar = train_low_level(ppo_cfg, task_cfg, run_dir, final_eval=not SMOKE)
    policy_dir = run_dir if SMOKE else ship(run_dir, shipped_dir)
    if SMOKE:
        (run_dir / "progress.csv").write_bytes((run_dir / "tensorboard" / "progress.csv").read_bytes())
        (run_dir / "policy.json").write_text(json.dumps(sidecar, default=float))
else:
    policy_dir = shipped_dir
sidecar = json.loads((policy_dir / "policy.json").read_text())
policy = LowLevelPolicy.load(policy_dir)
print(f"policy: {policy_dir}")
print(f"env steps {sidecar['env_steps']:,}, wall time {sidecar['wall_time_s'] / 60:.1f} min, "
      f"{sidecar['env_steps_per_s']:.0f} env steps/s, commit {sidecar['git_commit'][:12]}")
if "selected_checkpoint" in sidecar:
    print(f"selected checkpoint {sidecar['selected_checkpoint']} of: {sidecar['command']}")

# %% [markdown]
# ## Checkpoint selection
#
# The validation scores of the run's checkpoints (lower is better); the best one is shipped.

# %%
pd.DataFrame(sidecar["selection"]["candidates"]) if "selection" in sidecar else print("no selection (single-stage run)")

# %% [markdown]
# ## Learning curves
#
# Episode return, the velocity-tracking term and r_Phase (its stance and swing halves summed), per
# control step, over training. Every reward term is logged separately (TensorBoard `reward/<name>`).

# %%
progress = pd.read_csv(policy_dir / "progress.csv")
low_level_plots.learning_curves(progress)
plt.tight_layout()
plt.savefig(FIG_DIR / f"low_level_learning_curves{'_plain' if PLAIN else ''}.png", dpi=120)
plt.show()

# %% [markdown]
# ## Frequency tracking during training
#
# Every `eval_every` steps the trainer ran the policy for 8 s at a few frequencies (v = 0.8 m/s, no
# randomization) and logged the mean stepping-frequency deviation and the forward speed. Runs
# started from 2026-12-20 on use validation frequencies (1.4, 2.25, 3.75 Hz); the shipped
# `low_level_sim` run predates that and logged 1.5, 2.5 and 4.0 Hz, three of the test frequencies.
# Nothing was chosen from this log.

# %%
evals = pd.DataFrame(sidecar.get("training_evaluations", []))
evals

# %% [markdown]
# ## Final metrics (the Fig. 6 protocol, 20 s per frequency)
#
# Measured right after training on the shipped policy; notebook 04 re-measures them and draws the
# figures.

# %%
final = pd.DataFrame(sidecar["final_metrics"]["per_freq"]) if "final_metrics" in sidecar else pd.DataFrame()
final

# %% [markdown]
# ## Training throughput: the fast path (128 robots x 64 steps)
#
# SB3 pays a fixed cost per environment step (policy inference, the rollout buffer, the callback)
# for all robots at once. The shipped run stepped 32 robots x 256 steps per rollout; `PPOConfig`'s
# default is now 128 x 64 — the same 8192-step rollout — which pays that cost for four times as many
# robots. `python -m mw_lib bench --json --n-envs N` measures, at each robot count and on the same
# quiet machine, the physics alone (the task's own `mujoco.rollout` calls replayed), the task, and
# SB3 collecting and learning (`results/tables/bench_*.json`). The shipped recipe rerun at 128 x 64
# (8 M steps, seed 1, checkpoint selection on the validation frequencies,
# `results/checkpoints/low_level_sim_128x64/`) shows what the fast path learns in the same budget of
# steps; the shipped policy stays the 32 x 256 one, on which everything downstream was trained.

# %%
bench_rows = []
for path in sorted((REPO_ROOT / "results" / "tables").glob("bench_*_envs.json"), key=lambda p: int(p.name.split("_")[1])):
    b = json.loads(path.read_text())
    bench_rows.append({"robots": b["n_envs"], "physics limit (env steps/s)": b["task_physics_limit_env_steps_per_s"],
                       "task": b["task_env_steps_per_s"], "SB3 collect": b["ppo_collect_env_steps_per_s"],
                       "SB3 end to end": b["ppo_env_steps_per_s"], "task / limit": b["task_to_physics_ratio"],
                       "collect / limit": b["ppo_collect_to_physics_ratio"], "end to end / limit": b["ppo_to_physics_ratio"],
                       "load (1 min)": b.get("load_average_1min")})
bench_table = pd.DataFrame(bench_rows).round(2)
bench_table

# %%
fast_dir = LOW_LEVEL_FAST_PATH_DIR
runs = {"shipped (32 x 256)": sidecar}
if fast_dir.exists():
    runs["fast path (128 x 64)"] = json.loads((fast_dir / "policy.json").read_text())
run_rows = []
for name, sc in runs.items():
    per_f = sc.get("final_metrics", {}).get("per_freq", [])
    run_rows.append({"run": name, "robots x steps": f"{sc['ppo_config']['n_envs']} x {sc['ppo_config']['n_steps']}",
                     "env steps": sc["env_steps"], "wall (min)": sc["wall_time_s"] / 60,
                     "env steps/s (end to end)": sc["env_steps_per_s"],
                     "env steps/s (collect)": sc.get("collect_env_steps_per_s", np.nan),
                     "max abs deviation (Hz)": max((abs(r["deviation_mean_hz"]) for r in per_f), default=np.nan),
                     "falls": sum(r["fell"] for r in per_f),
                     "speed (m/s)": f"{min(r['speed_mps'] for r in per_f):.2f}-{max(r['speed_mps'] for r in per_f):.2f}" if per_f else ""})
run_table = pd.DataFrame(run_rows).round(3)
table_dir = OUT / "tables"
table_dir.mkdir(parents=True, exist_ok=True)
bench_table.to_csv(table_dir / "training_throughput_bench.csv", index=False)
run_table.to_csv(table_dir / "training_throughput_runs.csv", index=False)
(table_dir / "training_throughput.md").write_text(
    bench_table.to_markdown(index=False) + "\n\n" + run_table.to_markdown(index=False) + "\n")
run_table

# %% [markdown]
# ## The recipe or the seed? Seeds 1-3 of the fast path and of the plain variant
#
# One seed cannot tell whether the fast path's extra steps at 1.5 Hz belong to the recipe or to
# seed 1. The same 128 x 64 recipe (8 M steps, checkpoints every 2 M, the checkpoint chosen on the
# validation frequencies) was trained with seeds 2 and 3 (`python -m mw_lib train-low --out
# runs/low_level_prior_128x64_8M_sS --total-steps 8000000 --seed S --n-envs 128 --n-steps 64`,
# then `select_checkpoint` and `ship_checkpoint`; `results/checkpoints/low_level_sim_128x64_sS/`).
# The plain joint-target variant (the paper's action space, no gait prior) was trained with seeds
# 2 and 3 by its own fixed recipe (3 M steps at 32 x 256, the final policy shipped, as for seed 1;
# the command is in each `results/checkpoints/low_level_plain_sS/policy.json`). The two recipes
# differ in budget and rollout shape, so the table compares how each recipe's seeds spread, not
# the prior against the plain variant at an equal budget.
#
# **The slow-gait recipe.** All of these seeds put the RF foot down again early in swing (phase
# about 1 rad) somewhere between 1.25 and 1.75 Hz, where the prior's stroke (at most 0.24 m) cannot
# carry 0.8 m/s (it needs v / 2f = 0.27 m at 1.5 Hz) and only a sixth of the uniform draws fall.
# Probed on seed 2 at validation frequencies only (`results/tables/low_level_probes.md`, 1.4 and
# 1.6 Hz added to the validation set): a swing-contact cost made the extra step worse; a 0.32-m
# stroke alone left 0.30 Hz of it at its best checkpoint; the stroke with frequencies drawn
# uniformly in log f (as many draws below 2 Hz as above) held every validation frequency within
# 0.034 Hz at its 6-M checkpoint (its 8-M one stepped too fast again at 1.25-1.4 Hz). That recipe
# (`low_level.SLOW_GAIT_RECIPE`: `python -m mw_lib train-low --out runs/slow_gait_sS --total-steps
# 8000000 --seed S --prior-max-stroke-m 0.32 --freq-sampling log`, then `low_level.ship_run`, which
# chooses the checkpoint at the slow-band validation frequencies) was trained with seeds 1-3 (two
# runs side by side, one core each) and ships as `results/checkpoints/low_level_sim_slow_gait[_sS]/`.
# Seed 2 is the probe run itself; seeds 1 and 3 were trained after the recipe was fixed.
#
# **Does the prior earn its place?** The plain joint-target variant with the slow-gait recipe's
# budget, rollout shape, frequency draws and checkpoint selection (`low_level.PLAIN_SLOW_GAIT_RECIPE`:
# `python -m mw_lib train-low --out runs/plain_equal_sS --total-steps 8000000 --seed S
# --freq-sampling log --no-trajectory-prior --action-scale 0.2 0.5 0.5`, then `low_level.ship_run`;
# `results/checkpoints/low_level_plain_slow_gait[_sS]/`), seeds 1-3 as for the prior: seed against
# seed, the same budget, draws and selection, only the action space differs.
#
# `oscillator_freq_hz` is the rate the RF oscillator actually ran at (its unwrapped phase advance):
# the GRF feedback of eq. 5 slows it below the command, and touchdowns that follow it step at that
# rate, so a deviation equal to `oscillator_freq_hz - freq_hz_cmd` is the oscillator's, not the legs'.
#
# Each shipped seed is measured once by the paper's frequency-tracking protocol (the six test
# frequencies, 20 s each, as notebook 04; `mw_lib.evaluation.seed_spread`), and the learning
# curves are drawn with their spread. A seed missing from `results/` is skipped.

# %%
from mw_lib.evaluation import seed_spread

recipes = {"prior, fast path (128 x 64, 8 M)": seed_spread.seed_folders(LOW_LEVEL_FAST_PATH_DIR),
           "plain joint targets (32 x 256, 3 M)": seed_spread.seed_folders(LOW_LEVEL_PLAIN_DIR),
           "prior, slow-gait recipe (128 x 64, 8 M)": seed_spread.seed_folders(LOW_LEVEL_SLOW_GAIT_DIR),
           "plain joint targets, slow-gait recipe (128 x 64, 8 M)":
               seed_spread.seed_folders(LOW_LEVEL_PLAIN_SLOW_GAIT_DIR)}
recipes = {name: dirs for name, dirs in recipes.items() if dirs}
print({name: sorted(d) for name, d in recipes.items()}, "seeds shipped")
seed_table = pd.concat([seed_spread.seed_rows(d, seconds=8.0 if SMOKE else 20.0, warmup_s=3.0, recipe=name)
                        for name, d in recipes.items()], ignore_index=True)
seed_sum = seed_spread.seed_summary(seed_table)
seed_sidecars = {(name, s): json.loads((d / "policy.json").read_text())
                 for name, dirs in recipes.items() for s, d in dirs.items()}
seed_sum["env_steps"] = [int(seed_sidecars[k]["env_steps"]) for k in zip(seed_sum.recipe, seed_sum.seed)]
seed_sum["wall_min"] = [round(seed_sidecars[k]["wall_time_s"] / 60, 1) for k in zip(seed_sum.recipe, seed_sum.seed)]
seed_table.to_csv(table_dir / "low_level_seeds.csv", index=False)
by_freq = seed_table.pivot_table(index="freq_hz_cmd", columns=["recipe", "seed"], values="deviation_mean_hz",
                                 sort=False)
by_freq.columns = [f"{r}, seed {s}" for r, s in by_freq.columns]
(table_dir / "low_level_seeds.md").write_text(
    "Low-level recipes per seed (the fast path: 128 x 64, 8 M steps, checkpoint chosen on the validation "
    "frequencies; the plain joint-target variant: 32 x 256, 3 M steps, final policy; the slow-gait recipe: the "
    "fast path with log-uniform frequency draws and a 0.32-m prior stroke, checkpoint chosen at the slow-band "
    "validation frequencies), measured at the paper's six frequencies (v = 0.8 m/s, 20 s, the first 3 s left "
    "out; notebook 03).\n\n"
    + seed_sum.to_markdown(index=False, floatfmt=".3f") + "\n\nMean deviation (Hz) per frequency:\n\n"
    + by_freq.to_markdown(floatfmt=".3f") + "\n")
display(seed_sum)
display(by_freq.round(3))

# %%
fig, ax = plt.subplots(figsize=(7, 3.6))
for (name, dirs), colour in zip(recipes.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red")):
    if dirs:
        low_level_plots.seed_learning_curves(seed_spread.learning_curves(dirs), ax=ax, label=name, color=colour)
plt.tight_layout()
plt.savefig(FIG_DIR / "low_level_seed_spread.png", dpi=120)
plt.show()

# %% [markdown]
# The prior against the plain variant at an equal budget, on the **validation** frequencies (the
# slow-band set that chose both checkpoints; 12 s each, as the selection): every seed shipped for
# both recipes.

# %%
from tqdm.auto import tqdm

from mw_lib.training.low_level import VALIDATION_FREQS_SLOW_BAND_HZ, task_config_from_sidecar, validation_score

prior_seeds = seed_spread.seed_folders(LOW_LEVEL_SLOW_GAIT_DIR)
plain_seeds = seed_spread.seed_folders(LOW_LEVEL_PLAIN_SLOW_GAIT_DIR)
shared_seeds = sorted(set(prior_seeds) & set(plain_seeds))[:1 if SMOKE else None]  # seed against seed only
equal = {(name, s): dirs[s] for s in shared_seeds
         for name, dirs in (("prior (slow-gait recipe)", prior_seeds), ("plain joint targets (same recipe)", plain_seeds))}
equal_rows = []
for (name, seed), folder in tqdm(equal.items(), desc="policies"):
    pol = LowLevelPolicy.load(folder, task_config=task_config_from_sidecar(json.loads((folder / "policy.json").read_text())))
    vs = validation_score(pol, seconds=6.0 if SMOKE else 12.0,
                          freqs_hz=VALIDATION_FREQS_SLOW_BAND_HZ[:2] if SMOKE else VALIDATION_FREQS_SLOW_BAND_HZ)
    equal_rows += [{"variant": name, "seed": seed, "freq_hz_cmd": r["freq_hz_cmd"], "deviation_mean_hz": r["deviation_mean_hz"],
                    "deviation_var": r["deviation_var"], "speed_mps": r["speed_mps"], "fell": r["fell"]} for r in vs["per_freq"]]
if equal_rows:
    equal_table = pd.DataFrame(equal_rows)
    equal_wide = equal_table.pivot_table(index="freq_hz_cmd", columns=["variant", "seed"], values="deviation_mean_hz",
                                         sort=False)
    equal_wide.columns = [f"{v}, seed {s}" for v, s in equal_wide.columns]
    equal_table.to_csv(table_dir / "low_level_gait_prior_equal_budget.csv", index=False)
    (table_dir / "low_level_gait_prior_equal_budget.md").write_text(
            "The gait prior against the plain joint-target variant at an equal budget (the slow-gait recipe: 128 x 64, "
            "8 M steps, log-uniform f draws, checkpoint chosen at the slow-band validation frequencies), seeds "
            f"{', '.join(map(str, shared_seeds))} of each, at those validation frequencies (v = 0.8 m/s, 12 s, the first "
            "3 s left out; notebook 03). Mean deviation (Hz) per frequency:\n\n" + equal_wide.to_markdown(floatfmt=".3f")
            + "\n\nAll rows:\n\n" + equal_table.to_markdown(index=False, floatfmt=".4f") + "\n")
    display(equal_wide.round(3))
else:
    print("no equal-budget pair shipped")

# %% [markdown]
# ## Deployment: TorchScript
#
# The paper deploys its policies as TorchScript. The export folds the observation normalization in;
# the exported module and the SB3 policy must give the same actions.

# %%
ts_path = export_torchscript(policy, (OUT / "policy_smoke.ts") if SMOKE else (policy_dir / "policy_torchscript.pt"))
if not SMOKE:
    (policy_dir / "policy_torchscript.json").write_text(json.dumps(
        {"exported_from": "policy.zip + vecnormalize.pkl", "sidecar": "policy.json",
         "input": "raw observation (n, 53)", "output": "action (n, 12) in [-1, 1]"}, indent=2))
obs = np.random.default_rng(0).normal(size=(64, 53))
max_diff = float(np.abs(load_torchscript(ts_path)(obs) - policy(obs)).max())
print(f"TorchScript vs SB3: max |action difference| = {max_diff:.2e}")
assert max_diff < 1e-5

# %%
record_metrics("03_train_low_level", {
    "env_steps": sidecar["env_steps"], "wall_time_s": sidecar["wall_time_s"],
    "env_steps_per_s": sidecar["env_steps_per_s"], "torchscript_max_diff": max_diff,
    "final_metrics": sidecar.get("final_metrics", {}).get("per_freq", [])}, SMOKE)

# %% [markdown]
# ## What this shows
#
# Printed from the policy's sidecar (its training record, checkpoint selection and the final
# metrics measured right after training) and from the TorchScript check above.

# %%
from pathlib import Path

print(f"- Policy {policy_dir.name}: {sidecar['env_steps']:,} env steps, {sidecar['wall_time_s'] / 60:.1f} min of "
      f"training, {sidecar['env_steps_per_s']:.0f} env steps/s end to end (from its sidecar).")
if "selection" in sidecar:
    cands = sidecar["selection"]["candidates"]
    chosen = next((c for c in cands if Path(c["folder"]).name == sidecar.get("selected_checkpoint")),
                  min(cands, key=lambda c: c["score"]))
    print(f"- Checkpoint selection: {len(cands)} candidates scored on the validation frequencies "
          f"{', '.join(f'{f:g}' for f in sidecar['selection']['validation_freqs_hz'])} Hz (lower is better); "
          f"shipped {Path(chosen['folder']).name} with score {chosen['score']:.3f} "
          f"(best of all: {min(c['score'] for c in cands):.3f}; worst: {max(c['score'] for c in cands):.3f}), "
          f"max |deviation| {chosen['max_abs_deviation_hz']:.3f} Hz and {chosen['falls']} falls on validation.")
else:
    print("- No checkpoint selection in this sidecar (a single-stage run).")
for r in seed_sum.itertuples():
    print(f"- {r.recipe}, seed {r.seed}: worst |mean deviation| {r.max_abs_deviation_hz:.3f} Hz at {r.at_freq_hz:g} Hz, "
          f"largest variance {r.max_deviation_var:.4f}, {r.falls} falls; the paper's bounds hold at "
          f"{r.freqs_within_bounds} of {r.n_freqs} frequencies.")
if equal_rows:
    worst = (equal_table.assign(a=equal_table.deviation_mean_hz.abs())
             .groupby(["variant", "seed"], sort=False)["a"].agg(["max", "idxmax"]))
    print("- Equal budget, validation frequencies: " + "; ".join(
        f"{v} seed {s}: worst |mean deviation| {w['max']:.3f} Hz at {equal_table.loc[w['idxmax'], 'freq_hz_cmd']:g} Hz"
        for (v, s), w in worst.iterrows()) + ".")
if len(final):
    fm = sidecar["final_metrics"]
    dev = final.set_index("freq_hz_cmd")["deviation_mean_hz"].abs()
    print(f"- Final metrics ({fm.get('seconds', float('nan')):g} s per frequency at v = {fm.get('vx_mps', float('nan')):g} m/s, "
          f"{len(final)} frequencies): worst |mean deviation| {dev.max():.3f} Hz (at {dev.idxmax():g} Hz), "
          f"largest variance {final['deviation_var'].max():.1e}, speed {final['speed_mps'].min():.2f}-"
          f"{final['speed_mps'].max():.2f} m/s, {int(final['fell'].sum())} falls.")
else:
    print("- No final metrics in this sidecar (the run skipped the final evaluation); notebook 04 measures them.")
print(f"- TorchScript export against the SB3 policy on {len(obs)} random observations: max |action difference| "
      f"{max_diff:.1e}.")
