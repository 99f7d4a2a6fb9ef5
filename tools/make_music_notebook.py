"""Writes notebooks/01_music_features.ipynb (unexecuted) with nbformat: .venv/bin/python tools/make_music_notebook.py"""
import os; os.chdir(__import__("mw_lib").REPO_ROOT)
import nbformat as nbf
from jupyter_client.kernelspec import KernelSpecManager
kernels = KernelSpecManager().find_kernel_specs()
kname = "mw_lib" if "mw_lib" in kernels else "python3"
md = nbf.v4.new_markdown_cell
code = nbf.v4.new_code_cell
cells = [
md("""# 01 · Music features and beat tracking

The walker needs four things from the music, at 100 frames per second (DESIGN.md section 4): the
onset-strength **envelope**, the **beats**, the beats **smoothed** by a 1-D convolution (the signal
behind the paper's Reward1) and the **phase** theta, which is 3π/2 exactly at every beat and
linear in between. This notebook

1. draws the paper's Fig. 2 for a 3-s clip at 120 BPM (the mJS4 stand-in),
2. folds the paper's three tempos into stepping frequencies,
3. measures our offline and online (causal) trackers against librosa's default `beat_track` on
   real music with exact ground truth (public-domain dance tunes from the music21 corpus, rendered
   with a General MIDI soundfont) and on the synthesized stand-ins, and writes the table to
   `results/tables/beat_tracking.{csv,md}`,
4. switches each improvement of the offline tracker off in turn (ablation) to show what it buys.

All the logic lives in `mw_lib.music`; the notebook only calls it."""),
code("""# Parameters (papermill overrides these).
SMOKE = False
N_REAL = 24          # real-music excerpts (30 s each) to evaluate
N_STANDINS = 12      # AIST stand-ins (30 s each) besides the paper's three
ABLATIONS = True     # also run the ablations of the offline tracker
SEED = 0             # seed of the Fig. 2 clip choice and of everything random here""", metadata={"tags": ["parameters"]}),
code("""# Sizes derived from the parameters (a smoke run takes about a minute).
if SMOKE:
    N_REAL, N_STANDINS, ABLATIONS = 3, 0, False
print(f"SMOKE={SMOKE}: {N_REAL} real excerpts, {N_STANDINS} + 3 stand-ins, ablations={ABLATIONS}")"""),
code("""import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import REPO_ROOT, RESULTS_DIR
from mw_lib.music import analyze, real_music, standin_track, tempo_to_step_freq
from mw_lib.music.evaluate import (ABLATIONS as ABLATION_TRACKERS, LIBROSA, OURS_OFFLINE, OURS_ONLINE,
                                   evaluate, summary_table, to_markdown, write_table)
from mw_lib.music.standins import PAPER_TEMPOS, aist_ids
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)  # results/ normally; a scratch folder in smoke runs
FIG_DIR = OUT / "figures"
TABLE_DIR = OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
np.random.seed(SEED)
pd.set_option("display.precision", 3)"""),
md("""## Fig. 2: the features of a 3-s clip at 120 BPM

The clip is the mJS4 stand-in (street jazz, 120.0 BPM, swung). Green dash-dotted lines are the
tracked beats, the green curve the smoothed beat train, the blue ramp the phase θ/2π: it reaches
3/4 (θ = 3π/2) on every beat and wraps through 0 between beats."""),
code("""audio, sr, truth = standin_track("mJS4")
feats = analyze(audio, sr)
print(f"tempo {feats.tempo_bpm:.2f} BPM (truth 120.0), {feats.beat_times.size} beats, steady grid: {feats.steady}")
fig, ax = plt.subplots(figsize=(9, 3.2))
feats.plot(ax=ax, start_s=5.0, seconds=3.0)
fig.tight_layout()
fig.savefig(FIG_DIR / "fig2_music_features.png", dpi=150)
plt.show()
feats.to_frame().iloc[500:510]"""),
md("""## Tempo to stepping frequency

One RF footfall per beat, folded by powers of two into the 1-4 Hz the low level was trained on.
All three of the paper's tracks fall inside the range, so none is folded."""),
code("""rows = []
for aist_id, bpm in PAPER_TEMPOS.items():
    freq, fold = tempo_to_step_freq(bpm)
    rows.append({"track": aist_id, "tempo_bpm": bpm, "freq_hz": freq, "fold": fold})
for bpm in (45.0, 300.0):
    freq, fold = tempo_to_step_freq(bpm)
    rows.append({"track": "example", "tempo_bpm": bpm, "freq_hz": freq, "fold": fold})
pd.DataFrame(rows)"""),
md("""## Beat tracking against ground truth

Trackers: **ours offline** (100 fps log-mel flux envelope, autocorrelation comb with a log-normal
dance prior centred at 120 BPM, an explicit choice of the metrical level, librosa's DP at that
tempo, then a constant-tempo grid fitted to the beats when the music is steady), **ours online**
(the causal tracker fed 20-ms blocks: 8-s window, an estimate every 0.25 s, a median over the
last 5) and **librosa default** (`librosa.beat.beat_track` on 22.05 kHz audio). Metrics from
mir_eval after its standard 5-s trim (which is also the online tracker's warm-up); tempo error is
the relative error of the reported tempo; time is seconds of computation per minute of audio on
this machine."""),
code("""tracks = [(i, a, sr, b, "real music") for i, a, sr, b in real_music(N_REAL)]
standins = list(PAPER_TEMPOS) + [i for i in aist_ids() if i not in PAPER_TEMPOS][:: max(1, 60 // max(N_STANDINS, 1))][:N_STANDINS]
for aist_id in standins:
    a, sr, b = standin_track(aist_id)
    tracks.append((aist_id, a, sr, b, "stand-ins"))
tic = time.perf_counter()
rows = evaluate(tracks, trackers=(OURS_OFFLINE, OURS_ONLINE, LIBROSA))
print(f"{len(tracks)} tracks evaluated in {time.perf_counter() - tic:.0f} s")
table = summary_table(rows)
csv, md_path = write_table(table, TABLE_DIR / "beat_tracking")
print("written:", csv, md_path)
table"""),
md("""Per track (real music): where the trackers fail it is mostly the metrical level (a jig's
eighth notes taken for beats, a 2/2 reel tracked at the quarter note) — AMLt, which accepts
double, half and off-beat answers, stays much higher than CMLt."""),
code("""rows[rows["set"] == "real music"].pivot(index="track", columns="tracker", values="f_measure").round(2)"""),
md("""## Ablation: what each improvement buys

Each row switches one part of the offline tracker off: the constant-tempo grid fit, the choice of
the metrical level, or the dance prior."""),
code("""if ABLATIONS:
    ab_rows = evaluate(tracks, trackers=(OURS_OFFLINE, *ABLATION_TRACKERS))
    ab_table = summary_table(ab_rows)
    write_table(ab_table, TABLE_DIR / "beat_tracking_ablation")
    display(ab_table)
else:
    print("ablations skipped (SMOKE)")"""),
code("""# Key metrics, for the smoke test to read back.
key = {f"{r.set}/{r.tracker}/f_measure": round(float(r.f_measure), 4) for r in table.itertuples()}
record_metrics("01_music_features", key, SMOKE)
key"""),
md("""## What this shows

* On the synthesized stand-ins both of our trackers find the tempo within a fraction of a percent
  and nearly every beat; the online tracker matches the offline one after its 5-s warm-up at a
  cost far below a millisecond per 20-ms block.
* On melody-only real music (no drums) beat tracking is genuinely hard: the table above gives the
  measured F-measure, CMLt and AMLt of all three trackers. The remaining errors are metrical-level
  errors (see AMLt) rather than phase drift.
* The training segments of the high-level modulator use the stand-ins' exact beats (or the tracked
  beats of user-supplied AIST++ audio, `MW_AIST_DIR`)."""),
]
nb = nbf.v4.new_notebook(cells=cells)
nb.metadata["kernelspec"] = {"name": kname, "display_name": f"Python ({kname})", "language": "python"}
nb.metadata["language_info"] = {"name": "python"}
nbf.write(nb, "notebooks/01_music_features.ipynb")
print("kernel", kname)
