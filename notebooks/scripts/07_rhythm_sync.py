# %% [markdown]
# # 07 · Rhythm synchronization (paper Table I and Fig. 8)
#
# The hierarchical controller walks the Go1 at 0.8 m/s to music: the music is analysed into beats,
# its tempo folded into a stepping frequency f_m, and the modulator of notebook 06 adjusts
# ω̃ = 2π f_m + δω at 20 Hz so that the RF foot's peak ground force (its *kinematic beat*) falls on
# the beats. Three modulators are compared, trained with r_Rhythm (ours, the paper's), Reward1 and
# Reward2; a fourth row, δω = 0, shows what frequency matching alone gives (the phase is then
# wherever the gait happened to start).
#
# **Protocol.** Each track is walked for `SECONDS` s from a stand, one robot per track, no domain
# randomization, deterministic policies. The controller is given the track's ground-truth beats
# (the stand-ins and the real-music set know them exactly). Metrics (DESIGN.md section 5) use the
# beats from `WARMUP_S` to the end less half a period: Δt = time from each beat to the nearest
# kinematic beat, `dt_max_s` (the paper's Δt_max) and `dt_mean_s` the max and mean |Δt|,
# `beat_f_measure` the mir_eval F-measure at ±70 ms, `omega_std` the standard deviation of ω̃
# (rad/s) sampled at 20 Hz over the same window (the paper's σ(ω̃)).
#
# Tracks: the stand-ins of the paper's three AIST tracks at its tempos (mLO1 89.6, mJS4 120.0,
# mJB1 181.8 BPM; synthesized, 0.3 % tempo drift, swing on the jazz ones), all held out of
# training. Beyond the paper: the real-music set (public-domain dance tunes rendered with a General
# MIDI soundfont, 60-200 BPM), tracks with tempo steps, and extra training seeds when shipped.

# %% tags=["parameters"]
SMOKE = False
SECONDS = 20.0        # simulated seconds per track
WARMUP_S = 4.0        # excluded from the metrics
N_REAL = 24           # real-music excerpts (all 24)
FIG8_START_S = 12.0   # start of the 4-s segments of Fig. 8
SEEDS = (1, 2, 3)     # training seeds whose spread is reported
N_STARTS = 8          # start phases per Table I track in the start-phase section
SEED = 0              # simulation seed

# %%
# Derived sizes: a smoke run walks 9 s per track on two real excerpts, two seeds per reward.
if SMOKE:
    SECONDS, WARMUP_S, N_REAL, FIG8_START_S, SEEDS, N_STARTS = 9.0, 3.0, 2, 4.0, (1, 2), 2
print(f"SMOKE={SMOKE}: {SECONDS} s per track, warm-up {WARMUP_S} s, {N_REAL} real excerpts, "
      f"{N_STARTS} start phases")

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import RESULTS_DIR, rhythm, rhythm_plots
from mw_lib.errors import CheckpointError
from mw_lib.music import real_music
from mw_lib.runner import output_dir, record_metrics
from mw_lib.tasks import phase_modulation as pm
from mw_lib.train_high_level import table1_bank

OUT = output_dir(SMOKE)
FIG_DIR, TABLE_DIR = OUT / "figures", OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
policies = {}
for reward in pm.REWARDS:
    try:
        policies[reward] = rhythm.load_high_level(reward)
    except CheckpointError as err:
        if not SMOKE:
            raise
        print(f"smoke run without a shipped {reward} modulator ({err}); using delta_omega = 0")
        policies[reward] = rhythm.ZeroModulator()
policies["none"] = rhythm.ZeroModulator()
low = rhythm.low_level_for(policies["rhythm"])
print("low level:", getattr(low, "sidecar", {}).get("command", "shipped"))
for r, p in policies.items():
    s = p.sidecar
    if s:
        print(f"{r:8s} {s['env_steps']:,} steps, seed {s['seed']}, trained on {s['low_level']['folder']}")

# %% [markdown]
# ## Table I
#
# Every modulator on the three held-out stand-ins. The paper's values (Δt_max s, σ(ω̃) rad/s) are
# shown beside ours.

# %%
from mw_lib.paper import TABLE1 as PAPER, TABLE1_BPM as BPM  # the paper's values, typed in once

bank1 = table1_bank()
rows, all_traces = [], {}
for reward, policy in policies.items():
    all_traces[reward] = rhythm.walk_to_music(policy, low, bank1, SECONDS, seed=SEED)
    for row in rhythm.evaluate_bank(policy, low, bank1, SECONDS, WARMUP_S, traces=all_traces[reward]):
        paper = PAPER.get((row["track"], reward), (np.nan, np.nan))
        rows.append({"music": f"{row['track']} ({BPM[row['track']]})", "reward": reward,
                     "dt_max_s": row["dt_max_s"], "omega_std": row["omega_std"], "dt_mean_s": row["dt_mean_s"],
                     "beat_f_measure": row["beat_f_measure"], "fell": row["fell"],
                     "paper_dt_max_s": paper[0], "paper_omega_std": paper[1]})
table1 = pd.DataFrame(rows).set_index(["music", "reward"])
table1.to_csv(TABLE_DIR / "table1_rhythm_sync.csv")
(TABLE_DIR / "table1_rhythm_sync.md").write_text(table1.to_markdown(floatfmt=".3f"))
table1

# %% [markdown]
# The paper's layout: Δt_max and σ(ω̃) per track and reward.

# %%
wide = table1[["dt_max_s", "omega_std"]].unstack("reward")
wide = wide.reindex(columns=[(m, r) for r in ["rhythm", "reward1", "reward2", "none"] for m in ["dt_max_s", "omega_std"]])
wide.round(3)

# %%
targets = {"rhythm": {"mLO1": 0.06, "mJS4": 0.01, "mJB1": 0.03}}
ours = table1.xs("rhythm", level="reward")
checks = {f"rhythm dt_max <= paper on {m}": bool(ours.loc[f"{m} ({BPM[m]})", "dt_max_s"] <= t + 1e-9)
          for m, t in targets["rhythm"].items()}
checks["rhythm omega_std <= 0.045 on all three"] = bool((ours["omega_std"] <= 0.045).all())
checks["rhythm dt_max < 0.1 s on all three"] = bool((ours["dt_max_s"] < 0.1).all())
checks["no falls"] = bool(not table1["fell"].any())
pd.Series(checks, name="met")

# %% [markdown]
# ## End to end: the same tracks through the beat tracker (`python -m mw_lib dance`)
#
# Table I gives the controller the stand-ins' true beats. Here each stand-in's audio goes through
# the whole `dance` pipeline instead: offline analysis (tempo, beats), fold, the rhythm modulator,
# and the metrics against the *tracked* beats, as the paper did with its tracker's estimates.

# %%
from mw_lib.music.standins import STANDIN_DIR, standin_track

rows = []
for aist_id in rhythm.TABLE1_IDS:
    standin_track(aist_id)
    res = rhythm.dance(STANDIN_DIR / f"{aist_id}_30s.wav", seconds=SECONDS, reward="rhythm",
                       high_policy=policies["rhythm"], low_policy=low, warmup_s=WARMUP_S, seed=SEED)
    d = res.as_dict()
    truth = standin_track(aist_id)[2]
    rows.append({"music": aist_id, "tempo_bpm_tracked": d["tempo_bpm"], "freq_hz": d["freq_hz"], "fold": d["fold"],
                 "tracked_vs_true_beat_max_s": float(np.max(np.abs(
                     d["music_beats"][:, None] - truth[None, :]).min(axis=1)[d["music_beats"] > WARMUP_S])),
                 **{k: d[k] for k in ("dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std", "fell")}})
end_to_end = pd.DataFrame(rows).set_index("music")
end_to_end.to_csv(TABLE_DIR / "rhythm_end_to_end.csv")
(TABLE_DIR / "rhythm_end_to_end.md").write_text(end_to_end.to_markdown(floatfmt=".3f"))
end_to_end

# %% [markdown]
# ## Fig. 8: beat alignment on mLO1 and mJS4
#
# A 4-s segment with the rhythm-reward modulator: G_RF of the RF leg (grey), the music beats
# (green: thin lines through the trace and ticks in the top row) and the kinematic beats (the
# maximum of each cycle, blue: circles on the peaks and triangles in their own row), so beats that
# coincide stay visible as a green tick above a blue triangle.

# %%
traces = all_traces["rhythm"]
fig, axes = plt.subplots(2, 1, figsize=(10, 5.6), layout="constrained")
for ax, name in zip(axes, ["mLO1", "mJS4"]):
    i = bank1.track_names.index(name)
    rhythm_plots.beat_alignment(traces["grf"][i, :, pm.RF], traces["dt"], traces["step_beats"][i],
                                FIG8_START_S, 4.0, ax=ax, title=f"{name} stand-in ({BPM[name]} BPM), rhythm reward")
plt.savefig(FIG_DIR / "fig8_beat_alignment.png", dpi=120); plt.show()

# %% [markdown]
# ## How each modulator gets there
#
# The RF phase minus the music phase, and ω̃, over the whole walk to mJS4, for every modulator.
# r_Rhythm pulls the phase error to a constant and then holds ω̃ almost still; the sparse rewards
# leave the controller to correct in bursts.

# %%
name = "mJS4"
i = bank1.track_names.index(name)
fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True, layout="constrained")
for reward, tr in all_traces.items():
    t100 = (np.arange(tr["phi_rf_100hz"].shape[1]) + 1) * 0.01
    color = rhythm_plots.REWARD_COLORS[reward]
    rhythm_plots.phase_error(t100, tr["phi_rf_100hz"][i], tr["theta_100hz"][i], ax=axes[0], label=reward, color=color)
    rhythm_plots.omega_trace(tr["high_times"], tr["omega_tilde"][i], ax=axes[1], label=reward, color=color)
axes[1].plot(traces["high_times"], traces["omega_m"][i], "k--", lw=0.8, label=r"$\omega_m$")
for ax in axes:
    ax.axvline(WARMUP_S, color="0.6", ls=":", label="end of warm-up")
    rhythm_plots.legend_outside(ax)
axes[0].set_xlabel("")
axes[0].set_title(f"{name} stand-in: phase error and intrinsic frequency")
plt.savefig(FIG_DIR / "rhythm_phase_error_mJS4.png", dpi=120); plt.show()

# %% [markdown]
# ## Beyond the paper: Table I from every start phase
#
# Table I walks each track once, from the phase error its first beat happens to give the robot, so
# one number per track also measures luck: a modulator must cross zero somewhere on the phase
# circle (push one way on one side of the lock, the other way on the other), and a robot that
# starts near that unstable point may linger there for seconds before it pulls in. Here every
# Table I track is walked again from `N_STARTS` start phases, its beats delayed by k / N_STARTS of
# a step period (`rhythm.start_phase_tracks`, the same construction as the validation tracks of
# notebook 06), and each metric is summarized over the starts: the median, the worst start, and the
# number of starts whose worst beat is more than 50 ms off.

# %%
bank_sp = table1_bank(n_offsets=N_STARTS)
sp_rows, sp_traces = [], {}
for reward in pm.REWARDS:
    sp_traces[reward] = rhythm.walk_to_music(policies[reward], low, bank_sp, SECONDS, seed=SEED)
    for row in rhythm.evaluate_bank(policies[reward], low, bank_sp, SECONDS, WARMUP_S,
                                    traces=sp_traces[reward]):
        track, start = row["track"].rsplit("_o", 1)
        sp_rows.append({"track": track, "reward": reward, "start": int(start),
                        **{k: row[k] for k in ("dt_max_s", "dt_mean_s", "omega_std", "beat_f_measure", "fell")}})
starts = pd.DataFrame(sp_rows)
start_summary = starts.groupby(["track", "reward"], sort=False).agg(
    dt_max_median=("dt_max_s", "median"), dt_max_worst=("dt_max_s", "max"),
    starts_over_50ms=("dt_max_s", lambda x: int((x > 0.05).sum())),
    omega_std_median=("omega_std", "median"), omega_std_worst=("omega_std", "max"),
    beat_f_measure_min=("beat_f_measure", "min"), falls=("fell", "sum"), starts=("start", "count"))
start_summary.to_csv(TABLE_DIR / "table1_start_phases.csv")
(TABLE_DIR / "table1_start_phases.md").write_text(start_summary.to_markdown(floatfmt=".3f"))
start_summary

# %% [markdown]
# The rhythm modulator's phase error from every start phase (uncalibrated: it settles at the
# footfall calibration's offset, not at 0). The dotted line is the end of the warm-up.

# %%
tr = sp_traces["rhythm"]
fig, axes = plt.subplots(1, len(rhythm.TABLE1_IDS), figsize=(13, 3.2), sharey=True, layout="constrained")
t100 = (np.arange(tr["phi_rf_100hz"].shape[1]) + 1) * 0.01
for ax, name in zip(axes, rhythm.TABLE1_IDS):
    for k in range(N_STARTS):
        i = bank_sp.track_names.index(f"{name}_o{k}")
        rhythm_plots.phase_error(t100, tr["phi_rf_100hz"][i], tr["theta_100hz"][i], ax=ax,
                                 color=plt.cm.viridis(k / max(1, N_STARTS - 1)))
    ax.axvline(WARMUP_S, color="0.6", ls=":")
    ax.set_title(f"{name}: $r_{{Rhythm}}$ from {N_STARTS} start phases")
    if ax is not axes[0]:
        ax.set_ylabel("")
fig.colorbar(plt.cm.ScalarMappable(plt.Normalize(0, max(1, N_STARTS - 1)), plt.cm.viridis), ax=axes, pad=0.01,
             label=f"start k: beats delayed k / {N_STARTS} step period")
plt.savefig(FIG_DIR / "rhythm_start_phases.png", dpi=120); plt.show()

# %% [markdown]
# ## Beyond the paper: real music
#
# The real-music set: public-domain dance tunes (reels, jigs, hornpipes, clogs, strathspeys) from
# the music21 corpus rendered with a General MIDI soundfont, 60-200 BPM, beats from the score. None
# of it was used in training.

# %%
real = real_music(N_REAL)
real_tracks = [(rid, beats, min(audio.size / sr, SECONDS + 1)) for rid, audio, sr, beats in real]
bank_real = pm.MusicBank.from_tracks(real_tracks)
rows = []
for reward, policy in policies.items():
    for row in rhythm.evaluate_bank(policy, low, bank_real, SECONDS, WARMUP_S, seed=SEED):
        rows.append({"reward": reward, **{k: row[k] for k in ("track", "fold", "dt_max_s", "dt_mean_s",
                                                               "beat_f_measure", "omega_std", "fell")}})
real_rows = pd.DataFrame(rows)
real_rows["step_hz"] = real_rows["track"].map({n: f for n, f in zip(bank_real.track_names,
    [np.median(bank_real.step_freq_hz[s:s + n]) for s, n in zip(bank_real.track_starts, bank_real.track_frames)])})
real_rows.to_csv(TABLE_DIR / "rhythm_real_music_per_track.csv", index=False)
real_summary = real_rows.groupby("reward").agg(
    tracks=("track", "size"), dt_max_s_median=("dt_max_s", "median"), dt_mean_s_mean=("dt_mean_s", "mean"),
    beat_f_measure_mean=("beat_f_measure", "mean"), omega_std_mean=("omega_std", "mean"),
    share_dt_max_under_0_1=("dt_max_s", lambda x: float(np.mean(x < 0.1))), falls=("fell", "sum"))
real_summary = real_summary.reindex([r for r in ["rhythm", "reward1", "reward2", "none"] if r in real_summary.index])
real_summary.to_csv(TABLE_DIR / "rhythm_real_music.csv")
(TABLE_DIR / "rhythm_real_music.md").write_text(real_summary.to_markdown(floatfmt=".3f"))
real_summary

# %%
fig, ax = plt.subplots(figsize=(9, 3), layout="constrained")
for reward in real_summary.index:
    sub = real_rows[real_rows.reward == reward]
    ax.scatter(sub.step_hz, sub.dt_mean_s, label=reward, color=rhythm_plots.REWARD_COLORS[reward], s=18)
ax.set_xlabel("step frequency $f_m$ (Hz)"); ax.set_ylabel(r"mean $|\Delta t|$ (s)"); ax.set_yscale("log")
ax.set_title(r"real-music set: mean $|\Delta t|$ per excerpt"); rhythm_plots.legend_outside(ax, title="reward")
plt.savefig(FIG_DIR / "rhythm_real_music.png", dpi=120); plt.show()

# %% [markdown]
# ## Beyond the paper: the whole loop on real music, scored against the music's beats
#
# Above, the controller was handed the score's beats. Here the beat tracker is in the loop, as it
# is for a user's file: each excerpt's beats are tracked from its audio (offline: ours, the neural
# TCN + HMM, and the earlier envelope tracker for comparison), the robot walks to the *tracked*
# beats with the shipped r_Rhythm modulator, and its RF kinematic beats are scored against the
# music's *true* beats from 5 s to 20 s (each true beat to its nearest footfall; a robot that steps
# on a wrong beat, a 3:2 tempo or the off-beat, scores its full error here). The real-music set is
# test data: nothing was chosen on it. Goal: dt_max <= 0.06 s on at least 95 % of excerpts.

# %%
truth_seconds = SECONDS if not SMOKE else 9.0
truth_warm = rhythm.TRUTH_WARMUP_S if not SMOKE else 3.0
loop_rows = pd.concat([rhythm.dance_against_truth([(rid, a, sr, b) for rid, a, sr, b in real],
                                                  seconds=truth_seconds, tracker=t, high_policy=policies["rhythm"],
                                                  low_policy=low, truth_warmup_s=truth_warm, seed=SEED)
                       for t in ("ours", "classic")], ignore_index=True)
loop_rows.to_csv(TABLE_DIR / "rhythm_real_music_vs_truth_per_track.csv", index=False)
loop_summary = loop_rows.groupby("tracker").agg(
    excerpts=("track", "size"), dt_max_s_median=("dt_max_s", "median"),
    share_dt_max_le_0_06=("dt_max_s", lambda x: float(np.mean(x <= 0.06))),
    beat_f_measure_mean=("beat_f_measure", "mean"),
    tempo_within_4pct=("tempo_ratio", lambda r: float(np.mean(np.abs(r - 1) < 0.04))),
    own_dt_max_s_median=("own_dt_max_s", "median"), falls=("fell", "sum"),
    no_beat_found=("error", lambda e: int(e.notna().sum())))
loop_summary.to_csv(TABLE_DIR / "rhythm_real_music_vs_truth.csv")
(TABLE_DIR / "rhythm_real_music_vs_truth.md").write_text(
    f"Real-music test set, tracked beats in the loop, scored against the true beats "
    f"({truth_warm:g}-{truth_seconds:g} s), r_Rhythm modulator.\n\n" + loop_summary.to_markdown(floatfmt=".3f"))
loop_summary

# %%
fig, ax = plt.subplots(figsize=(10, 3.4))
order = loop_rows[loop_rows.tracker == "ours"].sort_values("dt_max_s", na_position="last").track.tolist()
x = {t: i for i, t in enumerate(order)}
for tracker, marker, color in (("ours", "o", "tab:blue"), ("classic", "x", "tab:red")):
    sub = loop_rows[loop_rows.tracker == tracker]
    ax.scatter([x[t] for t in sub.track], sub.dt_max_s, marker=marker, color=color, s=28,
               label=f"{tracker} tracker in the loop")
ax.axhline(0.06, color="0.3", ls="--", lw=1, label="goal 0.06 s")
refused = loop_rows[loop_rows.dt_max_s.isna()]
for _, r in refused.iterrows():  # no beat found: written at the foot of the axes
    ax.annotate("no beat found", (x.get(r.track, 0), 0.03), xycoords=("data", "axes fraction"), fontsize=7,
                rotation=90, ha="center", va="bottom", color="tab:blue" if r.tracker == "ours" else "tab:red")
ax.set_yscale("log"); ax.set_xticks(range(len(order)), [t.split("_")[0] for t in order], rotation=90, fontsize=7)
ax.set_xlabel("test excerpt (sorted by ours)"); ax.set_ylabel(r"$\Delta t_{max}$ against the true beats (s)")
ax.set_title("real music, tracker in the loop: worst footfall error per excerpt")
ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
plt.tight_layout(); plt.savefig(FIG_DIR / "rhythm_real_music_vs_truth.png", dpi=120); plt.show()

# %% [markdown]
# ## Beyond the paper: tempo changes
#
# Synthetic tracks whose tempo steps at 10 s (±10-20 %) or drifts by ±3 %. The modulator observes
# the local tempo; after a step the phase has to be pulled in again, so the metrics are taken over
# the whole walk after the warm-up, step included.

# %%
changes = [("100->120 BPM", 100, [(10.0, 120)], 0.0), ("140->115 BPM", 140, [(10.0, 115)], 0.0),
           ("90->108 BPM", 90, [(10.0, 108)], 0.0), ("160->190 BPM", 160, [(10.0, 190)], 0.0),
           ("125 BPM, 3% drift", 125, None, 0.03), ("75 BPM, 3% drift", 75, None, 0.03)]
if SMOKE:
    changes = changes[:2]
seconds_tc = max(SECONDS, 16.0) if not SMOKE else SECONDS
tc_tracks = [(name, rhythm.synthetic_beats(bpm, seconds_tc + 1, seed=77 + k, drift=d, tempo_changes=ch), seconds_tc + 1)
             for k, (name, bpm, ch, d) in enumerate(changes)]
bank_tc = pm.MusicBank.from_tracks(tc_tracks)
rows, tc_traces = [], {}
for reward, policy in policies.items():
    tc_traces[reward] = rhythm.walk_to_music(policy, low, bank_tc, seconds_tc, seed=SEED)
    for row in rhythm.evaluate_bank(policy, low, bank_tc, seconds_tc, WARMUP_S, traces=tc_traces[reward]):
        rows.append({"track": row["track"], "reward": reward, **{k: row[k] for k in (
            "dt_max_s", "dt_mean_s", "beat_f_measure", "omega_std", "fell")}})
tempo_changes = pd.DataFrame(rows).set_index(["track", "reward"])
tempo_changes.to_csv(TABLE_DIR / "rhythm_tempo_changes.csv")
(TABLE_DIR / "rhythm_tempo_changes.md").write_text(tempo_changes.to_markdown(floatfmt=".3f"))
tempo_changes.unstack("reward")[["dt_max_s", "omega_std"]].round(3)

# %%
tr = tc_traces["rhythm"]
fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True, layout="constrained")
i = 0
t100 = (np.arange(tr["phi_rf_100hz"].shape[1]) + 1) * 0.01
rhythm_plots.phase_error(t100, tr["phi_rf_100hz"][i], tr["theta_100hz"][i], ax=axes[0], label="rhythm")
rhythm_plots.omega_trace(tr["high_times"], tr["omega_tilde"][i], tr["omega_m"][i], ax=axes[1], label="rhythm")
axes[0].set_xlabel("")
axes[0].set_title(f"{bank_tc.track_names[i]}: the rhythm modulator through a tempo step")
for ax in axes:
    rhythm_plots.legend_outside(ax)
plt.savefig(FIG_DIR / "rhythm_tempo_step.png", dpi=120); plt.show()

# %% [markdown]
# ## Beyond the paper: a long file whose tempo and meter change (a medley)
#
# A user's file runs for minutes and changes tempo between its sections. Here six test-like
# validation tunes (validation data, never the test set) are laid end to end, 30 s each, and
# danced for the whole file. Since v14b the offline tracker cuts a file over 45 s where its tempo
# changes and chooses each segment's metrical level on its own (`mw_lib.music.sections`,
# `results/tables/beat_sections_changes.md`, chosen on long validation files by `tools/sections.py`).
# Since v14d the dance folds each segment by its own tempo (`bank.fold_by_segments`;
# `results/tables/dance_sections_split.md`, `tools/dance_sections.py --split-medleys`: 0.907 of the
# true beats danced against 0.797 with one fold per file, 0 falls against 4, on 36 medleys of the
# validation split; a first study scored by the footfalls' F, `results/tables/dance_sections.md`,
# had not passed). Below: the tracked tempo over time with the whole-file decode and with the cuts,
# and the footfalls' error against the true beats with one fold for the file and with a fold per
# segment (shipped).

# %%
from mw_lib.evaluation.dance import dance as dance_file
from mw_lib.music.evaluate import score_beats
from mw_lib.music.neural import track_offline
from mw_lib.music.realmusic import dance_validation

n_medley = 6 if not SMOKE else 2
parts = dance_validation(n_medley)
medley_sr = parts[0][2]
medley_audio = np.concatenate([a for _, a, _, _ in parts]).astype(np.float32)
starts = np.cumsum([0.0] + [a.size / medley_sr for _, a, _, _ in parts])
medley_truth = np.concatenate([np.asarray(b) + t0 for (_, _, _, b), t0 in zip(parts, starts)])
whole = track_offline(medley_audio, medley_sr, section_s=None)
cut = track_offline(medley_audio, medley_sr)
medley_f = {"whole-file decode": score_beats(medley_truth, whole.beat_times)["f_measure"],
            "cut at tempo changes (shipped)": score_beats(medley_truth, cut.beat_times)["f_measure"]}
print("tunes:", ", ".join(f"{i} ({t0:.0f} s)" for (i, _, _, _), t0 in zip(parts, starts)))
print("segments (s):", [(round(a, 1), round(b, 1)) for a, b in cut.segments_s])
pd.Series(medley_f, name="beat F-measure").round(3)

# %%
medley_s = medley_audio.size / medley_sr
dances = {name: dance_file(medley_audio, medley_sr, seconds=medley_s, truth_beats=medley_truth,
                           fold_segments=fs, high_policy=policies["rhythm"], low_policy=low, seed=SEED)
          for name, fs in (("one fold for the file", False), ("a fold per segment (shipped)", True))}
pd.DataFrame({name: {"fell": bool(d.traces["fell"][0]), **{k: d.truth_metrics[k] for k in (
    "dt_max_s", "dt_mean_s", "beat_f_measure")}} for name, d in dances.items()}).T

# %%
def local_bpm(beats):
    """(midpoint times, BPM) of consecutive beat intervals."""
    b = np.asarray(beats, float)
    return 0.5 * (b[1:] + b[:-1]), 60.0 / np.diff(b)


def footfall_errors(d, truth):
    """(true beat times, |nearest RF footfall - beat| in s) from 5 s on."""
    kin = np.asarray(d.metrics["kinematic_beats"], float)
    t = truth[truth >= 5.0]
    return t, np.min(np.abs(t[:, None] - kin[None, :]), axis=1) if kin.size else np.full(t.size, np.nan)


fig, axes = plt.subplots(2, 1, figsize=(10, 5.6), sharex=True, layout="constrained")
for name, res, style in (("whole-file decode", whole, dict(color="tab:red", lw=1.0)),
                         ("cut at tempo changes (shipped)", cut, dict(color="tab:blue", lw=1.6))):
    axes[0].plot(*local_bpm(res.beat_times), label=name, **style)
axes[0].plot(*local_bpm(medley_truth), color="0.2", ls=":", lw=1.2, label="true beats")
for name, d, style in (("one fold for the file", dances["one fold for the file"], dict(color="tab:red", marker="x")),
                       ("a fold per segment (shipped)", dances["a fold per segment (shipped)"],
                        dict(color="tab:blue", marker="o", ms=3))):
    t, err = footfall_errors(d, medley_truth)
    axes[1].semilogy(t, np.maximum(err, 1e-3), ls="none", label=name + (" (fell)" if d.traces["fell"][0] else ""),
                     **style)
axes[1].axhline(0.06, color="0.3", ls="--", lw=1, label="goal 0.06 s")
for ax in axes:
    for t0 in starts[1:-1]:
        ax.axvline(t0, color="0.7", lw=0.8)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
axes[0].set_ylabel("beat rate (BPM)")
axes[0].set_title("a medley of test-like validation tunes (grey lines: where a tune starts)")
axes[1].set_ylabel("footfall error at each\ntrue beat (s)")
axes[1].set_xlabel("time in the file (s)")
plt.savefig(FIG_DIR / "rhythm_medley_sections.png", dpi=120); plt.show()

# %% [markdown]
# The two studies behind these choices (validation files only; run by the tools, read here):

# %%
for name in ("beat_sections_changes", "dance_sections", "dance_sections_split"):
    path = RESULTS_DIR / "tables" / f"{name}.csv"
    if path.exists():
        display(pd.read_csv(path))

# %% [markdown]
# ## The paper's ablation as the paper ran it: two arms, three rewards, seeds 1-3
#
# The modulators above carry this project's additions (the δω rate cost, the one-cycle moving
# average of δω, the ±3 rad/s bound, the relative-phase layer, the footfall-phase calibration):
# the `ours` arm. With them Reward1 and Reward2 are smooth too, so Table I above cannot test the
# paper's claim that r_Rhythm gives a far steadier ω̃ (σ(ω̃) 0.7-3.8 rad/s for Reward1/Reward2
# against about 0.04). The `paper` arm trains every reward with the paper's stage 2 and nothing
# added (`mw_lib.train_high_level.arm_configs('paper', ...)`: the 11-element observation into a
# plain 64-64 MLP, δω applied as it comes, bound 2π × 1.5 Hz where the paper gives none, targets at
# φ_RF = 3π/2), seeds 1-3, the same 800 k steps and PPO settings. Both arms walk the Table I
# stand-ins (test data, never used for a choice in the paper arm: it has none to make). The paper's
# ranking claim is judged on the `paper` arm; the `ours` arm is our improvement.

# %%
ARMS = ("ours", "paper")
arm_policies, arm_missing = rhythm.seed_policies(ARMS, pm.REWARDS, SEEDS[:1] if SMOKE else SEEDS)
print(f"{len(arm_policies)} modulators found; missing: {arm_missing or 'none'}")
arm_table = rhythm.evaluate_policies(arm_policies, low, bank1, SECONDS, WARMUP_S, seed=SEED,
                                     key_names=("arm", "reward", "seed"))
arm_summary = rhythm.summarize_over_seeds(arm_table) if len(arm_table) else pd.DataFrame()
arm_table.to_csv(TABLE_DIR / "table1_arms.csv", index=False)
(TABLE_DIR / "table1_arms.md").write_text(
    "Table I stand-ins, both arms, mean and std over seeds (notebook 07):\n\n"
    + arm_summary.to_markdown(floatfmt=".3f") + "\n")
# The per-seed spread of the ours arm in its earlier layout (results/tables/rhythm_seeds.*).
ours_seeds = arm_table[arm_table["arm"] == "ours"].drop(columns=["arm", "fell"])
if len(ours_seeds) and ours_seeds.seed.nunique() > 1:
    seed_summary = ours_seeds.drop(columns="seed").groupby(["track", "reward"]).agg(["mean", "std", "count"])
    seed_summary.to_csv(TABLE_DIR / "rhythm_seeds.csv")
    (TABLE_DIR / "rhythm_seeds.md").write_text(seed_summary.to_markdown(floatfmt=".3f"))
view = arm_summary[["dt_max_s_mean", "dt_max_s_std", "omega_std_mean", "omega_std_std", "falls", "seeds"]]     if len(arm_summary) else arm_summary
view.round(3)

# %% [markdown]
# The paper's layout per arm: σ(ω̃) (rad/s) and Δt_max (s), mean over seeds, with the
# spread over seeds as error bars.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), layout="constrained")
if len(arm_summary):
    tracks = list(rhythm.TABLE1_IDS)
    width = 0.13
    for k, (arm, reward) in enumerate([(a, r) for a in ARMS for r in pm.REWARDS]):
        if (arm, tracks[0], reward) not in arm_summary.index:
            continue
        rows = arm_summary.loc[[(arm, t, reward) for t in tracks]]
        x = np.arange(len(tracks)) + (k - 2.5) * width
        style = dict(color=rhythm_plots.REWARD_COLORS[reward], alpha=1.0 if arm == "paper" else 0.45,
                     hatch=None if arm == "paper" else "//", edgecolor="k", linewidth=0.5)
        for ax, m in zip(axes, ("omega_std", "dt_max_s")):
            ax.bar(x, rows[f"{m}_mean"], width, yerr=rows[f"{m}_std"].fillna(0), capsize=2,
                   label=f"{arm}: {reward}", **style)
    for ax, label in zip(axes, (r"$\sigma(\tilde\omega)$ (rad/s)", r"$\Delta t_{max}$ (s)")):
        ax.set_xticks(np.arange(len(tracks)), [f"{t} ({BPM[t]} BPM)" for t in tracks])
        ax.set_ylabel(label)
        ax.set_yscale("log")
    axes[0].set_title("steadiness of the intrinsic frequency")
    axes[1].set_title("worst beat alignment")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
plt.savefig(FIG_DIR / "table1_arms.png", dpi=120); plt.show()

# %% [markdown]
# Fig. 8 with the paper arm: the rhythm-reward modulator of seed 1 trained as the paper did,
# on the same segments as Fig. 8 above.

# %%
key = ("paper", "rhythm", 1)
if key in arm_policies:
    paper_traces = rhythm.walk_to_music(arm_policies[key], low, bank1, SECONDS, seed=SEED)
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.6), layout="constrained")
    for ax, name in zip(axes, ["mLO1", "mJS4"]):
        i = bank1.track_names.index(name)
        rhythm_plots.beat_alignment(paper_traces["grf"][i, :, pm.RF], paper_traces["dt"],
                                    paper_traces["step_beats"][i], FIG8_START_S, 4.0, ax=ax,
                                    title=f"{name} stand-in ({BPM[name]} BPM), rhythm reward, paper arm, seed 1")
    plt.savefig(FIG_DIR / "fig8_beat_alignment_paper_arm.png", dpi=120); plt.show()
else:
    print("no paper-arm rhythm modulator of seed 1 shipped")

# %% [markdown]
# Both arms from every start phase: the start-phase table of the section above, for every
# seed of both arms, summarized per arm over seeds and starts.

# %%
sp_arm = rhythm.evaluate_policies(arm_policies, low, bank_sp, SECONDS, WARMUP_S, seed=SEED,
                                  key_names=("arm", "reward", "seed"))
sp_arm = rhythm.split_start_column(sp_arm) if len(sp_arm) else sp_arm
start_arms = rhythm.start_phase_summary(sp_arm.drop(columns="seed")) if len(sp_arm) else pd.DataFrame()
start_arms.to_csv(TABLE_DIR / "table1_start_phases_arms.csv")
(TABLE_DIR / "table1_start_phases_arms.md").write_text(
    f"Table I stand-ins from {N_STARTS} start phases, every seed of both arms (notebook 07):\n\n"
    + start_arms.to_markdown(floatfmt=".3f") + "\n")
start_arms


# %%
def _row(df, music, reward):
    r = df.loc[(music, reward)]
    return {k: float(r[k]) for k in ("dt_max_s", "omega_std", "dt_mean_s", "beat_f_measure")} | {"fell": bool(r["fell"])}

record_metrics("07_rhythm_sync", {
    "table1": {f"{m.split()[0]}/{r}": _row(table1, m, r) for m, r in table1.index},
    "checks": checks,
    "real_music": real_summary.reset_index().to_dict(orient="records"),
    "real_music_vs_truth": loop_summary.reset_index().to_dict(orient="records"),
    "start_phases": start_summary.reset_index().to_dict(orient="records"),
    "arms": arm_summary.reset_index().to_dict(orient="records") if len(arm_summary) else [],
    "arms_missing": arm_missing,
    "seconds": SECONDS, "warmup_s": WARMUP_S}, SMOKE)


# %% [markdown]
# ## What this shows

# %%
def _mean(arm, reward, metric):
    sel = arm_table[(arm_table["arm"] == arm) & (arm_table["reward"] == reward)]
    return float(sel[metric].mean()) if len(sel) else float("nan")

lines = [f"- Table I, shipped ours modulators: r_Rhythm Δt_max {table1.xs('rhythm', level='reward')['dt_max_s'].max():.3f} s "
         f"at worst over the three stand-ins, σ(ω̃) at most {table1.xs('rhythm', level='reward')['omega_std'].max():.3f} rad/s; "
         f"falls: {int(table1['fell'].sum())}."]
for arm in ARMS:
    if (arm_table["arm"] == arm).any():
        lines.append(f"- {arm} arm, mean over seeds and tracks: σ(ω̃) " + ", ".join(
            f"{r} {_mean(arm, r, 'omega_std'):.3f}" for r in pm.REWARDS) + " rad/s; Δt_max " + ", ".join(
            f"{r} {_mean(arm, r, 'dt_max_s'):.3f}" for r in pm.REWARDS) + " s; falls "
            f"{int(arm_table[arm_table['arm'] == arm]['fell'].sum())}.")
    else:
        lines.append(f"- {arm} arm: no modulators shipped ({len(arm_missing)} folders missing).")
lines.append(f"- Real music with the tracker in the loop, against the true beats: see the table above "
             f"({len(loop_summary)} rows).")
print("\n".join(lines))
