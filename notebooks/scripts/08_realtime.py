# %% [markdown]
# # 08 · The real-time controller (paper section IV-C)
#
# On the robot the paper runs the hierarchy at the rates it was trained with: the four phase
# oscillators at 1000 Hz, the low-level phase tracker and the GRF estimator at 100 Hz (TorchScript),
# the high-level modulator at 20 Hz, fed by a microphone. Section IV-C names what makes that hard —
# latency (inference, ROS2 transport, microphone capture, feature windows) and noise spikes — and
# three remedies: a balanced music window, **timestamped audio with the phase computed for the
# current time just before each high-level inference**, and **a median filter over the last 5 tempo
# estimates**.
#
# `mw_lib.realtime` builds that controller against the simulator: one loop of 10-ms ticks on a clock
# (the monotonic wall clock, sleeping; or a simulated clock for deterministic experiments), one
# `env.step` per tick (5 physics steps of 2 ms with the oscillators integrated at 1 kHz inside), the
# high level every 5th tick, and the audio played in real time in timestamped 20-ms blocks. An extra
# capture/transport latency can be configured: the tracker then hears the music that much late (its
# blocks carry late stamps), and the compensation adds the known latency back when it asks the
# tracker for the phase (`phase at now + latency`).
#
# This notebook measures:
# 1. each component's compute time against its budget (1 ms / 10 ms / 50 ms) in a wall-clock run,
#    with the real-time factor and the deadline misses;
# 2. Δt_max with and without latency compensation for 0-100 ms of added latency (simulated clock:
#    this measures the algorithm, not the machine);
# 3. what the median filter does on a track with noise bursts;
# 4. what happens when the audio stops (underrun) — walk on at the last tempo, then stand.

# %% tags=["parameters"]
SMOKE = False
TIMING_SECONDS = 30.0        # wall-clock seconds of the timing run
TIMING_TRACK = "mJS4"        # stand-in played for the timing run (120 BPM)
SWEEP_TRACKS = ("mLO1", "mJS4", "mJB1")
SWEEP_LATENCIES_MS = (0, 20, 40, 60, 80, 100)
SWEEP_SECONDS = 24.0         # simulated seconds per latency-sweep run
WARMUP_S = 4.0               # seconds after the robot starts walking left out of the metrics
SWEEP_WARMUP_S = 6.0         # ... in the sweep: the modulator's pull-in from the starting phase is over
BURST_SECONDS = 30.0         # length of the noise-burst experiment
BURST_TIMES_S = (10.0, 16.0, 22.0)  # starts of the white-noise bursts (std 1 of full scale)
BURST_DURATIONS_S = (0.1, 0.3)      # burst lengths compared (the first one drives the figure and the robot)
BURST_WINDOW_S = 4.0         # short tracker window of the median-filter experiment (default 8 s)
SEED = 0

# %%
# Derived sizes: a smoke run times 5 s, sweeps one track at two latencies, bursts over 20 s.
if SMOKE:
    TIMING_SECONDS, SWEEP_TRACKS, SWEEP_LATENCIES_MS, SWEEP_SECONDS = 5.0, ("mJS4",), (0, 100), 10.0
    WARMUP_S, SWEEP_WARMUP_S, BURST_SECONDS, BURST_TIMES_S, BURST_DURATIONS_S = 2.0, 2.0, 20.0, (10.0, 15.0), (0.1,)
print(f"SMOKE={SMOKE}: timing {TIMING_SECONDS} s wall clock; sweep {SWEEP_TRACKS} x "
      f"{SWEEP_LATENCIES_MS} ms, {SWEEP_SECONDS} s each; bursts {BURST_SECONDS} s")

# %%
import subprocess

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import rhythm
from mw_lib.errors import CheckpointError
from mw_lib.music import standin_track
from mw_lib.realtime import experiments as rt_experiments
from mw_lib.realtime import plots as rt_plots
from mw_lib.realtime import run_realtime
from mw_lib.realtime.audio import add_noise_bursts
from mw_lib.realtime.timing import machine_load
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)
FIG_DIR, TABLE_DIR = OUT / "figures", OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
try:
    high = rhythm.load_high_level("rhythm")
    MODULATOR = "rhythm (shipped)"
except CheckpointError as err:
    if not SMOKE:
        raise
    print(f"smoke run without a shipped rhythm modulator ({err}); using delta_omega = 0")
    high, MODULATOR = rhythm.ZeroModulator(), "delta_omega = 0 (no modulator shipped)"
low = rhythm.low_level_for(high)
print("modulator:", MODULATOR)
print("low level:", getattr(low, "sidecar", {}).get("command", "shipped"))

# %% [markdown]
# ## 1. Compute time against the budgets
#
# A wall-clock run: the stand-in track is played in real time by a producer thread in 20-ms blocks,
# and the loop sleeps to the monotonic clock between ticks. Each component's compute time is measured
# per call (`time.perf_counter`); the budget is the period of its rate. The oscillator figure is per
# 1-kHz sub-step (the physics step integrates two). *Real-time factor* = simulated seconds / wall
# seconds (1.0: the loop kept up); a *deadline miss* is a tick that ended after its 10-ms slot (the
# next one then starts at once, so the simulation catches up with the music). The machine's load is
# printed with the table: the numbers are only as good as the machine was quiet.

# %%
audio, sr, beats = standin_track(TIMING_TRACK)
load_before = machine_load()
others = subprocess.run(["pgrep", "-af", "mw_lib.train"], capture_output=True, text=True).stdout.strip()
timing_run = run_realtime(audio, sr, seconds=TIMING_SECONDS, clock="wall", high_policy=high,
                          low_policy=low, reference_beats=beats, warmup_s=WARMUP_S, seed=SEED)
T = timing_run["timing"]
timing_table = rt_experiments.timing_table(T)
timing_table.to_csv(TABLE_DIR / "realtime_timing.csv")
(TABLE_DIR / "realtime_timing.md").write_text(timing_table.to_markdown(floatfmt=".4g"))
print(f"real-time factor {T['real_time_factor']:.4f}, deadline misses {T['deadline_misses']} of "
      f"{T['ticks']} ticks, lag median {1e3 * T['lag_median_s']:.2f} ms, max {1e3 * T['lag_max_s']:.2f} ms")
print(f"machine: {T['machine']} (before the run: {load_before}); other training processes: "
      f"{others or 'none'}")
print(f"low level: {T['low_level_source']}; GRF estimator: {T['grf_estimator']['note']}")
print(f"alignment in this run: dt_max {timing_run['dt_max_s']}, fell {timing_run['fell']}")
timing_table

# %%
fig, ax = plt.subplots(figsize=(8, 3.8))
rt_plots.plot_timing(T, ax, title=f"compute time per call, wall clock ({TIMING_SECONDS:g} s, "
                     f"load {T['machine']['load_average_1_5_15'][0]})")
fig.tight_layout()
fig.savefig(FIG_DIR / "realtime_timing.png", dpi=150)

# %% [markdown]
# The same controller on the simulated clock never sleeps: its real-time factor is how much faster
# than real time the loop could run on this machine (the headroom).

# %%
sim_run = run_realtime(audio, sr, seconds=min(10.0, TIMING_SECONDS), clock="sim", high_policy=high,
                       low_policy=low, reference_beats=beats, warmup_s=WARMUP_S, seed=SEED)
print(f"unthrottled real-time factor {sim_run['timing']['real_time_factor']:.2f}; "
      f"tick p99 {1e3 * sim_run['timing']['tick']['p99_s']:.2f} ms of 10 ms")

# %% [markdown]
# ## 2. Latency compensation
#
# The tracker hears the music `latency` late. Without compensation the high level observes a music
# phase that lags the music by 2π f · latency, and the modulator, which aligns the RF foot with the
# phase it sees, puts the footfalls `latency` late. With compensation it asks for the phase at
# now + latency. Simulated clock, the three Table I stand-ins, true beats as reference; the robot
# starts walking from a stand once the tracker has a tempo (about 3 s + latency), at whatever phase
# the music is in then, and the metrics start `SWEEP_WARMUP_S` later, when the modulator has pulled
# the footfalls onto the beats (a start half a cycle off can take 4-5 s). Left: the mean signed
# error of the phase the high level used (in seconds; negative = behind the music). Right: Δt_max
# of the footfalls. The runs are `mw_lib.realtime.experiments.latency_sweep`.

# %%
sweep = rt_experiments.latency_sweep(high, low, SWEEP_TRACKS, SWEEP_LATENCIES_MS, seconds=SWEEP_SECONDS,
                                     warmup_s=SWEEP_WARMUP_S, seed=SEED)
sweep.to_csv(TABLE_DIR / "realtime_latency.csv", index=False)
(TABLE_DIR / "realtime_latency.md").write_text(sweep.to_markdown(index=False, floatfmt=".4g"))
sweep.pivot_table(index=["track", "latency_ms"], columns="compensate",
                  values=["dt_max_s", "music_phase_error_signed_s"]).round(4)

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
rt_plots.plot_latency_sweep(sweep, axes)
axes[0].set_title("phase the high level used")
axes[1].set_title(f"footfall alignment ({MODULATOR})")
fig.tight_layout()
fig.savefig(FIG_DIR / "realtime_latency.png", dpi=150)

# %% [markdown]
# ## 3. The median filter and noise bursts
#
# Loud white-noise bursts (std 1 of full scale, as loud as the music's peaks) are mixed into a clean
# 120-BPM track. This experiment is about the paper's remedy for the envelope tracker it describes,
# so it runs the **classic** envelope tracker (`tracker="classic"`), whose trailing window this is;
# the rows `tracker = ours` show the shipped neural tracker (no trailing window: the look-back
# decoder, the centred network over the heard past and a forward filter 0.3 s behind) under the
# same bursts. The classic tracker re-estimates the tempo every 0.25 s over a trailing window and keeps the
# median of its last 5 raw estimates (`median_of = 1`: no filter). With the default 8-s window a
# burst rarely moves an estimate (the window outvotes it: the paper's "balancing the window size");
# a shorter 4-s window reacts faster to tempo changes but a burst then knocks single estimates to
# other metrical levels (about 50, 63 or 215 BPM) — which the median removes when they are isolated.
# The tracker alone first (estimates off by more than 4 %, the share of 20-Hz inferences whose phase
# is more than 0.5 rad off the true beats: `mw_lib.realtime.experiments.median_filter_tracker`), then
# the robot walking to the same audio (`median_filter_robot`).

# %%
from mw_lib.music import synthesize_track

clean, sr_b, beats_b = synthesize_track(120.0, BURST_SECONDS, seed=7, style="house")
median_table, follow_runs = rt_experiments.median_filter_tracker(
    clean, sr_b, beats_b, 120.0, BURST_TIMES_S, BURST_DURATIONS_S, short_window_s=BURST_WINDOW_S,
    seconds=BURST_SECONDS, seed=SEED)
noisy = add_noise_bursts(clean, sr_b, BURST_TIMES_S, duration_s=BURST_DURATIONS_S[0], amplitude=1.0, seed=SEED)
median_table = median_table.set_index(["burst_s", "window_s", "median_of"])
median_table.round(3)

# %%
fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
rt_plots.plot_median_filter(follow_runs, BURST_TIMES_S, 120.0, axes)
axes[0].set_title(f"tracker window {BURST_WINDOW_S:g} s, {BURST_DURATIONS_S[0]:g}-s noise bursts at {BURST_TIMES_S} s")
fig.tight_layout()
fig.savefig(FIG_DIR / "realtime_median_filter.png", dpi=150)

# %%
robot_median = rt_experiments.median_filter_robot(noisy, sr_b, beats_b, high, low, seconds=BURST_SECONDS,
                                                  window_s=BURST_WINDOW_S, warmup_s=WARMUP_S,
                                                  seed=SEED).set_index("median_of")
median_table.to_csv(TABLE_DIR / "realtime_median_filter.csv")
(TABLE_DIR / "realtime_median_filter.md").write_text(median_table.to_markdown(floatfmt=".4g"))
robot_median.to_csv(TABLE_DIR / "realtime_median_filter_robot.csv")
(TABLE_DIR / "realtime_median_filter_robot.md").write_text(robot_median.to_markdown(floatfmt=".4g"))
robot_median

# %% [markdown]
# ## 4. When the music stops
#
# The documented behaviour (`mw_lib.realtime.music`): no block for 0.2 s is an *underrun*, blocks
# under RMS 1e-3 for 1 s are *silence*; either way the robot walks on at the last tempo (the phase
# extrapolated from the last estimate made with music) for 2 s, then stands (v_x = 0 switches the
# oscillators to stand mode), and walks again once music is back and re-estimated. Each change is
# logged as a warning and listed in the result's `audio` field. Here the stream stalls at 7 s and
# comes back at 12 s.

# %%
audio, sr, beats = standin_track("mJS4")
stall = run_realtime(audio, sr, seconds=min(16.0, BURST_SECONDS), clock="sim", high_policy=high,
                     low_policy=low, reference_beats=beats, dropouts=[(7.0, 12.0)], return_traces=True)
events = pd.DataFrame(stall["audio"]["events"])
vx = stall["traces"]["vx_cmd"]
fig, ax = plt.subplots(figsize=(9, 2.8), layout="constrained")
ax.plot(np.arange(vx.size) * 0.01, vx, label="$v_x$ command")
ax.axvspan(7.0, 12.0, color="r", alpha=0.15, label="no audio blocks")
top = 1.25 * max(float(np.max(vx)), 0.1)
for e in stall["audio"]["events"]:
    ax.axvline(e["t_s"], color="k", lw=0.8)
    # Event names above the trace (the line reaches at most v_x = 0.8 m/s), left of their line.
    ax.text(e["t_s"] - 0.08, top * 0.98, e["kind"], rotation=90, fontsize=7, va="top", ha="right")
ax.set_ylim(-0.05, top)
ax.set_xlabel("time (s)")
ax.set_ylabel("$v_x$ command (m/s)")
ax.set_title("audio stall: the robot walks on at the last tempo, stands, and walks again", fontsize=9)
ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
fig.savefig(FIG_DIR / "realtime_underrun.png", dpi=150)
events

# %%
worst = sweep[sweep["latency_ms"] == max(SWEEP_LATENCIES_MS)]
metrics = {
    "modulator": MODULATOR,
    "timing_seconds": TIMING_SECONDS,
    "real_time_factor": T["real_time_factor"],
    "deadline_misses": T["deadline_misses"],
    "ticks": T["ticks"],
    "unthrottled_real_time_factor": sim_run["timing"]["real_time_factor"],
    "machine_load_1min": T["machine"]["load_average_1_5_15"][0],
    "p99_s": {name: T[name]["p99_s"] for name, _ in rt_plots.TIMING_COMPONENTS},
    "median_s": {name: T[name]["median_s"] for name, _ in rt_plots.TIMING_COMPONENTS},
    "budget_s": {name: T[name]["budget_s"] for name, _ in rt_plots.TIMING_COMPONENTS},
    "max_latency_ms": max(SWEEP_LATENCIES_MS),
    "phase_error_signed_s_compensated": float(worst[worst.compensate]["music_phase_error_signed_s"].mean()),
    "phase_error_signed_s_uncompensated": float(worst[~worst.compensate]["music_phase_error_signed_s"].mean()),
    "dt_max_s_compensated": float(worst[worst.compensate]["dt_max_s"].mean()),
    "dt_max_s_uncompensated": float(worst[~worst.compensate]["dt_max_s"].mean()),
    "burst_estimates_off_no_median": int(median_table.loc[(BURST_DURATIONS_S[0], BURST_WINDOW_S, 1), "estimates_off_4pct"]),
    "burst_estimates_off_median5": int(median_table.loc[(BURST_DURATIONS_S[0], BURST_WINDOW_S, 5), "estimates_off_4pct"]),
    "burst_phase_off_share": {int(m): float(median_table.loc[(BURST_DURATIONS_S[0], BURST_WINDOW_S, m), "phase_off_0.5rad_share"]) for m in (1, 5)},
    "burst_dt_max_s": {int(m): robot_median.loc[m, "dt_max_s"] for m in robot_median.index},
    "underrun_events": [e["kind"] for e in stall["audio"]["events"]],
}
print(record_metrics("08_realtime", metrics, SMOKE))
metrics

# %% [markdown]
# **Reading the results.** The timing table says whether the hierarchy fits the paper's rates on
# this machine (each p99 under its budget, the real-time factor 1.0, few or no deadline misses) and
# by how much (the unthrottled factor). The latency sweep separates what the compensation fixes
# (the phase the high level sees: its error tracks −latency without compensation and stays near 0
# with it) from what the low level and the modulator then make of it (Δt_max). The burst experiment
# shows what the median filter buys: it removes the isolated tempo jumps a burst causes in a short,
# fast window; it does not protect the phase fit, which a loud burst in the recent part of the window
# still pulls off the beats for a second or two (both rows of the phase column), and with the default
# 8-s window the tracker is robust to these bursts with or without it, at the price of reacting more
# slowly to tempo changes.

# %% [markdown]
# ## What this shows
#
# Printed from the runs above: the wall-clock timing run on this machine (its load printed with
# it), and the simulated-clock experiments (latency sweep, noise bursts, audio stall).

# %%
tick = T["tick"]
ms = lambda x: "n/a" if x is None or not np.isfinite(x) else f"{1e3 * x:.1f} ms"  # noqa: E731
over = [label for label, r in timing_table.iterrows() if r["p99_ms"] > r["budget_ms"]]
print(f"- Wall clock, {TIMING_SECONDS:g} s of {TIMING_TRACK}, modulator {MODULATOR}: real-time factor "
      f"{T['real_time_factor']:.4f}, deadline misses {T['deadline_misses']} of {T['ticks']} ticks "
      f"(1-min load {T['machine']['load_average_1_5_15'][0]}).")
print(f"- Whole tick: p99 {1e3 * tick['p99_s']:.2f} ms, max {1e3 * tick['max_s']:.2f} ms, budget "
      f"{1e3 * tick['budget_s']:g} ms; components with p99 over budget: {', '.join(over) or 'none'}; "
      f"unthrottled (simulated clock) the loop ran {sim_run['timing']['real_time_factor']:.2f} x real time.")
print(f"- Latency {metrics['max_latency_ms']} ms, {', '.join(SWEEP_TRACKS)} (mean over tracks): dt_max "
      f"{ms(metrics['dt_max_s_compensated'])} compensated, {ms(metrics['dt_max_s_uncompensated'])} not; signed "
      f"error of the music phase used {ms(metrics['phase_error_signed_s_compensated'])} vs "
      f"{ms(metrics['phase_error_signed_s_uncompensated'])}.")
print(f"- Noise bursts ({BURST_DURATIONS_S[0]:g} s, classic tracker, {BURST_WINDOW_S:g}-s window): "
      f"{metrics['burst_estimates_off_no_median']} tempo estimates off by more than 4 % without the median, "
      f"{metrics['burst_estimates_off_median5']} with the median of 5; the robot's dt_max "
      f"{ms(metrics['burst_dt_max_s'][1])} vs {ms(metrics['burst_dt_max_s'][5])}.")
print(f"- Audio stall: events {' -> '.join(metrics['underrun_events']) or 'none'}.")
