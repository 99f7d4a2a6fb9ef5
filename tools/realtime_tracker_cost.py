"""Same-machine comparison of online beat trackers in the real-time loop (issue 15).

Notebook 08 times the controller with the shipped online tracker only, so a change of tracker
and a change of machine cannot be told apart across its runs. This tool runs notebook 08's
wall-clock timing run (the mJS4 stand-in, the shipped r_Rhythm modulator and its low level,
seed 0) once per online tracker folder, alternating the folders `--repeats` times on the same
machine, and writes one row per run: the whole 10-ms tick and the 20-ms audio block (median, p99,
max) and the deadline misses.

    python tools/realtime_tracker_cost.py v6=results/checkpoints/beat_tracker_v6_candidate/online \
        v7=results/checkpoints/beat_tracker/online --repeats 2

Run it with nothing else on the machine: it measures the machine as much as the trackers.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd

from mw_lib import REPO_ROOT, rhythm
from mw_lib.music import neural, standin_track
from mw_lib.realtime import run_realtime
from mw_lib.realtime.timing import machine_load

TIMING_TRACK, TIMING_SECONDS, WARMUP_S, SEED = "mJS4", 30.0, 4.0, 0  # notebook 08's parameters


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


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", metavar="NAME=FOLDER", help="online tracker folders")
    parser.add_argument("--repeats", type=int, default=2, help="runs per folder, alternating")
    parser.add_argument("--seconds", type=float, default=TIMING_SECONDS, help="wall-clock seconds per run")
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
    audio, sr, beats = standin_track(TIMING_TRACK)
    shipped = neural.CHECKPOINT_DIR
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for name, folder in folders.items():
                neural.CHECKPOINT_DIR = shipped
                use_online_folder(folder, Path(tmp) / name)
                load = machine_load()
                run = run_realtime(audio, sr, seconds=args.seconds, clock="wall", high_policy=high,
                                   low_policy=low, reference_beats=beats, warmup_s=WARMUP_S, seed=SEED)
                T = run["timing"]
                row = {"tracker": name, "folder": str(folder), "repeat": repeat,
                       "load_1min_before": load["load_average_1_5_15"][0],
                       "ticks": T["ticks"], "deadline_misses": T["deadline_misses"],
                       "real_time_factor": T["real_time_factor"], "dt_max_s": run["dt_max_s"]}
                for key, label in (("tick", "tick"), ("audio", "block")):
                    stats = T.get(key) or {}
                    for q in ("median", "p99", "max"):
                        if f"{q}_s" in stats:
                            row[f"{label}_{q}_ms"] = 1e3 * stats[f"{q}_s"]
                rows.append(row)
                print(row, flush=True)
    table = pd.DataFrame(rows)
    table.to_csv(args.table.with_suffix(".csv"), index=False)
    args.table.with_suffix(".md").write_text(
        f"Notebook 08's wall-clock timing run ({TIMING_TRACK}, {args.seconds:g} s, seed {SEED}) per online "
        f"tracker folder, the folders alternated on one machine (`python tools/realtime_tracker_cost.py`).\n\n"
        + table.to_markdown(index=False, floatfmt=".4g") + "\n")
    print(table.to_string())


if __name__ == "__main__":
    main()
