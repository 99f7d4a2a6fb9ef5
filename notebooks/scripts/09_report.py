# %% [markdown]
# # 09 · The reproduction report
#
# Does it reproduce? This notebook answers with one generated page, `results/REPORT.md`: for each of
# the paper's figures and tables, the paper's claim beside our numbers, the figure we regenerated,
# and a one-line verdict decided by code from the numbers and the thresholds stated in
# `mw_lib/report/` (claims in `mw_lib/paper.py`, thresholds in `mw_lib/report/thresholds.py`) — plus what we measured beyond the paper. The verdicts: **reproduced** /
# **close** / **not reproduced** where a claim of the paper (a number it gives or a behaviour it
# states) was tested, **not tested** where it was not tested under the setup it is about (Table I
# without the paper arm's results), **illustration** for a diagram or figure with no claim to test
# (Fig. 2, 3, 4). Every verdict names its deciding setup (model or arm, data, seeds). Table I has
# two arms: `paper` (the paper's setup, nothing added), which decides the paper's claims, and `ours`,
# reported beside it as our improvement (`results/tables/table1_arms.csv`, notebook 07).
#
# It first makes the three figures no other notebook makes, the simulation counterparts of the
# paper's hardware figures (`mw_lib/plots/report_figures.py`), from one recorded walk to the stand-ins:
#
# - **Fig. 1**: the robot walking to the mLO1 (89.6 BPM) and mJB1 (181.8 BPM) stand-ins, RF leg lit,
#   two gaits; from the hierarchical controller when the rhythm modulator is shipped
#   (`results/checkpoints/high_level_rhythm/`), otherwise from the low level alone at the tracks'
#   folded step frequencies (the caption says which);
# - **Fig. 9**: key frames with a lamp beside the lit RF leg, lit while a music beat is within
#   ±50 ms of the frame's time, and how often the lamp meets an RF footfall;
# - **Fig. 3**: the controller hierarchy drawn from the rollout's state at one instant: θ on the
#   music ring, the four φ on the oscillator ring, and each block's numbers at that moment;
# - and a short animated GIF of the robot dancing with the beats marked, for the README.
#
# **Inputs.** Every number in the report is read from the files notebooks 01-08 wrote under
# `results/` (tables, metrics, figures) and from this notebook's own metrics; a missing input raises
# an error naming the file (never a stale number). Two inputs are optional by design (see the
# docstring of `mw_lib/report/__init__.py`). `ALLOW_MISSING = True` turns a missing input into a visible
# "not available: <file> missing" section instead (for drafts; off by default).
#
# A smoke run renders a few small frames and writes its figures and the report to a scratch folder
# (`output_dir(SMOKE)`), reading the shipped `results/` files; it never overwrites `results/REPORT.md`.
# The committed page is exactly `build_report(RESULTS_DIR, RESULTS_DIR, RESULTS_DIR / "REPORT.md")`
# (this notebook's last cells, or `python -m mw_lib report --committed` without re-rendering the
# figures); `tests/test_report.py` checks that it matches the committed results.

# %% tags=["parameters"]
SMOKE = False
SECONDS = 12.0               # simulated seconds of the recorded walk
START_S = 6.0                # figures and the lamp statistic start here (after the gait has settled)
FIG1_FRAMES = 4              # frames per track in Fig. 1 (one step cycle)
FIG9_TRACK = "mJS4"          # track of Fig. 9, Fig. 3 and the GIF (120 BPM)
FIG9_BEATS = 2               # beat intervals shown in Fig. 9 ...
FIG9_FRAMES_PER_BEAT = 3     # ... and key frames per interval
GIF_SECONDS = 4.0            # length of the gallery animation (s) ...
GIF_FPS = 12.5               # ... and its frame rate
RENDER_HEIGHT, RENDER_WIDTH = 240, 320
ALLOW_MISSING = False        # True: a missing input becomes a visible 'not available' section
SEED = 0

# %%
# Derived sizes: a smoke run walks 5 s and renders a handful of frames.
if SMOKE:
    SECONDS, START_S, FIG1_FRAMES, FIG9_BEATS, FIG9_FRAMES_PER_BEAT = 5.0, 2.5, 2, 1, 2
    GIF_SECONDS, GIF_FPS, RENDER_HEIGHT, RENDER_WIDTH = 0.8, 5.0, 120, 160
print(f"SMOKE={SMOKE}: {SECONDS} s walk, figures from {START_S} s, {FIG1_FRAMES} Fig. 1 frames per track, "
      f"GIF {GIF_SECONDS} s at {GIF_FPS} fps, {RENDER_WIDTH}x{RENDER_HEIGHT}")

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from mw_lib import RESULTS_DIR
from mw_lib.plots import report_figures as rf
from mw_lib.report import build_report
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)
FIG_DIR = OUT / "figures"
FIG_DIR.mkdir(parents=True, exist_ok=True)
print("inputs from", RESULTS_DIR, "; figures and report to", OUT)

# %% [markdown]
# ## The recorded walk
#
# One robot per stand-in (mLO1, mJB1 for Fig. 1; `FIG9_TRACK` for Fig. 9 and 3), v = 0.8 m/s from a
# stand, ground-truth beats, no randomization, qpos recorded at 100 Hz.

# %%
tracks = tuple(dict.fromkeys((*rf.FIG1_TRACKS, FIG9_TRACK)))
rollout = rf.dance_rollout(tracks, SECONDS, seed=SEED)
print("controller:", rollout.controller)
for t in tracks:
    i = rollout.index(t)
    print(f"{t}: {rollout.tempo_bpm[i]:.1f} BPM, fold {rollout.folds[i]:g}, {rollout.freq_hz[i]:.2f} Hz steps, "
          f"fell {bool(rollout.traces['fell'][i])}")
renderer = rf.FrameRenderer(RENDER_HEIGHT, RENDER_WIDTH)

# %% [markdown]
# ## Fig. 1: two gaits to two tempos
#
# One step cycle per track from the first beat after `START_S`, the RF leg lit (orange in the
# model), the lamp lit within ±50 ms of a beat.

# %%
fig = rf.fig1_two_gaits(rollout, renderer, START_S, FIG1_FRAMES)
fig.savefig(FIG_DIR / "fig1_two_gaits.png", dpi=100)
plt.show()

# %% [markdown]
# ## Fig. 9: the beat lamp beside the RF leg
#
# Key frames over two beat intervals; below them G_RF, the lamp's on-windows and the RF kinematic
# beats. The statistic under it counts, over the whole walk after `START_S`, the beats whose lamp
# window meets an RF footfall.

# %%
fig = rf.fig9_beat_lamp(rollout, renderer, FIG9_TRACK, START_S, FIG9_BEATS, FIG9_FRAMES_PER_BEAT)
fig.savefig(FIG_DIR / "fig9_beat_lamp.png", dpi=100)
plt.show()
lamp = rf.lamp_alignment(rollout, FIG9_TRACK, START_S)
lamp

# %% [markdown]
# ## Fig. 3: the hierarchy at one instant
#
# The instant: the high-level step 0.1 s before the first beat after `START_S`, so the RF leg is
# about to land on it.

# %%
beats = rollout.beats(FIG9_TRACK)
t_snap = float(beats[beats >= START_S][0] - 0.1)
snap = rf.hierarchy_snapshot(rollout, FIG9_TRACK, t_snap)
fig = rf.fig3_hierarchy(snap, renderer.render(snap["qpos"], lamp=rf.lamp_lit(snap["t_s"], beats)))
fig.savefig(FIG_DIR / "fig3_hierarchy.png", dpi=100)
plt.show()

# %% [markdown]
# ## The gallery animation
#
# `GIF_SECONDS` of the walk to `FIG9_TRACK`, the lamp beside the RF leg and a green bar along the
# bottom on every beat.

# %%
gif = rf.beat_gif(rollout, renderer, FIG9_TRACK, FIG_DIR / f"dance_{FIG9_TRACK}.gif", START_S,
                  seconds=GIF_SECONDS, fps=GIF_FPS)
renderer.close()
print(f"{gif['path']}: {gif['frames']} frames, {gif['bytes'] / 1e6:.2f} MB")


# %%
def _plain(x):
    return np.asarray(x).tolist() if isinstance(x, np.ndarray) else x

metrics = {
    "smoke": SMOKE, "seconds": SECONDS, "start_s": START_S,
    "fig1": {"controller": rollout.controller, "tracks": list(rf.FIG1_TRACKS),
             **{k: {t: float(v[rollout.index(t)]) for t in rf.FIG1_TRACKS}
                for k, v in (("tempo_bpm", rollout.tempo_bpm), ("freq_hz", rollout.freq_hz), ("fold", rollout.folds))},
             "fell": {t: bool(rollout.traces["fell"][rollout.index(t)]) for t in rf.FIG1_TRACKS}},
    "fig9": {"track": FIG9_TRACK, "start_s": START_S, "controller": rollout.controller, **lamp},
    "fig3": {k: _plain(snap[k]) for k in ("track", "t_s", "theta", "theta_shift", "phi", "grf", "f_m_hz",
                                          "omega_m", "delta_omega", "omega_tilde", "base_height_m")}
            | {"fell": bool(rollout.traces["fell"][rollout.index(FIG9_TRACK)])},
    "gif": {"path": gif["path"].name, "frames": gif["frames"], "bytes": gif["bytes"]},
}
print(record_metrics("09_report", metrics, SMOKE))

# %% [markdown]
# ## Provenance of every shipped checkpoint
#
# Read from the sidecars, never typed: steps, wall-clock time, steps per second, the commit each
# was trained from and whether that tree was clean (`mw_lib.policies.registry.provenance_table`).
# The README's training times point here.

# %%
from mw_lib.policies.registry import provenance_table

provenance = provenance_table()
(OUT / "tables").mkdir(parents=True, exist_ok=True)
provenance.to_csv(OUT / "tables" / "training_provenance.csv", index=False)
(OUT / "tables" / "training_provenance.md").write_text(
    "Every shipped checkpoint, from its sidecar (notebook 09, mw_lib.policies.registry.provenance_table):\n\n"
    + provenance.to_markdown(index=False) + "\n")
provenance

# %% [markdown]
# ## The report
#
# `build_report` reads every input (raising on a missing one), decides each verdict and writes
# the page; below it is shown as rendered.

# %%
report = build_report(RESULTS_DIR, OUT, OUT / "REPORT.md", allow_missing=ALLOW_MISSING, smoke=SMOKE)
print("wrote", report["path"])
for key, level in report["verdicts"].items():
    print(f"{key:10s} {level}")
if report["missing"]:
    print("NOT AVAILABLE:", report["missing"])

# %%
display(Markdown(report["path"].read_text()))

# %% [markdown]
# ## What this shows
#
# Counted from the verdicts `build_report` decided above (from the files under `results/` and the
# thresholds in `mw_lib/report/thresholds.py`), and from this notebook's recorded walk.

# %%
from collections import Counter

verdict_counts = Counter(report["verdicts"].values())
print(f"- {len(report['verdicts'])} verdicts: "
      + ", ".join(f"{n} {level}" for level, n in verdict_counts.most_common()) + ".")
for level in verdict_counts:
    if level != "reproduced":
        print(f"- {level}: {', '.join(k for k, v in report['verdicts'].items() if v == level)}.")
print(f"- Inputs not available: {len(report['missing'])}.")
print(f"- Recorded walk ({rollout.controller}, {SECONDS:g} s): on {FIG9_TRACK}, {lamp['share_within_window']:.0%} of "
      f"{lamp['beats']} beats after {START_S:g} s had an RF footfall within +-{1e3 * lamp['window_s']:.0f} ms; "
      f"falls: {int(sum(bool(rollout.traces['fell'][rollout.index(t)]) for t in tracks))} of {len(tracks)} tracks.")
