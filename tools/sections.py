"""Recipe v14's study (docs/beat_tracking.md): the metrical level chosen section by section in long
files (`mw_lib.music.sections`), judged on validation data only.

Long validation files, built here from the three validation tune sets (the test-like dance tunes,
the meter-mix tunes, the second-source tunes; never the test set):
- medleys: each set's excerpts in manifest order, four at a time laid end to end (4 x 30 s), their
  true beats shifted alike; tempo and meter change at every 30 s;
- long tunes: the first N_LONG tunes of each set's manifest rendered again at LONG_S seconds by the
  same generator (`realmusic.render_tune`; cached under --cache, git-ignored).
For every file the shipped offline model's activation is computed once over the whole file; each
section length of `sections.SECTION_GRID` (None: the whole file, the shipped decoder) decodes it as
`neural.offline_decode` does, with the chooser's pick (the `beats` command) and with the dance's
level (`dance`). Scores: the beat F-measure (mir_eval defaults, the first 5 s trimmed) and the
dance coverage (the share of true beats from 5 s to 2 s before the end that have a step of the
folded dance beats within 0.06 s). The score of a row is the mean over the six subsets (two kinds
x three sets) of their mean F. Writes --out (.md and .csv).

    python tools/sections.py [--folder results/checkpoints/beat_tracker/offline] [--changes] [--write FOLDER]

With --changes (v14b) the one candidate is the file cut where its free decode's tempo changes
(`sections.change_segments`), each segment decoded as a file of its own; the same files and rule.

Rule (declared before this study was run): the best section length by that score replaces the
whole-file decode only if it is at least MARGIN higher and its mean F on the long tunes alone is
not more than MARGIN below the whole-file decode's; --write FOLDER then writes its
`sections.json` there. Files up to `sections.MIN_FILE_FACTOR` x the section length are decoded
whole, so the 20-30-s validation and test sets are untouched by construction.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

MARGIN = 0.01
N_LONG = 16
LONG_S = 120.0
MEDLEY_N = 4
SETS = ("test-like", "meter-mix", "second-source")


def _loaders():
    from mw_lib.music import realmusic

    return {"test-like": (realmusic.dance_validation, realmusic.validation_manifest),
            "meter-mix": (realmusic.dance_validation_mix, realmusic.mix_manifest),
            "second-source": (realmusic.dance_validation_second_source, realmusic.second_source_manifest)}


def long_files(cache: Path, n_long: int = N_LONG) -> list[dict]:
    """The study's long validation files: [{'id', 'set', 'kind' ('medley' or 'long tune'),
    'audio', 'sr', 'beats'}]."""
    from mw_lib.music import realmusic

    out = []
    for name, (load, manifest) in _loaders().items():
        entries = load()
        for g in range(len(entries) // MEDLEY_N):
            group = entries[g * MEDLEY_N:(g + 1) * MEDLEY_N]
            sr = group[0][2]
            if any(e[2] != sr for e in group):
                raise ValueError(f"medley {name} {g}: sample rates differ")
            audio, beats, t0 = [], [], 0.0
            for _, a, _, b in group:
                audio.append(np.asarray(a, np.float32))
                beats.append(np.asarray(b, float) + t0)
                t0 += a.size / sr
            out.append({"id": f"medley_{name}_{g:02d}", "set": name, "kind": "medley",
                        "audio": np.concatenate(audio), "sr": sr, "beats": np.concatenate(beats)})
        keys = ("id", "file", "type", "tempo_bpm", "swing", "program", "x", "soundfont", "dotted")
        for e in manifest()[:n_long]:
            path = Path(cache) / f"{e['id']}_{int(LONG_S)}s.npz"
            if not path.exists():
                r = realmusic.render_tune({k: e[k] for k in keys if k in e}, LONG_S)
                path.parent.mkdir(parents=True, exist_ok=True)
                np.savez_compressed(path, audio=r["audio"].astype(np.float32), sr=r["sr"], beats=r["beats"])
            z = np.load(path)
            out.append({"id": f"long_{e['id']}", "set": name, "kind": "long tune",
                        "audio": z["audio"], "sr": int(z["sr"]), "beats": z["beats"]})
    return out


def sectioned_picks(act2, mel, hmm, chooser, delta, section_s):
    """(the chooser's beats, the dance's beats) of `neural.offline_decode` at section_s (a number
    of seconds, None: the whole file, or 'changes': cut at the tempo changes, v14b), the candidates
    of each window computed once for both."""
    from mw_lib.music import dance_level, sections
    from mw_lib.music.beat_hmm import viterbi
    from mw_lib.music.envelope import FPS
    from mw_lib.music.meter import candidates
    from mw_lib.music.neural import state_space
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    n = act2.shape[0]
    if section_s == "changes":
        free, _ = viterbi(act2[:, 0], state_space(hmm))
        spans = [(lo, hi, lo, hi) for lo, hi in sections.change_segments(free / FPS, n)]
    else:
        spans = ([(0, n, 0, n)] if section_s is None else sections.windows(n, int(round(section_s * FPS))))
    pick_pieces, dance_pieces = [], []
    for start, end, lo, hi in spans:
        a2, m = act2[start:end], mel[start:end]
        frames, loglik = viterbi(a2[:, 0], state_space(hmm))
        pick = dance = frames
        if frames.size >= 2:
            cands = candidates(a2[:, 0], a2[:, 1], m, hmm, free=(frames, loglik), names=chooser.features)
            if cands:
                k = int(np.argmax(chooser.scores(cands)))
                pick = cands[k]["beats_f"]
                if math.isfinite(delta):
                    j = dance_level.dance_pick([c["beats_f"] / FPS + hmm.beat_offset_s for c in cands],
                                               chooser.probabilities(cands), delta, DANCE_FMIN_HZ,
                                               dance_level.coverage_window(a2.shape[0] / FPS))
                    dance = cands[j]["beats_f"]
                else:
                    dance = pick
        for frames_, pieces in ((pick, pick_pieces), (dance, dance_pieces)):
            b = frames_ / FPS + hmm.beat_offset_s + start / FPS
            pieces.append(b[(b >= lo / FPS) & (b < hi / FPS)])
    if len(spans) == 1:  # decoded whole, as offline_decode does
        return pick_pieces[0], dance_pieces[0]
    return sections.stitch(pick_pieces), sections.stitch(dance_pieces)


def dance_coverage(beats, truth, duration_s) -> float:
    """Share of the true beats from 5 s to 2 s before the end with a step of the folded beats
    (as `dance` folds them) within `dance_level.TOL_S`."""
    from mw_lib.music import dance_level
    from mw_lib.music.bank import fold_beats
    from mw_lib.music.neural import tempo_of_beats
    from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq

    lo, hi = dance_level.coverage_window(duration_s)
    truth = np.asarray(truth, float)
    truth = truth[(truth >= lo) & (truth <= hi)]
    if beats.size < 3:
        return 0.0
    steps = fold_beats(beats, tempo_to_step_freq(tempo_of_beats(beats), fmin=DANCE_FMIN_HZ)[1])
    return float(np.mean(np.min(np.abs(truth[:, None] - steps[None, :]), axis=1) <= dance_level.TOL_S))


def main(argv=None) -> int:
    import pandas as pd
    from meter_features import _shown, _write_table, provenance
    from tqdm import tqdm

    from mw_lib.music import dance_level, sections
    from mw_lib.music.activation import spectral_frames
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import hmm_config, load_meter, load_model, offline_decode
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/long_validation"))
    parser.add_argument("--n-long", type=int, default=N_LONG)
    parser.add_argument("--out", default=None)
    parser.add_argument("--changes", action="store_true",
                        help="v14b: the one candidate is the cut at tempo changes "
                             "(sections.change_segments); writes results/tables/beat_sections_changes.md "
                             "unless --out is given")
    parser.add_argument("--write", metavar="FOLDER", default=None,
                        help=f"when a section length wins, write its {sections.FILE} here")
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = str(REPO_ROOT / "results/tables" / ("beat_sections_changes.md" if args.changes
                                                        else "beat_sections.md"))
    grid = ("changes", None) if args.changes else sections.SECTION_GRID
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    folder = Path(args.folder)
    model, hmm = load_model("offline", folder), hmm_config("offline", folder)
    chooser = load_meter("offline", folder)
    delta = dance_level.load_delta(folder)
    files = long_files(Path(args.cache), args.n_long)
    rows = []
    for i, f in enumerate(tqdm(files, desc="long validation files")):
        mel = spectral_frames(f["audio"], f["sr"])
        act2 = model.activations(mel)
        duration = act2.shape[0] / FPS
        for s in grid:
            pick, dance = sectioned_picks(act2, mel, hmm, chooser, delta, s)
            if i % 20 == 0:  # the study decodes as the shipped code path does
                same = (offline_decode(act2, mel, hmm, chooser, at_changes=True)[0] if s == "changes"
                        else offline_decode(act2, mel, hmm, chooser, section_s=s)[0])
                if not np.array_equal(same, pick):
                    raise AssertionError(f"{f['id']} at {s}: the study's decode differs from offline_decode")
            rows.append({"id": f["id"], "set": f["set"], "kind": f["kind"],
                         "section_s": -2.0 if s == "changes" else s,
                         "f": score_beats(f["beats"], pick)["f_measure"],
                         "dance_coverage": dance_coverage(dance, f["beats"], duration),
                         "dance_all_beats": float(dance_coverage(dance, f["beats"], duration) == 1.0)})
    per = pd.DataFrame(rows)
    per.to_csv(Path(args.out).with_name(Path(args.out).stem + "_per_file.csv"), index=False)
    table = []
    for s, g in per.groupby(per.section_s.fillna(-1.0), sort=False):
        sub = g.groupby(["kind", "set"])
        row = {"section_s": "whole file" if s == -1 else "at tempo changes" if s == -2 else f"{s:g}",
               "score_f": float(sub.f.mean().mean()),
               "f_medleys": float(g[g.kind == "medley"].groupby("set").f.mean().mean()),
               "f_long_tunes": float(g[g.kind == "long tune"].groupby("set").f.mean().mean()),
               **{f"f_{k}_{st}".replace(" ", "_").replace("-", "_"): float(v) for (k, st), v in sub.f.mean().items()},
               "dance_coverage": float(sub.dance_coverage.mean().mean()),
               "dance_all_beats_medleys": float(g[g.kind == "medley"].groupby("set").dance_all_beats.mean().mean()),
               "dance_all_beats_long_tunes": float(g[g.kind == "long tune"].groupby("set").dance_all_beats.mean().mean()),
               "role": "incumbent" if s == -1 else "candidate"}
        table.append(row)
    df = pd.DataFrame(table)
    cand = df[df.role == "candidate"]
    best = cand.loc[cand.score_f.idxmax()]
    inc = df[df.role == "incumbent"].iloc[0]
    wins = bool(best.score_f >= inc.score_f + MARGIN and best.f_long_tunes >= inc.f_long_tunes - MARGIN)
    df["chosen"] = False
    df.loc[best.name, "chosen"] = True
    verdict = (f"Best: section {best.section_s}{'' if args.changes else ' s'}, score {best.score_f:.4f} against the whole-file "
               f"decode's {inc.score_f:.4f} ({best.score_f - inc.score_f:+.4f}), long tunes "
               f"{best.f_long_tunes:.4f} against {inc.f_long_tunes:.4f}: "
               + ("it replaces the whole-file decode." if wins else "the whole-file decode stays."))
    if args.write and wins:
        out = sections.save(Path(args.write), None if args.changes else float(best.section_s), {
            "chosen_by": f"the mean beat F over six long validation subsets (medleys and {LONG_S:g}-s "
                         f"tunes of three validation sets), over {[str(x) for x in grid]}; it replaces "
                         f"the whole-file decode only when {MARGIN} higher and within {MARGIN} on the "
                         f"long tunes (docs/beat_tracking.md, {'v14b' if args.changes else 'v14'})",
            "chosen_on": f"{len(files)} long validation files built by tools/sections.py from "
                         f"{', '.join(SETS)} validation",
            "validation_score_f": float(best.score_f), "validation_score_f_incumbent": float(inc.score_f),
            "model_from": _shown(folder), "command": "python " + " ".join(sys.argv),
            "git_commit": commit, "git_clean": clean, "wall_clock_s": round(time.perf_counter() - t0, 1)},
            at_changes=args.changes)
        print(f"wrote {out}")
    n_med = int((per[per.section_s.isna()].kind == "medley").sum())
    what = ("v14b's study: the file cut at its tempo changes (`sections.change_segments`, fixed "
            f"thresholds: {sections.CHANGE_BEATS} beats, ratio {sections.CHANGE_RATIO}, segments "
            f">= {sections.MIN_SEGMENT_S:g} s)" if args.changes else "recipe v14's study")
    _write_table(Path(args.out), df,
        f"The metrical level chosen section by section in long files ({what}, "
        f"docs/beat_tracking.md) for the model in `{_shown(folder)}`, on validation data only: "
        f"{n_med} medleys ({MEDLEY_N} excerpts of one validation set laid end to end) and "
        f"{len(files) - n_med} long tunes (the first {args.n_long} tunes of each set rendered at "
        f"{LONG_S:g} s) from the test-like, meter-mix and second-source validation sets. `score_f`: "
        "the mean over the six subsets of their mean beat F-measure (the `beats` command's beats); "
        "`dance_coverage`: the share of true beats (5 s to 2 s before the end) with a folded dance "
        "step within 0.06 s, `dance_all_beats_*`: the share of files where every one has, each the "
        "mean over the sets. `whole file`: the shipped decoder. " + provenance(commit, clean, t0)
        + f" Rule (declared in docs/beat_tracking.md before the study ran): the best section length "
        f"replaces the whole-file decode when its score is at least {MARGIN} higher and its long-tune "
        f"F not more than {MARGIN} lower. " + verdict + " Per file: `"
        + _shown(Path(args.out).with_name(Path(args.out).stem + "_per_file.csv")) + "`.")
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
