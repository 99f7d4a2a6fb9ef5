"""The shipped beat trackers scored against the two labellings of the rendered tunes (issue 15).

Render version 1 labelled every tune with one grid of beats from its first full bar; version 2
reads the beats bar by bar (`mw_lib.music.realmusic.bar_beat_grid`). The trackers, their weights
and their choices are the same; notebook 01 (and 07) ran once with each labelling. This reads
both runs' per-track tables (version 1 archived in results/tables/beat_labels_v1/, version 2 in
results/tables/) and writes, per set and tracker, the mean F-measure under each labelling, over
all tracks and over the tracks whose labels changed:

    python tools/beat_labels_effect.py      # -> results/tables/beat_labels_effect.{csv,md}
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
TABLES = ROOT / "results" / "tables"
OLD = TABLES / "beat_labels_v1"
PER_TRACK = ["beat_tracking_per_track.csv", "beat_tracking_validation_per_track.csv",
             "beat_tracking_validation_mix_per_track.csv"]


def changed_tracks() -> set[str]:
    """The excerpts whose labels differ between the labellings (the committed manifests of
    render version 2 against the labels version 1 wrote, read back from git at the archive's
    commit)."""
    import json
    import subprocess

    out = set()
    for rel in ("data/real_music_manifest.json", "data/beat_training/dance_validation.json",
                "data/beat_training/dance_validation_mix.json"):
        old = json.loads(subprocess.run(["git", "show", f"9a2c0c8~1:{rel}"], cwd=ROOT, check=True,
                                        capture_output=True, text=True).stdout)["excerpts"]
        new = {e["id"]: e for e in json.loads((ROOT / rel).read_text())["excerpts"]}
        out |= {e["id"] for e in old if e["beat_times"] != new[e["id"]]["beat_times"]}
    return out


def label_evidence(changed: set[str]) -> pd.DataFrame:
    """From the scores alone, per relabelled excerpt: of the notes whose place in the beat differs
    between the labellings and that are longer than the tune's median note, the share that starts
    on a beat under each (a long note marks the beat in these tunes; no audio, no tracker)."""
    import numpy as np

    from mw_lib.music import realmusic as rm

    entries = rm.manifest() + rm.validation_manifest() + rm.mix_manifest()
    rows = []
    for e in entries:
        if e["id"] not in changed:
            continue
        notes, beat_ql, down, tune_ql, meter, bar_ql, bars = rm._score_events_and_bars(e)
        beats = rm.one_pass_beats(bars, bar_ql, beat_ql, tune_ql)
        o = np.array([n[0] for n in notes])
        d = np.array([n[1] for n in notes])
        v1 = np.mod(o - down, beat_ql) / beat_ql  # version 1: one grid from the first full bar
        v2 = rm.quarter_phase(o, beats, period_ql=beat_ql) / beat_ql  # version 2: read bar by bar
        moved = np.abs(v1 - v2) > 1e-6
        long = moved & (d > np.median(d) + 1e-6)
        on = lambda ph: float(np.mean((ph[long] < 1e-3) | (ph[long] > 1 - 1e-3))) if long.any() else float("nan")
        rows.append({"excerpt": e["id"], "meter": meter, "notes": len(o), "notes_moved": int(moved.sum()),
                     "long_notes_moved": int(long.sum()), "on_beat_labels_v1": on(v1), "on_beat_labels_v2": on(v2)})
    return pd.DataFrame(rows)


def main() -> int:
    changed = changed_tracks()
    evidence = label_evidence(changed)
    evidence.to_csv(TABLES / "beat_labels_evidence.csv", index=False)
    (TABLES / "beat_labels_evidence.md").write_text(
        "Which labelling the scores support, per relabelled excerpt (`tools/beat_labels_effect.py`, "
        "scores only): of the notes whose place in the beat differs between the labellings and that "
        "are longer than the tune's median note, the share that starts on a beat under each.\n\n"
        + evidence.to_markdown(index=False, floatfmt=".2f") + "\n")
    print(evidence.to_string(index=False))
    rows = []
    for name in PER_TRACK:
        if not (OLD / name).exists() or not (TABLES / name).exists():
            print(f"missing {name} in {OLD} or {TABLES}", file=sys.stderr)
            return 1
        old, new = pd.read_csv(OLD / name), pd.read_csv(TABLES / name)
        both = old.merge(new, on=["set", "track", "tracker"], suffixes=("_v1", "_v2"))
        for (set_name, tracker), g in both.groupby(["set", "tracker"], sort=False):
            moved = g[g["track"].isin(changed)]
            rows.append({"set": set_name, "tracker": tracker, "tracks": len(g),
                         "f_labels_v1": g["f_measure_v1"].mean(), "f_labels_v2": g["f_measure_v2"].mean(),
                         "tracks_relabelled": len(moved),
                         "f_relabelled_v1": moved["f_measure_v1"].mean() if len(moved) else float("nan"),
                         "f_relabelled_v2": moved["f_measure_v2"].mean() if len(moved) else float("nan")})
    table = pd.DataFrame(rows)
    table.to_csv(TABLES / "beat_labels_effect.csv", index=False)
    head = ("Mean beat F-measure (mir_eval, +-70 ms) of the shipped trackers against the labels of "
            "render version 1 (one grid from the first full bar) and version 2 (read bar by bar, "
            "`realmusic.bar_beat_grid`), over every track and over the tracks whose labels changed; "
            "the same trackers and audio (`tools/beat_labels_effect.py`).\n\n")
    (TABLES / "beat_labels_effect.md").write_text(head + table.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
