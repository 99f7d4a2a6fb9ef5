# %% [markdown]
# # 06 · Training the high-level phase modulator
#
# Stage 2 of the paper (section III-D). The low-level phase tracker of notebook 03 is frozen; a
# second, small PPO policy π_h(δω | ω_m, θ_m, φ) runs at 20 Hz on top of it and shifts the
# oscillators' frequency, ω̃ = ω_m + δω, so that the RF leg's phase follows the music's phase.
#
# **Observation (11).** The music tempo as the folded stepping frequency f_m = fold · tempo / 60 Hz
# (one RF footfall per beat, folded by powers of two into the trained 1-4 Hz), observed as
# (f_m - 2.5) / 1.5 so that 1-4 Hz reads -1..1; the music phase θ as (cos, sin), θ = 3π/2 on every
# beat; the four oscillator phases as (cos, sin) (RF, LF, RH, LH). All are already in [-1, 1] and go
# into the networks unscaled.
#
# **Networks.** Policy and value are separate 64-64 tanh MLPs. Their first layer
# (`mw_lib.modulator_network.RelativePhaseFeatures`, not in the paper) appends each oscillator's
# phase relative to the music's, (cos, sin)(φ_i - θ), to the 11 observations: what the rewards ask
# for depends on the phase error, and a small MLP fed the two phases separately learned that
# product poorly far from the beat. Started 2.3-2.5 rad from the beat, modulators without the layer
# followed where the gait was in its cycle rather than the error, their cycle-mean push was close to
# zero, and they lingered there for seconds. The observation is unchanged and all three rewards get
# the same layer.
#
# **Action.** a in [-1, 1], δω = 3 a rad/s. ±3 rad/s (±0.48 Hz) removes a half-cycle phase error
# in 1.05 s, a tenth of a training segment, and keeps ω̃ within about 30 % of ω_m over the 1.5-3.7 Hz
# that most music folds into (ω̃ is clipped to the trained 1-4 Hz). The bound was 2 rad/s until a
# validation probe at 2 rad/s, with the filter below, dithered for seconds after an antiphase start.
#
# **Rewards (the ablation of Table I).** `rhythm`: r_Rhythm = exp(-σ |obs(φ_RF) - obs(θ)|²), σ = 1;
# `reward1` (eq. 9): B(t) · exp(-(φ_RF - 3π/2)²) with B the smoothed beat train; `reward2` (eq. 10):
# -1 for each music beat that no kinematic beat (peak of G_RF in a stance, from the simulated GRF
# at 500 Hz) meets within 70 ms, +1 otherwise. Each is averaged over the five 10-ms steps of a
# high-level step. A fall ends the episode. The three runs share every other setting and the seed.
#
# **Three additions to the paper, and why.** (1) *Footfall calibration.* DESIGN.md puts the RF
# kinematic beat (peak G_RF) at φ = 3π/2, but our low level's peak comes soon after touchdown, at
# φ ≈ 3.2-3.6 rad depending on f: aligning φ_RF with θ would put every footfall about 0.1 s before
# the beat. Before training, the trainer walks the frozen low level at 1-4 Hz with δω = 0, measures
# the RF phase at its kinematic beats, and the task shifts the observed music phase and the
# phase-based targets (r_Rhythm, Reward1) by φ_kin(f_m) - 3π/2 (the table is in each sidecar).
# Reward2 looks at the footfalls themselves and needs no calibration. (2) *Smoothness.* Every reward
# has 0.25 · (Δδω)² subtracted, Δδω the change of the command (rad/s) between 50-ms steps (like
# legged_gym's action-rate term). Without any such term a probe showed r_Rhythm teaching the modulator
# to cancel the oscillator's own speed ripple within each cycle (the GRF feedback speeds φ up after
# touchdown and slows it before lift-off), with σ(ω̃) of 0.3-0.5 rad/s, ten times the paper's. The
# scale was 1.0 before the filter below took over that ripple; at 1.0 the cost also flattened the
# correction where it must cross zero, so modulators that started near that crossing lingered for
# seconds; at 0.25 (with the relative-phase layer) two probe seeds pulled in from every validation
# start.
# (3) *A moving average of the command over one step period of the music* (window 1 / f_m) between
# the modulator and the oscillators. A proportional correction of the phase error ripples with it,
# because the error itself ripples within each cycle (the GRF feedback); the rate cost weighs a
# ripple at f_m by only (2π f_m · 50 ms)², 0.22 at 1.5 Hz, so slow gaits rippled most (σ(ω̃) 0.25
# rad/s on mLO1 with the rate cost alone). An average over exactly one cycle has zeros at f_m and its
# harmonics, so the ripple averages out at every tempo, for a delay of half a cycle (0.14-0.33 s);
# the 0.25-s first-order low-pass used before only attenuated it 2.6-4.8 times at 1.5-3 Hz (0.4 of a
# cycle at 1.5 Hz, 0.75 at 3 Hz). The filter is `phase_modulation.DeltaOmegaFilter`, the same object in
# the training task and the real-time controller. A discount of 0.995 per 50-ms step (horizon
# ≈ 10 s, was 0.98 ≈ 2.5 s) lets the pull-in from antiphase pay off inside the horizon. These
# settings were chosen on five *validation* tracks (steady synthetic tempos 84-176 BPM, seeded apart from the training tracks; neither Table I nor
# the real music) by `tools/probe_modulator.py`: `results/tables/modulator_probes.md` lists every
# probe (rate and effort costs, filters, discounts, noise, the relative-phase layer) with its worst
# dt_max and σ(ω̃).
#
# **Domain randomization.** Kept on while the modulator trains (the low level's friction, trunk
# mass, motor strength, action latency, sensor noise and pushes): the modulator should work on the
# robots the low level was made for, not on one nominal robot. Every evaluation switches it off.
#
# **Music.** 10-s segments (as the paper) drawn from 60 synthetic beat tracks (63-234 BPM, slow
# tempo drift, every second one with a tempo step) and the stand-in AIST library (57 tracks, 80-135
# BPM) — without the three Table I stand-ins (mLO1, mJS4, mJB1) and without the real-music set,
# which notebook 07 uses for testing.
#
# **Budget.** One high-level step is 5 low-level steps, 25 physics steps (50 ms simulated). Each
# policy trains for the same number of high-level steps (800 k steps, 11.1 h of simulated
# walking); the wall time and steps per second of each run are in its sidecar and printed below; a
# smoke run of 1024 steps takes seconds. Every reward is trained with seeds 1, 2 and 3; the shipped
# policy of each reward is the seed chosen on the validation tracks by one rule for all three
# (`mw_lib.modulator_selection`: the smallest worst dt_max over five validation tempos, each from
# eight start phases, so that antiphase starts count; ties by the mean σ(ω̃)). The other seeds ship
# too, and notebook 07 reports the spread over all three. By default (`TRAIN = False`) the notebook
# loads the shipped policies from `results/checkpoints/high_level_{rhythm,reward1,reward2}/`; a
# smoke run trains three tiny policies (one seed) into a scratch folder and never touches
# `results/`.

# %% tags=["parameters"]
SMOKE = False
TRAIN = False                          # retrain instead of loading the shipped policies
REWARDS = ["rhythm", "reward1", "reward2"]
TOTAL_STEPS = 800_000                  # high-level (50 ms) env steps per policy
N_ENVS = 32                            # robots simulated together
SEEDS = [1, 2, 3]                      # training seeds per reward (task, PPO and torch)
MAX_WALL_S = None                      # optional wall-clock cap per policy (s)
N_SYNTHETIC = 60                       # synthetic training tracks
N_STANDINS = None                      # stand-in AIST tracks (None: all 57 not in Table I)
LOW_LEVEL = None                       # low-level policy folder (None: the shipped low_level_sim)

# %%
# Derived sizes: a smoke run trains three tiny policies on a few tracks, into scratch.
if SMOKE:
    TRAIN, TOTAL_STEPS, N_ENVS, N_SYNTHETIC, N_STANDINS, SEEDS = True, 1024, 8, 4, 3, [1]
print(f"SMOKE={SMOKE} TRAIN={TRAIN} rewards={REWARDS} TOTAL_STEPS={TOTAL_STEPS:,} N_ENVS={N_ENVS} SEEDS={SEEDS}")

# %%
import dataclasses
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import REPO_ROOT, modulator_selection, rhythm, rhythm_plots
from mw_lib.runner import output_dir, record_metrics
from mw_lib.tasks import phase_modulation as pm
from mw_lib.train_high_level import HighLevelConfig, train_high_level

OUT = output_dir(SMOKE)
FIG_DIR, TABLE_DIR = OUT / "figures", OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
hl_cfg = HighLevelConfig(total_steps=TOTAL_STEPS, seed=SEEDS[0], n_envs=N_ENVS, max_wall_s=MAX_WALL_S,
                         n_synthetic=N_SYNTHETIC, n_standins=N_STANDINS)
if SMOKE:
    hl_cfg = dataclasses.replace(hl_cfg, n_steps=32, batch_size=128)

# %% [markdown]
# ## The training music
#
# Tempo (as stepping frequency at fold 1) of every training track, against the three held-out
# Table I stand-ins. The synthetic tracks cover the whole trained 1-4 Hz range, the stand-in
# library only 1.3-2.25 Hz; mJB1's 3.03 Hz is reached only through the synthetic tracks.

# %%
tracks = rhythm.training_tracks(N_SYNTHETIC, N_STANDINS)
bank = pm.MusicBank.from_tracks(tracks)
freqs = [60 / np.median(np.diff(b)) / 60 for _, b, _ in tracks]
kind = ["synthetic" if n.startswith("synth") else "stand-in library" for n, _, _ in tracks]
fig, ax = plt.subplots(figsize=(9, 2.9), layout="constrained")
for k, color in (("synthetic", "tab:purple"), ("stand-in library", "tab:gray")):
    ax.hist([f for f, kk in zip(freqs, kind) if kk == k], bins=np.linspace(1, 4, 31), alpha=0.7,
            label=k, color=color)
top = ax.get_ylim()[1]
ax.set_ylim(0, 1.3 * top)  # a band above the bars for the held-out tracks' names
for k, (aist_id, bpm) in enumerate({"mLO1": 89.6, "mJS4": 120.0, "mJB1": 181.8}.items()):
    ax.axvline(bpm / 60, color="k", ls="--", lw=1, label="held-out Table I track" if k == 0 else None)
    ax.text(bpm / 60, 1.15 * top, aist_id, fontsize=8, ha="center", va="center", bbox=dict(fc="white", ec="none", pad=1))
ax.set_xlabel("step frequency $f_m$ (Hz)"); ax.set_ylabel("tracks (count)")
rhythm_plots.legend_outside(ax)
ax.set_title(f"{len(tracks)} training tracks, {len(bank) / 100 / 60:.1f} min of music")
plt.savefig(FIG_DIR / "high_level_training_music.png", dpi=120); plt.show()
assert not any(n.endswith(tuple(rhythm.TABLE1_IDS)) for n, _, _ in tracks)

# %% [markdown]
# ## The configuration
#
# The PPO hyper-parameters and the task's settings, as written into each policy's sidecar.

# %%
pd.concat([pd.DataFrame({"ppo": {k: str(v) for k, v in dataclasses.asdict(hl_cfg).items()}}),
           pd.DataFrame({"task": {k: str(v) for k, v in dataclasses.asdict(pm.ModulationConfig()).items()}})],
          axis=1).fillna("")

# %% [markdown]
# ## Train, or load the shipped policies
#
# Training writes each run into `runs/high_level_<reward>_s<seed>/` (not committed: TensorBoard logs
# with every reward term as `reward/<name>`) and scores it on the validation tracks
# (`modulator_selection.score`, 40 starts of 20 s); then every seed ships into
# `results/checkpoints/high_level_<reward>_s<seed>/` and the chosen one also into
# `results/checkpoints/high_level_<reward>/` (`modulator_selection.ship_selection`), each with its
# policy, observation normalization, sidecar and training log. The sidecar records the low-level
# policy the modulator was trained on, the training tracks, the env steps, wall time and throughput,
# a first evaluation on the Table I stand-ins, and (the chosen one) the scores of every candidate.

# %%
RUN_PATTERN = str((OUT / "runs" if SMOKE else REPO_ROOT / "runs") / "high_level_{reward}_s{seed}")
if TRAIN:
    for reward in REWARDS:
        for seed in SEEDS:
            run_dir = Path(RUN_PATTERN.format(reward=reward, seed=seed))
            train_high_level(dataclasses.replace(hl_cfg, seed=seed), pm.ModulationConfig(reward=reward),
                             run_dir, LOW_LEVEL)
            if SMOKE:
                (run_dir / "progress.csv").write_bytes((run_dir / "tensorboard" / "progress.csv").read_bytes())
            else:
                modulator_selection.score(run_dir)
    if not SMOKE:
        modulator_selection.ship_selection(RUN_PATTERN, REWARDS, SEEDS)
sidecars, progress = {}, {}
for reward in REWARDS:
    policy_dir = Path(RUN_PATTERN.format(reward=reward, seed=SEEDS[0])) if SMOKE else rhythm.HIGH_LEVEL_DIRS[reward]
    sidecars[reward] = json.loads((policy_dir / "policy.json").read_text())
    progress[reward] = pd.read_csv(policy_dir / "progress.csv")
summary = pd.DataFrame({r: {"seed": s["seed"], "env_steps": s["env_steps"], "simulated_h": s["simulated_seconds"] / 3600,
                            "wall_time_min": s["wall_time_s"] / 60, "env_steps_per_s": s["env_steps_per_s"],
                            "low_level": s["low_level"]["folder"], "low_level_shipped": s["low_level"]["shipped"],
                            "git_commit": s["git_commit"][:12]} for r, s in sidecars.items()}).T
summary

# %% [markdown]
# ## Which seed ships
#
# The validation scores of every candidate (from the shipped sidecars): the worst dt_max and
# σ(ω̃) over the 40 validation starts, their means, and how many starts had a beat more than 50 ms
# from a footfall. The spread between seeds trained on the same settings is large: most seeds lock
# from every start, but one may linger near the unstable antiphase point for seconds.

# %%
sel_rows = [{"reward": r, "seed": int(seed), "chosen": int(seed) == s["selection"]["chosen_seed"],
             **{k: v for k, v in cand.items() if k not in ("reward", "seed")}}
            for r, s in sidecars.items() if "selection" in s
            for seed, cand in s["selection"]["candidates"].items()]
selection = pd.DataFrame(sel_rows)
if len(selection):
    print(next(s["selection"]["rule"] for s in sidecars.values() if "selection" in s))
    selection = selection.set_index(["reward", "seed"])
else:
    print("no selection in these sidecars (a smoke run trains one seed)")
selection

# %% [markdown]
# ## Learning curves
#
# Left: each policy's own reward per 50-ms step. Middle: r_Rhythm, which the task logs under every
# reward, so the three runs can be compared on one scale of phase alignment. Right: episode length
# (200 steps = a whole 10-s segment without a fall).

# %%
rhythm_plots.learning_curves(progress)
plt.savefig(FIG_DIR / "high_level_learning_curves.png", dpi=120); plt.show()

# %% [markdown]
# ## First evaluation (from the sidecars)
#
# Right after training, each policy walked 20 s to each Table I stand-in (ground-truth beats, no
# randomization; metrics after a 4-s warm-up). Notebook 07 re-measures these and builds Table I.

# %%
rows = [{"reward": r, **{k: v for k, v in m.items() if k != "window_s"}}
        for r, s in sidecars.items() for m in s.get("final_metrics", [])]
first_eval = pd.DataFrame(rows)
if len(first_eval):
    first_eval = first_eval.set_index(["track", "reward"]).sort_index()
    first_eval.to_csv(TABLE_DIR / "high_level_first_eval.csv")
    (TABLE_DIR / "high_level_first_eval.md").write_text(first_eval.to_markdown(floatfmt=".4f"))
first_eval

# %%
record_metrics("06_train_high_level", {
    r: {"env_steps": s["env_steps"], "wall_time_s": s["wall_time_s"], "env_steps_per_s": s["env_steps_per_s"],
        "final_metrics": s.get("final_metrics", [])} for r, s in sidecars.items()}, SMOKE)

# %% [markdown]
# ## What this shows
#
# Printed from the sidecars loaded above: each reward's training budget, which seed its selection
# chose on the validation tracks (not the Table I stand-ins) and with what score, and the first
# evaluation on the stand-ins.

# %%
for r, s in sidecars.items():
    budget = f"{s['env_steps']:,} env steps ({s['simulated_seconds'] / 3600:.3g} h simulated, {s['wall_time_s'] / 60:.3g} min wall time)"
    if "selection" in s:
        cands = s["selection"]["candidates"]
        c = cands[str(s["selection"]["chosen_seed"])]
        others = ", ".join(f"seed {k}: {1e3 * v['max_dt_max_s']:.1f} ms" for k, v in cands.items()
                           if int(k) != s["selection"]["chosen_seed"])
        print(f"- {r}: seed {s['selection']['chosen_seed']} of {len(cands)} chosen, {budget}; on validation its worst "
              f"dt_max is {1e3 * c['max_dt_max_s']:.1f} ms ({others or 'no other seeds'}), mean omega_std "
              f"{c['mean_omega_std']:.3f} rad/s, {c['starts_over_0.05_s']} starts over 50 ms, {c['falls']} falls.")
    else:
        print(f"- {r}: seed {s['seed']} only, {budget}; no selection in this sidecar.")
if len(first_eval):
    fe = first_eval.reset_index()
    per_reward = fe.groupby("reward")["dt_max_s"].max().reindex([r for r in sidecars if r in set(fe["reward"])])
    print(f"- First evaluation on {fe['track'].nunique()} Table I stand-ins: worst dt_max per reward "
          + ", ".join(f"{r} {1e3 * v:.1f} ms" for r, v in per_reward.items())
          + f"; {int(fe['fell'].sum())} falls in {len(fe)} runs.")
else:
    print("- No first evaluation in these sidecars.")
