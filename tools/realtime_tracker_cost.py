"""Same-machine comparison of online beat trackers in the real-time loop, and the whole-tick gate
(issue 15).

Notebook 08 times the controller with the shipped online tracker only, so a change of tracker
and a change of machine cannot be told apart across its runs. This tool runs notebook 08's
wall-clock timing run (the shipped r_Rhythm modulator and its low level, seed 0) once per online
tracker folder and push mode, alternating them `--repeats` times on the same machine, and writes
one row per run: the whole 10-ms tick and one tracker push (a 20-ms block, or a 10-ms piece of
one with `spread`) as median, p99 and max, and the deadline misses.

    python tools/realtime_tracker_cost.py v6=results/checkpoints/beat_tracker_v6_candidate/online \
        v7=results/checkpoints/beat_tracker/online --modes spread whole --repeats 2

Push modes (`RealtimeConfig.spread_blocks`): 'whole' pushes each 20-ms block into the tracker in
the tick it arrives in (both of its frames in one tick); 'spread' pushes one 10-ms piece per tick.

Track: `--track validation` (the default) plays the first tune of the test-like dance validation
set (`realmusic.dance_validation`), so that a choice made by the gate below is made on validation
audio; `--track mJS4` is notebook 08's stand-in (test data: for reporting, not for choosing).

Whole-tick gate (declared in session 22 before its first run, after the block-cost gate of
tools/online_decoder_gates.py had let a tracker through that doubled the deadline misses): a
tracker configuration passes when, on the validation track, the median over repeats of its
deadline misses is at most `GATE_MISS_SHARE` (1 %) of the ticks. Rule for the shipped online
tracker: the ensemble (v7) stays shipped if it passes in its default mode ('spread'); otherwise
the single network v6 is shipped online if it passes; if neither passes, the ensemble stays and
the failure is reported.

Run it with nothing else on the machine: it measures the machine as much as the trackers.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from mw_lib import REPO_ROOT, rhythm
from mw_lib.music import neural, standin_track
from mw_lib.realtime import run_realtime
from mw_lib.realtime.timing import machine_load

TIMING_SECONDS, WARMUP_S, SEED = 30.0, 4.0, 0  # notebook 08's parameters
GATE_MISS_SHARE = 0.01
MODES = {"spread": True, "whole": False}  # push mode -> RealtimeConfig.spread_blocks


def whole_tick_gate(table):
    """The whole-tick gate per tracker and mode, from the per-run table (one row per tracker,
    mode and repeat): median misses over repeats, their share of the ticks, and 'passes'."""
    gate = (table.groupby(["tracker", "mode"])
            .agg(median_misses=("deadline_misses", "median"), ticks=("ticks", "first"),
                 median_tick_p99_ms=("tick_p99_ms", "median"), median_dt_max_s=("dt_max_s", "median"))
            .reset_index())
    gate["miss_share"] = gate.median_misses / gate.ticks
    gate["passes"] = gate.miss_share <= GATE_MISS_SHARE
    return gate


def use_online_folder(folder: Path, scratch: Path) -> None:
    """Points the shipped-tracker lookups (`neural.CHECKPOINT_DIR`) at a folder whose `online` is
    `folder` and whose `offline` is the shipped one, and drops the cached models."""
    root = scratch / folder.parent.name
    root.mkdir(parents=True, exist_ok=True)
    for name, target in (("online", folder), ("offline", neural.CHECKPOINT_DIR / "offline")):
        link = root / name
        if not link.exists():
            link.symlink_to(target.resolve())
    neural.CHECKPOINT_DIR = root
    neural.load_model.cache_clear()


def load_track(name: str):
    """(label, audio, sr, beats) of `--track`: 'validation' or a stand-in's name."""
    if name == "validation":
        from mw_lib.music import realmusic

        tid, audio, sr, beats = realmusic.dance_validation(1)[0]
        return f"dance validation {tid}", audio, sr, np.asarray(beats)
    audio, sr, beats = standin_track(name)
    return f"stand-in {name} (test data)", audio, sr, beats


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", metavar="NAME=FOLDER", help="online tracker folders")
    parser.add_argument("--modes", nargs="+", choices=sorted(MODES), default=["spread"],
                        help="push modes to time (default: spread, the controller's default)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per folder and mode, alternating")
    parser.add_argument("--seconds", type=float, default=TIMING_SECONDS, help="wall-clock seconds per run")
    parser.add_argument("--track", default="validation",
                        help="'validation' (the first dance-validation tune) or a stand-in name (mJS4)")
    parser.add_argument("--table", type=Path, default=REPO_ROOT / "results/tables/realtime_tracker_cost")
    args = parser.parse_args(argv)
    folders = {}
    for item in args.folders:
        name, sep, path = item.partition("=")
        if not sep or not (Path(path) / "hmm.json").exists():
            raise SystemExit(f"{item!r}: expected NAME=FOLDER with a beat tracker folder")
        folders[name] = Path(path)
    high = rhythm.load_high_level("rhythm")
    low = rhythm.low_level_for(high)
    label, audio, sr, beats = load_track(args.track)
    shipped = neural.CHECKPOINT_DIR
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for name, folder in folders.items():
                for mode in args.modes:
                    neural.CHECKPOINT_DIR = shipped
                    use_online_folder(folder, Path(tmp) / name)
                    load = machine_load()
                    run = run_realtime(audio, sr, seconds=args.seconds, clock="wall", high_policy=high,
                                       low_policy=low, reference_beats=beats, warmup_s=WARMUP_S,
                                       seed=SEED, spread_blocks=MODES[mode])
                    T = run["timing"]
                    row = {"tracker": name, "mode": mode, "folder": str(folder), "repeat": repeat,
                           "load_1min_before": load["load_average_1_5_15"][0],
                           "ticks": T["ticks"], "deadline_misses": T["deadline_misses"],
                           "real_time_factor": T["real_time_factor"], "dt_max_s": run["dt_max_s"]}
                    for key, col in (("tick", "tick"), ("audio", "push")):
                        stats = T.get(key) or {}
                        for q in ("median", "p99", "max"):
                            if stats.get(f"{q}_s") is not None:
                                row[f"{col}_{q}_ms"] = 1e3 * stats[f"{q}_s"]
                    rows.append(row)
                    print(row, flush=True)
    table = pd.DataFrame(rows)
    gate = whole_tick_gate(table)
    table.to_csv(args.table.with_suffix(".csv"), index=False)
    args.table.with_suffix(".md").write_text(
        f"Notebook 08's wall-clock timing run ({label}, {args.seconds:g} s, seed {SEED}) per online "
        f"tracker folder and push mode, alternated on one machine "
        f"(`python tools/realtime_tracker_cost.py`; `push`: one tracker push, a 20-ms block in mode "
        f"'whole', a 10-ms piece in mode 'spread').\n\n"
        + table.to_markdown(index=False, floatfmt=".4g")
        + f"\n\nWhole-tick gate (median deadline misses over repeats <= {GATE_MISS_SHARE:.0%} of the ticks"
        + (", on validation audio" if args.track == "validation" else "; this track is test data: "
           "reported, not a choice") + "):\n\n" + gate.to_markdown(index=False, floatfmt=".4g") + "\n")
    print(table.to_string())
    print(gate.to_string())


if __name__ == "__main__":
    main()
