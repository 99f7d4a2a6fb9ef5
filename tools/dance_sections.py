"""Recipe v14c's study (docs/beat_tracking.md): the dance on long files folds each segment by its own
tempo (`bank.fold_by_segments`) instead of folding the file by one tempo, judged on validation data
only.

The long validation files of `tools/sections.py` (medleys and 120-s tunes of the test-like,
meter-mix and second-source validation sets) are tracked by the shipped offline tracker (with
v14b's cuts at tempo changes) and danced by the shipped modulator and low level, all robots in one
batch (`evaluation.dance.dance_against_truth`), once with each segment folded by its own tempo and
once with the file's one fold (the dance before v14c); a file that is not cut is danced the same
both ways. Scores per file, against the true beats from 5 s to the end: the footfalls' beat
F-measure, dt_max and whether the robot fell; the score of a row is the mean over the six subsets
(two kinds x three sets) of their mean footfall F. Writes --out (.md and .csv).

    python tools/dance_sections.py [--seconds 120]

Rule (declared before this study was run): the segment fold stays in `dance` only if the robots
fall no more often than with the file's one fold and its score is at least MARGIN higher;
otherwise `dance` goes back to one fold per file.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mw_lib import REPO_ROOT  # noqa: E402

MARGIN = 0.01


def main(argv=None) -> int:
    import pandas as pd
    from meter_features import _write_table, provenance
    from sections import long_files

    from mw_lib.evaluation import dance as dance_mod
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/long_validation"))
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/dance_sections.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    files = long_files(Path(args.cache))
    tracks = [(f["id"], f["audio"], f["sr"], f["beats"]) for f in files]
    meta = {f["id"]: (f["set"], f["kind"]) for f in files}
    frames = []
    for name, fold_segments in (("segment fold", True), ("one fold per file", False)):
        df = dance_mod.dance_against_truth(tracks, seconds=args.seconds, fold_segments=fold_segments)
        df["variant"] = name
        frames.append(df)
    per = pd.concat(frames, ignore_index=True)
    per["set"] = [meta[t][0] for t in per.track]
    per["kind"] = [meta[t][1] for t in per.track]
    per["cut"] = per.n_segments.fillna(0) > 1
    per.to_csv(Path(args.out).with_name(Path(args.out).stem + "_per_file.csv"), index=False)
    rows = []
    for name, g in per.groupby("variant", sort=False):
        sub = g.groupby(["kind", "set"])
        rows.append({"dance": name, "score_footfall_f": float(sub.beat_f_measure.mean().mean()),
                     "footfall_f_medleys": float(g[g.kind == "medley"].groupby("set").beat_f_measure.mean().mean()),
                     "footfall_f_long_tunes": float(g[g.kind == "long tune"].groupby("set").beat_f_measure.mean().mean()),
                     "footfall_f_cut_files": float(g[g.cut].beat_f_measure.mean()) if g.cut.any() else float("nan"),
                     "dt_max_s_median": float(g.dt_max_s.median()),
                     "falls": int(g.fell.sum()), "files": int(len(g)), "files_cut": int(g.cut.sum()),
                     "role": "candidate" if name == "segment fold" else "incumbent"})
    df = pd.DataFrame(rows)
    cand, inc = df[df.role == "candidate"].iloc[0], df[df.role == "incumbent"].iloc[0]
    keeps = bool(cand.falls <= inc.falls and cand.score_footfall_f >= inc.score_footfall_f + MARGIN)
    verdict = (f"The segment fold scores {cand.score_footfall_f:.4f} against one fold per file's "
               f"{inc.score_footfall_f:.4f} ({cand.score_footfall_f - inc.score_footfall_f:+.4f}), "
               f"falls {cand.falls} against {inc.falls}: "
               + ("it stays in `dance`." if keeps else "`dance` goes back to one fold per file."))
    _write_table(Path(args.out), df,
        "The dance on long files (recipe v14c's study, docs/beat_tracking.md), validation data only: "
        f"the {len(files)} long validation files of `tools/sections.py`, tracked by the shipped offline "
        "tracker (cut at tempo changes, v14b) and danced by the shipped modulator and low level for "
        f"{args.seconds:g} s, each segment folded by its own tempo or the file by one fold. "
        "`score_footfall_f`: the mean over the six subsets of the footfalls' beat F-measure against "
        "the true beats (5 s on); `falls`: robots that fell. " + provenance(commit, clean, t0)
        + f" Rule (declared before the study ran): the segment fold stays when it falls no more often "
        f"and scores at least {MARGIN} higher. " + verdict)
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
