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

With --split-medleys (v14d, declared after v14c's result, before this run): the files are instead
medleys of the validation split's accompanied examples (MMA grooves with melodies, drums, mixing
and augmentation as rendered for the tracker's validation; `beatdata.render` of each recipe,
cached under --cache), SPLIT_MEDLEY_N of them laid end to end in manifest order, which no choice
has read as long files; the score is the dance's own measure, the mean share of true beats (5 s on)
with an RF footfall within 0.06 s (`truth_coverage`). The segment fold ships in `dance` only if the
robots fall no more often and that share is at least MARGIN higher. Also reported there (not a
choice: v14b shipped on its own study): the tracker's F with the file cut at tempo changes against
the whole-file decode. Writes results/tables/dance_sections_split.md.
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
SPLIT_MEDLEY_N = 6


def split_medleys(cache: Path) -> list[dict]:
    """Medleys of the validation split (accompanied examples, SPLIT_MEDLEY_N x 20 s each, in
    manifest order): [{'id', 'set', 'kind', 'audio', 'sr', 'beats'}]."""
    import numpy as np

    from mw_lib.music import beatdata

    recs = beatdata.recipes("validation")
    melodies = beatdata.all_melodies("validation")
    out = []
    for g in range(len(recs) // SPLIT_MEDLEY_N):
        audio, beats, t0 = [], [], 0.0
        for r in recs[g * SPLIT_MEDLEY_N:(g + 1) * SPLIT_MEDLEY_N]:
            path = Path(cache) / "split" / f"{r['id']}.npz"
            if not path.exists():
                path.parent.mkdir(parents=True, exist_ok=True)
                np.savez_compressed(path, audio=beatdata.render(r, melodies).astype(np.float32))
            a = np.load(path)["audio"]
            audio.append(a)
            beats.append(np.asarray(beatdata.beat_times(r)[0], float) + t0)
            t0 += a.size / beatdata.SR
        out.append({"id": f"split_medley_{g:02d}", "set": "validation split", "kind": "split medley",
                    "audio": np.concatenate(audio), "sr": beatdata.SR, "beats": np.concatenate(beats)})
    return out


def main(argv=None) -> int:
    import pandas as pd
    from meter_features import _write_table, provenance
    from sections import long_files

    from mw_lib.evaluation import dance as dance_mod
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/long_validation"))
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--split-medleys", action="store_true",
                        help="v14d: medleys of the validation split, scored by the share of true beats danced")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = str(REPO_ROOT / "results/tables" / ("dance_sections_split.md" if args.split_medleys
                                                        else "dance_sections.md"))
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    files = split_medleys(Path(args.cache)) if args.split_medleys else long_files(Path(args.cache))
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
    if args.split_medleys:
        return _split_report(args, files, per, commit, clean, t0)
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
    cand, inc, keeps = _rule(df, "score_footfall_f")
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


def _rule(df, score: str):
    """Both studies' declared rule on their table: (the candidate's row, the incumbent's, whether
    the candidate passes: it falls no more often and its `score` is at least MARGIN higher)."""
    cand, inc = df[df.role == "candidate"].iloc[0], df[df.role == "incumbent"].iloc[0]
    return cand, inc, bool(cand.falls <= inc.falls and cand[score] >= inc[score] + MARGIN)


def _split_report(args, files, per, commit, clean, t0) -> int:
    """v14d's table: the dance's share of true beats danced and falls, each fold; the tracker's F
    cut and whole (reported)."""
    import pandas as pd
    from meter_features import _write_table, provenance

    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import track_offline

    f_rows = []
    for f in files:
        whole = track_offline(f["audio"], f["sr"], section_s=None)
        cut = track_offline(f["audio"], f["sr"])
        f_rows.append({"track": f["id"], "f_whole_file": score_beats(f["beats"], whole.beat_times)["f_measure"],
                       "f_cut": score_beats(f["beats"], cut.beat_times)["f_measure"],
                       "segments": max(len(cut.segments_s), 1)})
    fdf = pd.DataFrame(f_rows)
    per = per.merge(fdf, on="track", how="left")
    per.to_csv(Path(args.out).with_name(Path(args.out).stem + "_per_file.csv"), index=False)
    rows = []
    for name, g in per.groupby("variant", sort=False):
        rows.append({"dance": name, "truth_coverage": float(g.truth_coverage.mean()),
                     "truth_coverage_cut_files": float(g[g.cut].truth_coverage.mean()) if g.cut.any() else float("nan"),
                     "footfall_f": float(g.beat_f_measure.mean()), "dt_max_s_median": float(g.dt_max_s.median()),
                     "falls": int(g.fell.sum()), "files": int(len(g)), "files_cut": int(g.cut.sum()),
                     "tracker_f_cut": float(fdf.f_cut.mean()), "tracker_f_whole_file": float(fdf.f_whole_file.mean()),
                     "role": "candidate" if name == "segment fold" else "incumbent"})
    df = pd.DataFrame(rows)
    cand, inc, ships = _rule(df, "truth_coverage")
    verdict = (f"The segment fold dances {cand.truth_coverage:.4f} of the true beats against one fold per "
               f"file's {inc.truth_coverage:.4f} ({cand.truth_coverage - inc.truth_coverage:+.4f}), falls "
               f"{cand.falls} against {inc.falls}: " + ("it ships in `dance`." if ships else "`dance` keeps one fold per file.")
               + f" The tracker (reported, not a choice): F {inc.tracker_f_cut:.4f} cut at tempo changes against "
               f"{inc.tracker_f_whole_file:.4f} decoded whole.")
    _write_table(Path(args.out), df,
        "The dance on long accompanied files (recipe v14d's study, docs/beat_tracking.md), validation data "
        f"only: {len(files)} medleys of the validation split ({SPLIT_MEDLEY_N} x 20-s examples, MMA grooves "
        "with melodies), tracked by the shipped offline tracker (cut at tempo changes, v14b) and danced by "
        f"the shipped policies for {args.seconds:g} s, each segment folded by its own tempo or the file by one "
        "fold. `truth_coverage`: the share of true beats (5 s on) with an RF footfall within 0.06 s; "
        "`footfall_f`: the footfalls' F against the true beats; `tracker_f_*`: the tracker's beat F with "
        "the file cut at its tempo changes and decoded whole. " + provenance(commit, clean, t0)
        + f" Rule (declared before the study ran): the segment fold ships when it falls no more often and "
        f"its truth_coverage is at least {MARGIN} higher. " + verdict)
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
