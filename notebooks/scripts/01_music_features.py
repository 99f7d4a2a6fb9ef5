# %% [markdown]
# # 01 · Music features and beat tracking
#
# The walker needs four things from the music, at 100 frames per second (docs: conventions): the
# onset-strength **envelope**, the **beats**, the beats **smoothed** by a 1-D convolution (the signal
# behind the paper's Reward1) and the **phase** theta, which is 3π/2 exactly at every beat and
# linear in between. A robot that steps perfectly on a wrong beat is still off the music, so the
# beats come from a trained tracker. This notebook
#
# 1. trains (or loads) the **neural beat tracker**: a temporal convolutional network over log-mel
#    frames (centred offline, strictly causal online) decoded by a tempo-and-phase hidden Markov
#    model (Viterbi offline, forward filtering online), on MMA accompaniments with folk melodies
#    rendered through General MIDI soundfonts, and on unaccompanied dance tunes; HMM parameters
#    and the low-confidence threshold are chosen on validation data (other styles, other melodies,
#    another soundfont, and a test-like set of dance tunes from another collection);
# 2. draws the paper's Fig. 2 for a 3-s clip at 120 BPM (the mJS4 stand-in);
# 3. folds the paper's three tempos into stepping frequencies;
# 4. measures every tracker (ours offline, ours online (shipped: the causal-TCN decoder with its
#    metrical level from the offline tracker on the audio heard so far, v19), the causal-TCN decoder
#    alone (shipped before v19) and the
#    look-back decoder that validation F chose and the regression gates rejected, the earlier
#    envelope trackers, librosa's
#    default and, where installed, madmom) on the **test** set, public-domain tunes of the music21
#    corpus (Ryan's Mammoth Collection) rendered with FluidR3_GM, and on the synthesized stand-ins:
#    `results/tables/beat_tracking.{csv,md}`;
# 5. measures how fast the online trackers re-lock after a phase jump and a tempo step, and what a
#    20-ms block costs.
#
# All the logic lives in `mw_lib.music`; the notebook only calls it.

# %% tags=["parameters"]
# Parameters (papermill overrides these).
SMOKE = False
TRAIN = False        # True: retrain the shipped beat models from scratch: the offline network and
                     # the online ensemble's two members, one after another (about 2.5 h)
N_REAL = 24          # test excerpts (30 s each) of the real-music set
N_DANCE_VAL = 48     # test-like validation excerpts (30 s each, O'Neill's dance tunes)
N_MIX_VAL = 60       # meter-mix validation excerpts (30 s each, O'Neill's tunes in the test's meters)
N_SECOND_VAL = 72    # second-source validation excerpts (30 s each, miscFolk tunes: another editor)
N_STANDINS = 12      # AIST stand-ins (30 s each) besides the paper's three
ABLATIONS = True     # also run the ablations of the classic offline tracker
SEED = 0             # seed of everything random here (training seeds are in the configs)

# %%
# Sizes derived from the parameters (a smoke run takes a few minutes: it trains two tiny models
# on a dozen freshly rendered examples into a scratch folder, never over the shipped ones).
if SMOKE:
    N_REAL, N_DANCE_VAL, N_MIX_VAL, N_SECOND_VAL, N_STANDINS, ABLATIONS = 3, 3, 2, 2, 0, False
print(f"SMOKE={SMOKE} TRAIN={TRAIN}: {N_REAL} real excerpts, {N_DANCE_VAL} + {N_MIX_VAL} validation "
      f"dance tunes, {N_STANDINS} + 3 stand-ins, ablations={ABLATIONS}")

# %%
import dataclasses
import json
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mw_lib import REPO_ROOT, RESULTS_DIR
from mw_lib.music import analyze, beatdata, real_music, standin_track, tempo_to_step_freq
from mw_lib.music import evaluate as ev
from mw_lib.music.activation import ActivationModel
from mw_lib.music.neural import CHECKPOINT_DIR, filter_track, viterbi_beats, hmm_config
from mw_lib.music.realmusic import (dance_validation, dance_validation_mix, dance_validation_second_source,
                                   second_source_manifest,
                                   manifest, mix_manifest,
                                    score_texture, validation_manifest)
from mw_lib.music.standins import PAPER_TEMPOS, aist_ids
from mw_lib.music.train_beats import (METER_TABLE, BeatTrainConfig, fit_meter, retrain_shipped,
                                     select_decoder, train, trained_networks)
from mw_lib.runner import output_dir, record_metrics

OUT = output_dir(SMOKE)  # results/ normally; a scratch folder in smoke runs
FIG_DIR = OUT / "figures"
TABLE_DIR = OUT / "tables"
FIG_DIR.mkdir(parents=True, exist_ok=True)
TABLE_DIR.mkdir(parents=True, exist_ok=True)
np.random.seed(SEED)
pd.set_option("display.precision", 3)

# %% [markdown]
# ## The neural beat tracker: training data, training, decoder choice
#
# Training data (`mw_lib.music.beatdata`), examples of 20 s in four segments: 900 training / 120
# validation mixed examples, 300 / 40 solo melodies, 360 / 60 of the meter segment (melodies in
# compound meter, 6/8, 9/8 or 12/8 with the dotted quarter as the beat, and swung simple-meter
# melodies, 70 % solo; added in recipe v3), and 480 training dance tunes (recipe v4: jigs, reels,
# hornpipes, clogs and strathspeys of Aird's Airs, unaccompanied, rendered by the generator of
# the test set with each tune type's tempo range and swing, then augmented). Beside the
# validation split, a **test-like validation set** of 48 dance tunes from O'Neill's Music of
# Ireland (1850), rendered exactly as the test set is (`realmusic.dance_validation`), weighs half
# of every choice (`beatdata.set_balanced_mean`). A mixed example is
# an MMA groove (drums, bass, chords; 81 training styles, 28 validation styles) at a log-uniform
# tempo in 60-200 BPM (a quarter with a tempo step at a bar line), a folk melody from the music21
# corpus over it (training: the Essen collection and Aird's Airs; validation: O'Neill's 1850), stem
# levels drawn at random (drums, accompaniment or melody may be silent), rendered by FluidSynth
# (training: MuseScore General, OPL-3 FM, FluidR3 Mono; validation: FluidR3_GM, which renders the
# test set, and MuseScore General) and augmented with gain, spectral tilt, reverb, noise and mp3
# encoding. Beat labels are exact: they follow from the MIDI tempo map. The test set and the music
# kept for independent evaluation are never read here. The manifests in `data/beat_training/`
# hold every example's recipe; the rendered features are a cache.
#
# With `TRAIN = False` the shipped models are loaded; `TRAIN = True` retrains both with the full
# configuration (the command in each sidecar does the same from a shell); a smoke run trains two
# tiny models into scratch. The recipes were compared on the validation split
# (`results/tables/beat_recipe_selection.md`, `python -m mw_lib.music.train_beats --compare`);
# their history is in `docs/beat_tracking.md`.

# %%
MODELS = {}
reason = beatdata.tools_missing() if (TRAIN or SMOKE) else None
if SMOKE and reason:
    print(f"smoke training skipped: {reason}")
elif SMOKE:  # two tiny models on a few fresh examples, all in scratch (manifests and cache of their own)
    root = OUT / "beat_tracker_smoke"
    smoke_data = {split: beatdata.build_split(split, n, cache_dir=root / "cache",
                                              manifest_path=root / f"{split}.json")
                  for split, n in (("train", 8), ("validation", 4))}
    for variant in ("offline", "online"):
        cfg = BeatTrainConfig(variant=variant, channels=8, n_blocks=6, epochs=2, batch_size=4,
                              seq_frames=800, n_train=8, n_validation=4, eval_every=1)
        folder = root / variant
        model = train(cfg, folder, train_examples=smoke_data["train"], val_examples=smoke_data["validation"],
                      log_dir=OUT / "beat_tracker" / variant)
        select_decoder(model, smoke_data["validation"], variant, folder)
        # The metrical-level chooser, fit on the training split, kept if validation says so.
        fit_meter(folder, variant, smoke_data["train"], smoke_data["validation"], folder / "meter_selection.md")
        MODELS[variant] = folder
elif TRAIN:  # the shipped recipe, from its sidecars' full configs (an ensemble: each member's)
    if reason:
        raise RuntimeError(f"cannot retrain: {reason}")
    for variant in ("offline", "online"):
        MODELS[variant] = retrain_shipped(variant, log_dir=REPO_ROOT / "runs" / "beat_tracker" / variant)
if not SMOKE:
    MODELS = {v: CHECKPOINT_DIR / v for v in ("offline", "online")}
# Each trained network of a shipped folder (an ensemble has several: its members), with the
# decoder chosen for the folder's activation.
sidecars = {(v if len(nets) == 1 else f"{v} ({n})"): (v, s)
            for v, f in MODELS.items() for nets in [trained_networks(f)] for n, s in nets.items()}
hmms = {v: json.loads((f / "hmm.json").read_text()) for v, f in MODELS.items()}
pd.DataFrame({k: {"parameters": s["n_parameters"], "receptive field (s)": (1 + 2 * (2 ** s["tcn"]["n_blocks"])) / 100,
                  "training examples": s["n_train"],
                  "training frames": s["frames_seen"], "wall clock (min)": s["wall_clock_s"] / 60,
                  "frames / s": s["frames_per_s"], "chosen epoch": s["chosen_epoch"],
                  "validation F (its own HMM)": s["validation_f"],
                  "validation F (shipped HMM)": hmms[v]["validation_f"],
                  "HMM": ", ".join(f"{k}={hmms[v]['hmm'][k]}" for k in ("transition_lambda", "obs_lambda", "reset")),
                  "low-confidence threshold": hmms[v]["low_confidence"], "git commit": s["git_commit"][:8]}
              for k, (v, s) in sidecars.items()})

# %% [markdown]
# Learning curves (training loss every epoch, validation F-measure of the HMM-decoded
# activations every few epochs; the kept epoch is the one with the best validation F).

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
for v, (_, s) in sidecars.items():
    h = pd.DataFrame(s["history"])
    axes[0].plot(h["epoch"], h["train_loss"], label=v)
    if "validation_f" in h:
        hv = h.dropna(subset=["validation_f"])
        axes[1].plot(hv["epoch"], hv["validation_f"], marker="o", label=v)
axes[0].set_xlabel("epoch"); axes[0].set_ylabel("training loss (BCE, beat + 0.5 downbeat)")
axes[1].set_xlabel("epoch"); axes[1].set_ylabel("validation F-measure")
for ax in axes:
    ax.legend(loc="best", fontsize=8); ax.grid(alpha=0.3)
fig.suptitle("beat TCN training")
fig.tight_layout()
fig.savefig(FIG_DIR / "beat_tracker_training.png", dpi=130)
plt.show()
grid = pd.concat([pd.DataFrame(h["grid"]).assign(variant=v) for v, h in hmms.items()])
grid.to_csv(TABLE_DIR / "beat_hmm_selection.csv", index=False)
(TABLE_DIR / "beat_hmm_selection.md").write_text(
    "HMM parameters on the validation split (mean F-measure); the best row of each variant ships.\n\n"
    + grid.to_markdown(index=False, floatfmt=".4f"))
grid.sort_values(["variant", "validation_f"], ascending=[True, False]).groupby("variant").head(3)

# %% [markdown]
# The recipes compared on validation (each with the decoder chosen for it there): the mean of
# the two validation sets (`validation_f`), the split (`validation_f_split`, and by segment: mixed,
# solo melodies, the meter segment) and the test-like dance tunes (`validation_f_dance`).

# %%
# v2 against v3 on the validation split alone (the choice of the third recipe), then v3 against
# v4 and v4 against v5 on both validation sets (the choice of the shipped recipe).
recipe_tables = {name: REPO_ROOT / "results" / "tables" / f"{name}.csv"
                 for name in ("beat_recipe_selection", "beat_recipe_selection_v4",
                              "beat_recipe_selection_v5")}
for name, path in recipe_tables.items():
    if path.exists():
        print(name)
        display(pd.read_csv(path))

# %% [markdown]
# ## The metrical level
#
# Held within 4 % of the true tempo, the HMM places the beats of almost every test-like
# validation tune right; left free, it took about two in five at a wrong **level**: jigs at 3:2
# (two eighth notes taken for a beat), hornpipes at twice the tempo (the half-beat draws almost
# the activation of the beat, and every beat-region frame with an activation above
# 1 / obs_lambda raises the HMM's likelihood, so the faster level wins). Which level a score
# calls the beat is a notational convention (a reel in 2/2 counts half notes), so it is learned:
# `mw_lib.music.meter` weighs the related levels (x1/3 ... x3 of the HMM's tempo, each decoded by
# the HMM held near it offline; online, a constant-tempo grid on the last 8 s, checked every
# second, the filter moved and held on the level picked twice in a row) with a linear score fit
# by conditional logistic regression on the **training split**; its L2 strength, and whether it
# is used at all, are chosen on **the validation sets** (`python -m mw_lib train-beats --variant
# V --fit-meter --out FOLDER`). The row `none (HMM alone)` is the decoder without it.
#
# The offline chooser that ships is **v9**: the same conditional logit with a 16-unit tanh layer,
# over those features and the bar-grouping features of `mw_lib.music.meter_bar`, chosen among 18
# choosers by the mean F of the four validation sets under a rule declared before any was fit
# (`python tools/meter_features.py`; docs/beat_tracking.md, v9). Its selection table follows the
# linear fit's; v8's linear chooser is kept in `results/checkpoints/beat_tracker_v8_chooser/`.

# %%
meter_csv = (MODELS["offline"] / "meter_selection.csv") if SMOKE else METER_TABLE.with_suffix(".csv")
if meter_csv.exists():
    display(pd.read_csv(meter_csv).drop(columns=["n_validation"], errors="ignore"))
V9_TABLE = RESULTS_DIR / "tables" / "beat_meter_features.csv"
if not SMOKE and V9_TABLE.exists():  # the v9 chooser's selection (validation only)
    display(pd.read_csv(V9_TABLE)[["features", "model", "l2", "validation_f_4sets", "f_dance_jigs",
                                   "role", "chosen"]])
for v, f in MODELS.items():
    rec = json.loads((f / "meter.json").read_text()) if (f / "meter.json").exists() else None
    print(f"{v}: " + (f"chooser {rec.get('model', 'linear')} over {rec.get('feature_set', 'shipped')} "
                      f"features, l2 {rec['l2']:g}, ships (validation F {rec['validation_f']:.3f} against "
                      f"{rec['validation_f_without']:.3f} without; fit at {rec['git_commit'][:8]}, "
                      f"{rec['wall_clock_s'] / 60:.1f} min)" if rec else "no chooser (validation kept the HMM alone)"))

# %% [markdown]
# What the network hears: the beat activation of a validation example (offline and online
# models), the beats each decoder placed, and the true beats.

# %%
val_examples = beatdata.build_split("validation", 4 if SMOKE else 120, progress=False,
                                   **({"cache_dir": OUT / "beat_tracker_smoke" / "cache",
                                       "manifest_path": OUT / "beat_tracker_smoke" / "validation.json"} if SMOKE else {}))
ex = val_examples[min(3, len(val_examples) - 1)]
t = np.arange(ex["mel"].shape[0]) / 100
fig, axes = plt.subplots(2, 1, figsize=(10, 4.2), sharex=True)
for ax, v in zip(axes, ("offline", "online")):
    m = ActivationModel.load(MODELS[v])
    act = m.activations(ex["mel"].astype(np.float32))[:, 0]
    cfg = hmm_config(v, MODELS[v])
    beats = viterbi_beats(act, cfg) if v == "offline" else filter_track(act, cfg)["beats"]
    ax.plot(t, act, color="0.35", lw=0.9, label="beat activation")
    ax.vlines(ex["beats"], 1.02, 1.12, color="tab:green", lw=1.5, label="true beats")
    ax.vlines(beats, -0.12, -0.02, color="tab:orange", lw=1.5, label=f"{v} decoded beats")
    ax.set_ylim(-0.15, 1.15); ax.set_ylabel(f"{v}\nprobability")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
axes[0].set_xlim(4, 12)
axes[-1].set_xlabel("time (s)")
r = ex["recipe"]
fig.suptitle(f"validation example {r['id']}: {r['groove']} at {r['tempo_bpm']:.0f} BPM")
fig.tight_layout()
fig.savefig(FIG_DIR / "beat_activation.png", dpi=130)
plt.show()

# %% [markdown]
# ## The online decoder
#
# The causal TCN with the forward filter on the frame just heard was the first online tracker.
# Held near the true tempo, the filter on the causal activation reaches F 0.75 on the test-like
# dance tunes, on the centred activation 0.86: a note's onset tells a beat from a passing note
# only once the next few hundred ms are heard. The robot needs the beat *phase*, not the
# activation of the newest frame, so the **look-back decoder** (`mw_lib.music.lookback`) runs the
# centred TCN over the last 10 s heard every 0.1 s, feeds the filter each frame once it has a
# fixed delay of heard future, and predicts the beats ahead from the filter's state: everything
# at time t comes from audio heard up to t, and each beat is committed before its time. The
# decoders were compared on validation only (`python tools/online_lookback.py`, about 6 min);
# the best row ships (`python tools/ship_online_decoder.py`: it re-chooses this decoder's beat
# offset and low-confidence threshold on validation and writes `decoder.json` beside the online
# model; `neural.online_tracker` reads it).
#
# **The regression gates.** The issue also asks for no regression on tempo changes and the
# real-time budget, which validation F does not see. `python tools/online_decoder_gates.py
# --ship` measures both decoders on validation perturbations of its own (8 synthesized tracks,
# half a beat cut out, or a tempo step, at 15 s): median re-lock time, the share of true beats
# hit from 5 s after the change on, and the p99 cost of a 20-ms block; a decoder passes when it
# re-locks within 1 s of the causal tracker, holds the lock within 0.05 of it, and its p99 stays
# under half the block. The look-back decoder re-locks about as fast but then loses the lock
# more often (it hits 0.90 of the true beats after a phase jump and 0.91 after a tempo step,
# the causal tracker 1.00 and 0.97), and its TCN pass over 10 s every fifth block takes its p99
# to about 10-11 ms; it failed, so the
# shipped online tracker is the causal TCN again, and the look-back decoder stays available as
# `--tracker ours-lookback` and in the tables below. This gate was added after the look-back
# decoder had been evaluated once on the test set (it scored below the causal tracker there), so
# the switch is not blind to the test result: both test numbers are reported.
#
# **The heard level (v19, shipped).** Held at the true tempo, the filter on the causal activation
# reaches validation F 0.83 against the causal tracker's 0.75: most of the online loss is the
# metrical level, which the online level check (a chooser over 8-s grids of the causal
# activation) rarely corrects. So every 4 s from 6 s on, the offline tracker (centred ensemble,
# Viterbi, its level chooser) decodes the last 24 s heard, in a worker thread beside the audio;
# its decision applies 2.5 s after that audio ends and only corrects the level: when the offline
# tempo is r times the filter's for a level ratio r != 1 (within 8 %), the filter's belief moves
# onto the offline beat grid; the level is then held and re-centred by the level check, whose own
# moves are off (`mw_lib.music.heard_level`). One configuration, declared with its rule before the
# study ran (`python tools/heard_level_study.py`, about 45 min: four-set validation F at least
# 0.01 higher and the re-lock gates in the same emulation; then the gates in the stream and the
# real-time loop's whole-tick gate); it won on every validation set and
# `python tools/ship_heard_level.py` wrote the record from those tables. The causal tracker alone
# stays available as `--tracker ours-causal` and in the tables below. With `TRAIN = True` the tools
# are re-run on the new models, in that order, and v19 ships again only if it wins again.

# %%
if TRAIN and not SMOKE:  # the comparison, the look-back record, the gates, then v19, on the new models
    import subprocess
    import sys
    tools = [["online_lookback.py"], ["ship_online_decoder.py"], ["online_decoder_gates.py", "--ship"],
             ["heard_level_study.py"],
             ["online_decoder_gates.py", "--heard", "--out", "results/tables/beat_online_gates_heard"],
             ["ship_heard_level.py", "--candidate-folder", "scratch/v19_candidate/online"],
             ["realtime_tracker_cost.py", "v7=results/checkpoints/beat_tracker/online",
              "v19=scratch/v19_candidate/online", "--modes", "spread", "--repeats", "2",
              "--table", "results/tables/realtime_tracker_cost_heard"],
             ["ship_heard_level.py"]]
    for tool, *tool_args in tools:
        done = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / tool), *tool_args], cwd=REPO_ROOT)
        if done.returncode != 0 and tool == "ship_heard_level.py" and not tool_args:
            print("v19 did not ship on the new models (see the message above): the causal tracker stays")
        elif done.returncode != 0:
            raise RuntimeError(f"tools/{tool} failed")
diag = pd.read_csv(RESULTS_DIR / "tables" / "beat_online_diagnosis.csv")
display(diag.round(4))
display(pd.read_csv(RESULTS_DIR / "tables" / "beat_online_gates.csv").round(3))
display(pd.read_csv(RESULTS_DIR / "tables" / "beat_heard_level.csv").round(4))
display(pd.read_csv(RESULTS_DIR / "tables" / "beat_online_gates_heard.csv").round(3))
dec = json.loads((CHECKPOINT_DIR / "online" / "decoder.json").read_text())
lb = dec if dec["decoder"] == "lookback" else dec["rejected_lookback"]
gates = dec.get("gates") or dec["replaced"]["gates"]  # the look-back / causal gates (v19's record keeps them)
print(f"look-back decoder {lb['lookback']}: validation F {lb['validation_f']:.4f} "
      f"({', '.join(f'{k} {v:.3f}' for k, v in lb['validation_f_sets'].items())}), beat offset "
      f"{lb['beat_offset_s']} s, low confidence < {lb['low_confidence']:.3f}")
print(f"look-back against causal gates passed: {gates['passes']}; rule: {gates['rule']}")
print(f"shipped online decoder: {dec['decoder']} (validation F {dec['validation_f']:.4f}"
      + (f" on four sets; heard level {dec['heard_level']}; chosen by {dec['chosen_by']}" if dec["decoder"] == "heard"
         else "") + ")")

# %% [markdown]
# ## Beat tracking on the test-like validation set
#
# The 48 O'Neill's dance tunes (16 jigs, 16 reels, 16 hornpipes at the test set's tempo ranges,
# one GM instrument each, FluidR3_GM or MuseScore General) chose the recipe and the decoder
# together with the validation split; every tracker is measured here on them, by tune type. The
# trackers are those of the test below.

# %%
val_tracks = [(i, a, sr, b, "dance validation") for i, a, sr, b in dance_validation(N_DANCE_VAL)]
val_trackers = [ev.OURS_OFFLINE, ev.OURS_ONLINE, ev.OURS_CAUSAL, ev.OURS_LOOKBACK, ev.LIBROSA]
if ev.madmom_available() is None:
    val_trackers += [ev.MADMOM_OFFLINE, ev.MADMOM_ONLINE]
val_rows = ev.evaluate(val_tracks, trackers=val_trackers)
types = {e["id"]: e["type"] for e in validation_manifest()}
val_rows["tune type"] = val_rows["track"].map(types)
val_table = ev.summary_table(val_rows)
ev.write_table(val_table, TABLE_DIR / "beat_tracking_validation")
val_rows.to_csv(TABLE_DIR / "beat_tracking_validation_per_track.csv", index=False)
display(val_table)
val_rows.pivot_table(index="tune type", columns="tracker", values="f_measure", sort=False).round(3)

# %% [markdown]
# ## The meter-mix validation set: the test's meters, and its dotted clogs
#
# The test set's reels are mostly in 2/4 and it has 2/2 clogs and 4/4 strathspeys; the test-like
# set above (O'Neill's jigs, 2/2 reels and hornpipes) has none of them. The **meter-mix** set
# (`realmusic.MIX_TYPES`, built by `realmusic.build_mix_manifest`, data/beat_training/dance_validation_mix.json)
# renders 60 other O'Neill's tunes as the test set's types in its meters: 12 2/4 tunes at the
# reels' tempos, 12 2/4 hornpipes, 12 4/4 tunes at the strathspeys' tempos (O'Neill's has no
# strathspeys: these are its unlabelled common-time tunes) and 24 2/2 tunes at the clogs' tempos
# and swing, 12 of them played dotted (`realmusic.dot_eighth_pairs`), because the test's 2/2 clogs and
# hornpipes are mostly written in dotted rhythm (the score texture below). It was built after the
# test results, from the two manifests' metadata and the scores; no choice has been made on it yet
# (the shipped models' choices predate it), so here it measures how well validation predicts the
# test. Trackers: ours offline and online, and librosa's default (the look-back decoder and
# madmom, 5 and 16 s per minute of audio, are left to the two sets above).

# %%
mix_tracks = [(i, a, sr, b, "meter-mix validation") for i, a, sr, b in dance_validation_mix(N_MIX_VAL)]
mix_rows = ev.evaluate(mix_tracks, trackers=[ev.OURS_OFFLINE, ev.OURS_ONLINE, ev.OURS_CAUSAL, ev.LIBROSA])
groups = {e["id"]: f"{e['type']} {e['meter']}" + (" dotted" if e.get("dotted") else "")
          for e in mix_manifest()}
mix_rows["tune group"] = mix_rows["track"].map(groups)
mix_table = ev.summary_table(mix_rows)
ev.write_table(mix_table, TABLE_DIR / "beat_tracking_validation_mix")
mix_rows.to_csv(TABLE_DIR / "beat_tracking_validation_mix_per_track.csv", index=False)
display(mix_table)
mix_rows.pivot_table(index="tune group", columns="tracker", values="f_measure", sort=False).round(3)

# %% [markdown]
# ## The second-source validation set: another editor's tunes
#
# Every set above is O'Neill's, and the test-like set's direction failed to carry to the test
# offline twice (v6 and v8). The **second-source** set (`realmusic.SECOND_SOURCE_FILES`, built by
# `realmusic.build_second_source_manifest`, data/beat_training/dance_validation_second_source.json)
# renders 72 tunes of the music21 corpus's miscFolk (The Northumbrian Minstrelsy and American fife
# tunes), 24 per meter group, each as a dance type its meter allows, by the test set's generator
# through the validation soundfonts. Its role, declared before any tracker was scored on it: the
# shipped folders are not re-chosen from it, and the next recipe weighs it as a fourth set. Same
# trackers as the meter-mix set.

# %%
second_tracks = [(i, a, sr, b, "second-source validation")
                 for i, a, sr, b in dance_validation_second_source(N_SECOND_VAL)]
second_rows = ev.evaluate(second_tracks, trackers=[ev.OURS_OFFLINE, ev.OURS_ONLINE, ev.OURS_CAUSAL, ev.LIBROSA])
second_rows["tune group"] = second_rows["track"].map(
    {e["id"]: f"{e['type']} {e['meter']}" for e in second_source_manifest()})
second_table = ev.summary_table(second_rows)
ev.write_table(second_table, TABLE_DIR / "beat_tracking_validation_second_source")
second_rows.to_csv(TABLE_DIR / "beat_tracking_validation_second_source_per_track.csv", index=False)
display(second_table)
second_rows.pivot_table(index="tune group", columns="tracker", values="f_measure", sort=False).round(3)

# %% [markdown]
# **The score texture of the three sets** (from the scores alone: no audio, no tracker): where
# note onsets fall within the quarter note, by set, tune type and meter. `dotted` is the share of
# onsets on the last sixteenth of a quarter minus those on its second (a dotted eighth and a
# sixteenth put the short note there); `dotted tunes` counts the tunes above
# `realmusic.DOTTED_TUNE`. The test rows describe its data and chose nothing.

# %%
texture = pd.concat([score_texture(manifest()[:N_REAL], "real music (test)"),
                     score_texture(validation_manifest()[:N_DANCE_VAL], "dance validation"),
                     score_texture(mix_manifest()[:N_MIX_VAL], "meter-mix validation")])
texture_table = texture.groupby(["set", "type", "meter"], sort=False).agg(
    tunes=("id", "size"), notes_per_beat=("notes_per_beat", "mean"), on_quarter=("on_quarter", "mean"),
    eighth_offbeat=("eighth_offbeat", "mean"), triplet=("triplet", "mean"),
    sixteenth_025=("sixteenth_025", "mean"), sixteenth_075=("sixteenth_075", "mean"),
    dotted=("dotted", "mean"), dotted_tunes=("dotted_tune", "sum")).reset_index()
ev.write_table(texture_table, TABLE_DIR / "beat_score_texture")
texture_table.round(3)

# %% [markdown]
# ## Fig. 2: the features of a 3-s clip at 120 BPM
#
# The clip is the mJS4 stand-in (street jazz, 120.0 BPM, swung). Green dash-dotted lines are the
# tracked beats (ours, offline), the green curve the smoothed beat train, the blue ramp the phase
# θ/2π: it reaches 3/4 (θ = 3π/2) on every beat and wraps through 0 between beats.

# %%
audio, sr, truth = standin_track("mJS4")
feats = analyze(audio, sr)
print(f"tempo {feats.tempo_bpm:.2f} BPM (truth 120.0), {feats.beat_times.size} beats, "
      f"confidence {feats.meta['confidence']:.2f}, steady: {feats.steady}")
fig, ax = plt.subplots(figsize=(9, 3.2))
feats.plot(ax=ax, start_s=5.0, seconds=3.0)
fig.tight_layout()
fig.savefig(FIG_DIR / "fig2_music_features.png", dpi=150)
plt.show()
feats.to_frame().iloc[500:510]

# %% [markdown]
# ## Tempo to stepping frequency
#
# One RF footfall per beat, folded by powers of two into the 1-4 Hz the low level was trained on.
# All three of the paper's tracks fall inside the range, so none is folded.

# %%
rows = []
for aist_id, bpm in PAPER_TEMPOS.items():
    freq, fold = tempo_to_step_freq(bpm)
    rows.append({"track": aist_id, "tempo_bpm": bpm, "freq_hz": freq, "fold": fold})
for bpm in (45.0, 300.0):
    freq, fold = tempo_to_step_freq(bpm)
    rows.append({"track": "example", "tempo_bpm": bpm, "freq_hz": freq, "fold": fold})
pd.DataFrame(rows)

# %% [markdown]
# ## Beat tracking on the test set
#
# Trackers: **ours offline** (centred TCN + Viterbi), **ours online** (the shipped online
# tracker, fed 20-ms blocks as the robot hears them: the causal TCN with the forward filter on the
# frame just heard, its level from the offline tracker on the audio heard so far, v19), **ours
# online, causal TCN** (the same without v19: the online level check alone; shipped before v19,
# whose test numbers it repeats), **ours online, look-back** (the centred TCN over
# the last 10 s heard every 0.1 s and the forward filter 0.3 s behind the audio, its beats
# predicted ahead; the best online decoder on validation F, rejected by the regression gates
# above), **classic offline / online** (the earlier
# envelope trackers: autocorrelation comb with a dance prior, metrical-level choice, DP and grid
# fit; the causal one re-estimates every 0.25 s over an 8-s window), **librosa default**
# (`librosa.beat.beat_track`) and, when `MW_MADMOM_PYTHON` names a Python with madmom, **madmom**
# (RNNBeatProcessor + DBNBeatTrackingProcessor, offline and online; madmom's code is BSD, its
# models CC BY-NC-SA 4.0: an optional comparison, never a dependency). The real-music set is test
# data: it is evaluated here once per shipped model and chose nothing. Metrics from mir_eval after
# its standard 5-s trim; time is seconds of computation per minute of audio on this machine.

# %%
tracks = [(i, a, sr, b, "real music (test)") for i, a, sr, b in real_music(N_REAL)]
standins = list(PAPER_TEMPOS) + [i for i in aist_ids() if i not in PAPER_TEMPOS][:: max(1, 60 // max(N_STANDINS, 1))][:N_STANDINS]
for aist_id in standins:
    a, sr, b = standin_track(aist_id)
    tracks.append((aist_id, a, sr, b, "stand-ins"))
trackers = [ev.OURS_OFFLINE, ev.OURS_ONLINE, ev.OURS_CAUSAL, ev.OURS_LOOKBACK, ev.CLASSIC_OFFLINE, ev.CLASSIC_ONLINE,
            ev.LIBROSA]
if ev.madmom_available() is None:
    trackers += [ev.MADMOM_OFFLINE, ev.MADMOM_ONLINE]
else:
    print("madmom not compared:", ev.madmom_available())
tic = time.perf_counter()
rows = ev.evaluate(tracks, trackers=trackers)
print(f"{len(tracks)} tracks x {len(trackers)} trackers in {time.perf_counter() - tic:.0f} s")
table = ev.summary_table(rows)
csv, md_path = ev.write_table(table, TABLE_DIR / "beat_tracking")
rows.to_csv(TABLE_DIR / "beat_tracking_per_track.csv", index=False)
print("written:", csv, md_path)
table

# %% [markdown]
# Per excerpt of the test set: F-measure of each tracker (where one fails it is mostly the
# metrical level: a jig's eighth notes taken for beats, or the off-beat).

# %%
per_track = rows[rows["set"] == "real music (test)"].pivot(index="track", columns="tracker", values="f_measure")
fig, ax = plt.subplots(figsize=(10, 3.6))
x = np.arange(len(per_track))
w = 0.8 / len(per_track.columns)
for k, name in enumerate(per_track.columns):
    ax.bar(x + k * w, per_track[name], w, label=name)
ax.set_xticks(x + 0.4 - w / 2, [t.split("_")[0] for t in per_track.index], rotation=90, fontsize=7)
ax.set_ylabel("F-measure (±70 ms)"); ax.set_ylim(0, 1.05); ax.set_xlabel("test excerpt")
ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
ax.set_title("beat tracking per test excerpt")
fig.tight_layout(); fig.savefig(FIG_DIR / "beat_tracking_per_track.png", dpi=130); plt.show()
per_track.round(2)

# %% [markdown]
# ## Ablation of the classic tracker
#
# Each row switches one part of the earlier offline envelope tracker off: the constant-tempo grid
# fit, the choice of the metrical level, or the dance prior.

# %%
if ABLATIONS:
    ab_rows = ev.evaluate(tracks, trackers=(ev.CLASSIC_OFFLINE, *ev.ABLATIONS))
    ab_table = ev.summary_table(ab_rows)
    ev.write_table(ab_table, TABLE_DIR / "beat_tracking_ablation")
    display(ab_table)
else:
    print("ablations skipped (SMOKE)")

# %% [markdown]
# ## Recovery and cost of the online trackers
#
# A synthesized 120-BPM track with half a beat cut out of the audio at 15 s (a phase jump), and
# one whose tempo steps from 120 to 140 BPM at 15 s. Re-lock time: from the change to the first
# true beat that starts a run of 4 beats each hit within 70 ms. Cost: the processing time of each
# 20-ms block of a 30-s track (the block's budget is its own 20 ms).

# %%
recovery = ev.recovery_table(trackers=(ev.OURS_ONLINE, ev.OURS_CAUSAL, ev.OURS_LOOKBACK, ev.CLASSIC_ONLINE))
recovery.to_csv(TABLE_DIR / "beat_tracker_recovery.csv", index=False)
display(recovery)
a, sr, _ = standin_track("mJB1")
costs = pd.DataFrame([ev.block_costs(a[: int((10 if SMOKE else 30) * sr)], sr, tracker=t)
                      for t in ("ours", "ours-causal", "ours-lookback", "classic")])
costs.to_csv(TABLE_DIR / "beat_tracker_block_cost.csv", index=False)
costs

# %%
# Key metrics, for the smoke test and the report to read back.
key = {f"{r.set}/{r.tracker}/f_measure": round(float(r.f_measure), 4)
       for t in (table, val_table, mix_table, second_table) for r in t.itertuples()}
key.update({f"relock/{r.perturbation}/{r.tracker}": float(r.relock_s) for r in recovery.itertuples()})
key.update({f"block_cost_median_ms/{r.tracker}": round(float(r.median_ms), 4) for r in costs.itertuples()})
record_metrics("01_music_features", key, SMOKE)
key

# %% [markdown]
# ## What this shows

# %%
test = table[table["set"] == "real music (test)"].set_index("tracker")
stand = table[table["set"] == "stand-ins"].set_index("tracker")
lines = [f"* Test set ({int(test.loc[ev.OURS_OFFLINE, 'tracks'])} excerpts of public-domain tunes rendered with FluidR3_GM): "
         + ", ".join(f"{n} F {test.loc[n, 'f_measure']:.3f}" for n in test.index) + "."]
vt = val_table.set_index("tracker")
lines.append(f"* Test-like validation ({int(vt.loc[ev.OURS_OFFLINE, 'tracks'])} O'Neill's dance tunes, which chose the "
             "recipe and decoder with the validation split): "
             + ", ".join(f"{n} F {vt.loc[n, 'f_measure']:.3f}" for n in vt.index) + ".")
mt = mix_table.set_index("tracker")
lines.append(f"* Meter-mix validation ({int(mt.loc[ev.OURS_OFFLINE, 'tracks'])} O'Neill's tunes in the test's meters, "
             "built after the test results and not yet used for a choice): "
             + ", ".join(f"{n} F {mt.loc[n, 'f_measure']:.3f}" for n in mt.index)
             + ". Offline, validation covering the test's meters and dotted clogs "
             + ("does not reproduce" if mt.loc[ev.OURS_OFFLINE, "f_measure"] - test.loc[ev.OURS_OFFLINE, "f_measure"] > 0.05
                else "reproduces") + " the test's F.")
st = second_table.set_index("tracker")
lines.append(f"* Second-source validation ({int(st.loc[ev.OURS_OFFLINE, 'tracks'])} miscFolk tunes, another editor's, "
             "reported beside the sets that chose the shipped folders): "
             + ", ".join(f"{n} F {st.loc[n, 'f_measure']:.3f}" for n in st.index) + ".")
lines.append(f"* Stand-ins: ours offline F {stand.loc[ev.OURS_OFFLINE, 'f_measure']:.3f}, online "
             f"{stand.loc[ev.OURS_ONLINE, 'f_measure']:.3f}." if len(stand) else "* Stand-ins: not run.")
rec = recovery.set_index(["perturbation", "tracker"])["relock_s"]
lines.append("* Re-lock after a change at 15 s: " + "; ".join(f"{p} / {t}: {v:.2f} s" for (p, t), v in rec.items()) + ".")
c = costs.set_index("tracker")
lines.append("* One 20-ms block costs (median / p99 / max, ms): "
             + "; ".join(f"{t} {c.loc[t, 'median_ms']:.2f} / {c.loc[t, 'p99_ms']:.2f} / {c.loc[t, 'max_ms']:.2f}"
                         for t in c.index)
             + " (the look-back decoder runs the TCN over 10 s every fifth block: its p99 and max; the heard "
               f"level's decodes run in a worker thread: fed faster than real time here, {c.loc['ours', 'waits']} "
               f"blocks waited for one, at most {c.loc['ours', 'wait_max_ms']:.0f} ms, taken out of the costs; "
               "notebook 08 times it in real time).")
from IPython.display import Markdown
Markdown("\n".join(lines))
