"""New evidence for the offline metrical-level chooser, judged on validation data only: the shipped
chooser's features (`meter.FEATURES`) with and without the bar-level features of
`meter_bar.BAR_FEATURES`, each fit on the training split over the L2 grid and scored on the four
validation sets (the split, the test-like dance tunes, the meter-mix tunes, the second-source tunes;
`validation_f_4sets` is the mean of the four sets' means). Also the oracle (each example's best
candidate), which bounds any chooser over these candidates. Writes --out (.md and .csv).

    python tools/meter_features.py [--folder results/checkpoints/beat_tracker/offline] [--workers 2]
        [--incumbent FOLDER]

With --ensemble K (recipe v10, docs/beat_tracking.md) the candidates are instead the K-seed
ensembles (`meter.ensemble`, seeds 0 .. K-1) of the MLP chooser at each {shipped, bar} x
MLP_L2_GRID configuration, each configuration's single seeds reported beside them (never
candidates); it writes results/tables/beat_meter_ensemble.md unless --out is given. With
--ensemble K --context (recipe v12) the candidates are the same ensembles of MLP choosers that
also read each feature's difference from its candidate set's mean (`MeterChooser.context`), the
plain ensembles of the same seeds reported beside them as references (v10's candidates, never
candidates here); it writes results/tables/beat_meter_context.md unless --out is given.

The incumbent is the chooser in --incumbent (default: --folder). v9 now ships in --folder; its
selection table is reproduced with v8's chooser as the incumbent:
`--incumbent results/checkpoints/beat_tracker_v8_chooser/offline`.

Candidate sets (each example's activation, onset strength and every candidate's beats and F) are
cached under --cache (default scratch/meter_features, git-ignored), keyed by the model's weights.
Nothing is shipped.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402


def raw_candidate_set(job) -> dict:
    """Worker: one example's beat and downbeat activation, onset strength and offline candidates
    (each with its beat frames and F), job (folder, mel, beats)."""
    from mw_lib.music import meter
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import hmm_config, load_model

    folder, mel, beats = job
    mel = mel.astype(np.float32)
    model, hmm = load_model("offline", folder), hmm_config("offline", folder)
    act = model.activations(mel)
    cands = meter.candidates(act[:, 0], act[:, 1], mel, hmm)
    for c in cands:
        c["f"] = score_beats(beats, c["beats_f"] / FPS + hmm.beat_offset_s)["f_measure"]
    return {"act": act.astype(np.float32), "onset": meter.onset_strength(mel).astype(np.float32),
            "cands": cands}


def cached_candidates(folder: Path, cache: Path, name: str, examples: list[dict], workers: int) -> list[dict]:
    """`raw_candidate_set` of every example (offline_{name}_{weights key}.pkl under cache, built
    with `workers` processes when absent)."""
    import pickle

    from meter_refit import _weights_key

    from mw_lib.music.train_beats import _pool_map

    path = Path(cache) / f"offline_{name}_{_weights_key(Path(folder))}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    path.parent.mkdir(parents=True, exist_ok=True)
    value = _pool_map(raw_candidate_set, [(folder, ex["mel"], ex["beats"]) for ex in examples],
                      workers, f"offline candidates ({name})", True)
    path.write_bytes(pickle.dumps(value))
    return value


def main(argv=None) -> int:
    from mw_lib.music import beatdata

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--n-train", type=int, default=2280)
    parser.add_argument("--incumbent", default=None, metavar="FOLDER",
                        help="the folder whose meter.json is the incumbent chooser (default: --folder)")
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    parser.add_argument("--cache-only", action="store_true", help="build the cache and stop")
    parser.add_argument("--out", default=None,
                        help="table (.md, and .csv beside it); default results/tables/"
                             "beat_meter_features.md, or beat_meter_ensemble.md with --ensemble")
    parser.add_argument("--ensemble", type=int, default=0, metavar="K",
                        help="the v10 study: K-seed MLP ensembles as the candidates")
    parser.add_argument("--context", action="store_true",
                        help="with --ensemble: the v12 study, choosers that read each feature's "
                             "difference from its set's mean")
    parser.add_argument("--write", metavar="FOLDER", default=None,
                        help="when the best candidate replaces the shipped chooser, write the model "
                             "folder with its meter.json here (the v9 candidate)")
    args = parser.parse_args(argv)
    if args.ensemble == 1 or args.ensemble < 0:
        parser.error(f"--ensemble needs K >= 2 seeds, got {args.ensemble}")
    if args.context and not args.ensemble:
        parser.error("--context is a variant of the --ensemble K study: give --ensemble too")
    if args.out is None:
        args.out = str(REPO_ROOT / "results/tables" / (
            "beat_meter_context.md" if args.context else
            "beat_meter_ensemble.md" if args.ensemble else "beat_meter_features.md"))
    t0 = time.perf_counter()
    folder = Path(args.folder)
    cache = Path(args.cache)

    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    val_raw = cached_candidates(folder, cache, "val", val, args.workers)
    train = beatdata.build_split("train", args.n_train, progress=False)
    train_raw = cached_candidates(folder, cache, f"train{args.n_train}", train, args.workers)
    print(f"cached in {time.perf_counter() - t0:.0f} s", flush=True)
    if args.cache_only:
        return 0
    if args.ensemble:
        return ensemble_report(args, folder, train_raw, val, val_raw, t0)
    return report(args, folder, train_raw, val, val_raw, t0)


MARGIN = 0.01
MLP_L2_GRID = (1e-3, 1e-2, 1e-1)
SEED_CHECK = (1, 2)


def _shown(folder: Path) -> str:
    """A folder as a table names it: relative to the repository when inside it."""
    return str(folder.relative_to(REPO_ROOT) if folder.is_relative_to(REPO_ROOT) else folder)


def provenance(commit: str, clean: bool, t0: float) -> str:
    """How a study's table was made: the command line, the commit (and whether the tree was
    clean) and the wall-clock minutes since t0."""
    return (f"`python {' '.join(sys.argv)}`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
            f"{(time.perf_counter() - t0) / 60:.0f} min.")


def _write_table(out: Path, df, text: str) -> None:
    """The study's table (.md: `text`, then the table) and its .csv beside it."""
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.write_text(text + "\n\n" + df.to_markdown(index=False, floatfmt=".4f") + "\n")


def _choose(df):
    """The declared rule on a study's table: (the table with its `chosen` column, the best
    candidate's row, the incumbent's row, whether the best replaces the incumbent: at least
    MARGIN higher four-set F)."""
    cand = df[df.role == "candidate"]
    best = cand.loc[cand.validation_f_4sets.idxmax()]
    inc = df[df.role == "incumbent"].iloc[0]
    df["chosen"] = False
    df.loc[best.name, "chosen"] = True
    return df, best, inc, bool(best.validation_f_4sets >= inc.validation_f_4sets + MARGIN)


def write_candidate(folder: Path, out: Path, chooser, best, inc, without, n_sets: int, n_train: int,
                    n_val: int, sets: list, commit: str, clean: bool, t0: float,
                    chosen_by: str | None = None) -> None:
    """The v9 candidate folder: the model folder's files with the chosen chooser's meter.json
    (its record as `train_beats.fit_meter` writes one, plus the incumbent's F)."""
    import shutil

    from mw_lib.music import meter
    from mw_lib.music.train_beats import METER_WINDOW_ENDS_S

    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(folder, out)
    (out / "meter_selection.md").unlink(missing_ok=True)
    (out / "meter_selection.csv").unlink(missing_ok=True)
    chooser.record = {
        "variant": "offline", "validation_f": float(best.validation_f_4sets),
        "validation_f_incumbent": float(inc.validation_f_4sets),
        "validation_f_without": float(without.validation_f_4sets),
        "validation_f_sets": {k: float(best[f"validation_f_{k.replace(' ', '_')}"]) for k in sets},
        "chosen_by": chosen_by or (
            "highest validation F (the mean of the four validation sets' means) over "
            "{shipped, bar} features x {linear over train_beats.METER_L2_GRID, mlp16 over "
            f"{MLP_L2_GRID}}} and the decoder without a chooser; it replaces the shipped "
            f"chooser only when {MARGIN} higher (docs/beat_tracking.md, v9)"),
        "fit_on": f"training split: {n_sets} labelled candidate sets of {n_train} examples (a set is "
                  f"labelled when a candidate reaches F 0.8)",
        "chosen_on": f"{', '.join(sets)} (beatdata.validation_examples, {n_val} examples)",
        "validation_sets": list(sets), "model": best.model, "feature_set": best.features,
        "meter_constants": {"ratios": list(meter.RATIOS), "band": meter.BAND,
                            "min_label_f": meter.MIN_LABEL_F, "window_s": meter.WINDOW_S,
                            "check_s": meter.CHECK_S, "window_ends_s": list(METER_WINDOW_ENDS_S)},
        "n_train_examples": n_train, "n_validation_examples": n_val,
        "network_and_hmm_from": str(folder.relative_to(REPO_ROOT) if folder.is_relative_to(REPO_ROOT) else folder),
        "command": "python " + " ".join(sys.argv), "git_commit": commit, "git_clean": clean,
        "wall_clock_s": round(time.perf_counter() - t0, 1)}
    chooser.save(out)
    print(f"wrote {out}")


def with_bar_features(raw: list[dict]) -> list[list[dict]]:
    """Each example's candidates with `features` = meter.FEATURES then meter_bar.BAR_FEATURES."""
    from mw_lib.music.meter import _local_max
    from mw_lib.music.meter_bar import bar_features

    out = []
    for ex in raw:
        act, down, onset = (_local_max(ex["act"][:, 0]), _local_max(ex["act"][:, 1]),
                            _local_max(ex["onset"]))
        out.append([{**c, "features": np.concatenate(
            [c["features"], bar_features(c["beats_f"], act, down, onset)])} for c in ex["cands"]])
    return out


def report(args, folder, train_raw, val, val_raw, t0) -> int:
    import pandas as pd

    from mw_lib.music import meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.meter_ablation import tune_type
    from mw_lib.music.neural import load_meter
    from mw_lib.music.train_beats import METER_L2_GRID, _git_commit

    commit, clean = _git_commit()
    n_base = len(meter.FEATURES)
    train_sets, val_sets = with_bar_features(train_raw), with_bar_features(val_raw)
    xs, ys = meter.labelled(train_sets)

    feature_sets = {"shipped": np.arange(n_base), "bar": np.arange(xs[0].shape[1])}
    sets = list(set_means(np.zeros(len(val)), val))
    jigs = np.array([ex["set"] != sets[0] and tune_type(ex["id"]) == "jig" for ex in val])

    def row(name, model, l2, pick):
        f = np.array([cands[pick(cands)]["f"] if cands else 0.0 for cands in val_sets])
        return {"features": name, "model": model, "l2": l2,
                "validation_f_4sets": set_balanced_mean(f, val),
                "validation_f_3sets": set_balanced_mean(f[np.array([ex["set"] != sets[3] for ex in val])],
                                                        [ex for ex in val if ex["set"] != sets[3]]),
                **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()},
                "f_dance_jigs": float(f[jigs].mean())}

    shipped = load_meter("offline", Path(args.incumbent) if args.incumbent else folder)
    inc_keep = np.arange(len(shipped.features))  # FEATURE_SETS' lists share their leading names
    rows = [{**row("-", "oracle (best candidate)", None, lambda c: int(np.argmax([x["f"] for x in c]))),
             "role": "bound"},
            {**row("-", "none (HMM alone)", None,
                   lambda c: next(i for i, x in enumerate(c) if x["ratio"] == 1.0)), "role": "candidate"},
            {**row("bar" if len(shipped.features) > n_base else "shipped",
                   f"{'mlp16' if shipped.hidden is not None else 'linear'} (incumbent meter.json)", shipped.l2, lambda c: int(np.argmax(
                shipped.scores([{**x, "features": x["features"][inc_keep]} for x in c])))),
             "role": "incumbent"}]
    fitted = {}
    for fname, keep in feature_sets.items():
        def sub(c, keep=keep):
            return [{**x, "features": x["features"][keep]} for x in c]
        gx = [g[:, keep] for g in xs]
        names = meter.FEATURE_SETS[fname]
        for model, grid, fit in (("linear", METER_L2_GRID, meter.fit), ("mlp16", MLP_L2_GRID, meter.fit_mlp)):
            for l2 in grid:
                ch = fit(gx, ys, l2, features=names)
                fitted[(fname, model, l2)] = ch
                rows.append({**row(fname, model, l2, lambda c, ch=ch, sub=sub: int(np.argmax(ch.scores(sub(c))))),
                             "role": "candidate"})
                print({k: rows[-1][k] for k in ("features", "model", "l2", "validation_f_4sets")}, flush=True)
    # How much of an MLP's score is its initialization's: the MLP configurations at the chosen
    # weight decay refit with other seeds (reported, never candidates: the rule saw seed 0 only).
    mlps = [r for r in rows if r["role"] == "candidate" and r["model"] == "mlp16"]
    best_mlp = max(mlps, key=lambda r: r["validation_f_4sets"])
    for fname, keep in feature_sets.items():
        def sub(c, keep=keep):
            return [{**x, "features": x["features"][keep]} for x in c]
        for seed in SEED_CHECK:
            ch = meter.fit_mlp([g[:, keep] for g in xs], ys, best_mlp["l2"],
                               features=meter.FEATURE_SETS[fname], seed=seed)
            rows.append({**row(fname, f"mlp16, seed {seed}", best_mlp["l2"],
                               lambda c, ch=ch, sub=sub: int(np.argmax(ch.scores(sub(c))))),
                         "role": "seed check"})
            print({k: rows[-1][k] for k in ("features", "model", "l2", "validation_f_4sets")}, flush=True)
    df, best, inc, replaces = _choose(pd.DataFrame(rows))
    verdict = (f"Best candidate: {best.features} features, {best.model}, l2 {best.l2}: four-set F "
               f"{best.validation_f_4sets:.4f} against the shipped chooser's {inc.validation_f_4sets:.4f} "
               f"({best.validation_f_4sets - inc.validation_f_4sets:+.4f}; the declared margin {MARGIN}): "
               + ("it replaces the shipped chooser." if replaces else "the shipped chooser stays."))
    if args.write and replaces and best.model != "none (HMM alone)":
        write_candidate(folder, Path(args.write), fitted[(best.features, best.model, best.l2)], best,
                        inc, df[df.model == "none (HMM alone)"].iloc[0], len(xs), len(train_raw), len(val), sets, commit, clean, t0)
    _write_table(Path(args.out), df,
        f"Offline metrical-level choosers for the model in `{_shown(folder)}`"
        f", fit on the training split ({len(xs)} labelled candidate sets of {len(train_raw)} "
        f"examples) and scored on validation data only ({len(val)} examples, four sets; "
        "`validation_f_4sets` is the mean of the four sets' means, `f_dance_jigs` the mean F of the "
        "jigs of the three dance-tune sets). `bar` features add "
        "`mw_lib.music.meter_bar.BAR_FEATURES`; `mlp16` scores with a 16-unit tanh layer (seed 0; the "
        "`seed check` rows refit the MLPs at the best MLP's weight decay with other seeds and are no "
        "candidates). "
        f"`python tools/meter_features.py`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min. Rule (declared in docs/beat_tracking.md before "
        "any of these was fit): the candidate with the highest four-set F replaces the shipped chooser "
        f"when it exceeds it by at least {MARGIN}. " + verdict)
    print(df.to_string())
    return 0


def ensemble_report(args, folder, train_raw, val, val_raw, t0) -> int:
    """The v10 study: K-seed ensembles of the MLP chooser against the incumbent."""
    import pandas as pd

    from mw_lib.music import meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import load_meter
    from mw_lib.music.train_beats import _git_commit

    commit, clean = _git_commit()
    k_seeds = args.ensemble
    n_base = len(meter.FEATURES)
    train_sets, val_sets = with_bar_features(train_raw), with_bar_features(val_raw)
    xs, ys = meter.labelled(train_sets)
    feature_sets = {"shipped": np.arange(n_base), "bar": np.arange(xs[0].shape[1])}
    sets = list(set_means(np.zeros(len(val)), val))

    def bound(name, pick, features="-", l2=None):
        f = np.array([cands[pick(cands)]["f"] if cands else 0.0 for cands in val_sets])
        return {"features": features, "model": name, "l2": l2, "validation_f_4sets": set_balanced_mean(f, val),
                **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}}

    def row(name, model, l2, chooser, keep, role):
        def pick(c):
            return int(np.argmax(chooser.scores([{**x, "features": x["features"][keep]} for x in c])))
        out = {**bound(model, pick, name, l2), "role": role}
        print({k: out[k] for k in ("features", "model", "l2", "validation_f_4sets", "role")}, flush=True)
        return out

    inc_ch = load_meter("offline", Path(args.incumbent) if args.incumbent else folder)
    rows = [{**bound("oracle (best candidate)", lambda c: int(np.argmax([x["f"] for x in c]))), "role": "bound"},
            {**bound("none (HMM alone)", lambda c: next(i for i, x in enumerate(c) if x["ratio"] == 1.0)),
             "role": "reference"},
            row("bar" if len(inc_ch.features) > n_base else "shipped",
                f"{'mlp16' if inc_ch.hidden is not None else 'linear'} (incumbent meter.json)", inc_ch.l2,
                inc_ch, np.arange(len(inc_ch.features)), "incumbent")]
    fitted = {}
    # v12 (--context): the candidates read the set context; the plain ensembles are v10's, kept
    # beside them as references.
    contexts = (False, True) if args.context else (False,)
    for fname, keep in feature_sets.items():
        gx = [g[:, keep] for g in xs]
        for context in contexts:
            tag = " + context" if context else ""
            for l2 in MLP_L2_GRID:
                members = [meter.fit_mlp(gx, ys, l2, features=meter.FEATURE_SETS[fname], seed=s,
                                         context=context) for s in range(k_seeds)]
                for s, m in enumerate(members):
                    rows.append(row(fname, f"mlp16{tag}, seed {s}", l2, m, keep, "single seed"))
                ens = meter.ensemble(members)
                role = "candidate" if context == args.context else "reference (v10's ensemble)"
                if role == "candidate":
                    fitted[(fname, l2)] = ens
                rows.append(row(fname, f"mlp16{tag} x {k_seeds} seeds (ensemble)", l2, ens, keep, role))
    df, best, inc, replaces = _choose(pd.DataFrame(rows))
    singles = df[(df.role == "single seed") & (df.features == best.features) & (df.l2 == best.l2)
                 & (df.model.str.contains("context") == args.context)]
    verdict = (f"Best ensemble: {best.features} features, l2 {best.l2:g}: four-set F "
               f"{best.validation_f_4sets:.4f} against the incumbent's {inc.validation_f_4sets:.4f} "
               f"({best.validation_f_4sets - inc.validation_f_4sets:+.4f}; the declared margin {MARGIN}): "
               + ("it replaces the incumbent chooser." if replaces else "the incumbent stays.")
               + f" Its {k_seeds} single seeds: {singles.validation_f_4sets.min():.4f}-"
               f"{singles.validation_f_4sets.max():.4f} (mean {singles.validation_f_4sets.mean():.4f}).")
    if args.write and replaces:
        write_candidate(folder, Path(args.write), fitted[(best.features, best.l2)], best, inc,
                        df[df.model == "none (HMM alone)"].iloc[0], len(xs), len(train_raw), len(val),
                        sets, commit, clean, t0, chosen_by=(
                            f"highest validation F (the mean of the four validation sets' means) over the "
                            f"{k_seeds}-seed ensembles of mlp16{' with the set context' if args.context else ''} "
                            f"at {{shipped, bar}} features x {MLP_L2_GRID}; it replaces the incumbent only "
                            f"when {MARGIN} higher (docs/beat_tracking.md, {'v12' if args.context else 'v10'})"))
    _write_table(Path(args.out), df,
        f"Offline level choosers for the model in `{_shown(folder)}`"
        f" (recipe {'v12' if args.context else 'v10'}'s study, docs/beat_tracking.md): {k_seeds}-seed "
        f"ensembles of the 16-unit MLP chooser (`meter.ensemble`)"
        + (", the candidates reading each feature's difference from its candidate set's mean as well "
           "(`+ context`, `MeterChooser.context`; the plain ensembles of the same seeds are v10's "
           "candidates, references here)" if args.context else "")
        + f", fit on the training split ({len(xs)} labelled candidate sets of "
        f"{len(train_raw)} examples) and scored on validation data only ({len(val)} examples, four sets; "
        "`validation_f_4sets` is the mean of the four sets' means). `single seed` rows are the "
        "ensembles' members, reported and never candidates. "
        + provenance(commit, clean, t0) + " Rule (declared in docs/beat_tracking.md before any "
        f"{'context chooser' if args.context else 'ensemble'} was fit): the best ensemble replaces the incumbent when it exceeds it by at least "
        f"{MARGIN}. " + verdict)
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
