"""What the metrical-level choosers are fit on, judged on validation data only: subsets of the
training split (`mw_lib.music.meter_ablation.TRAINING_SUBSETS`) x level sets x the L2 grid,
each scored on the three validation sets (the split, the test-like dance tunes and the meter-mix
tunes; `validation_f` is the mean of the three sets' means, `validation_f_2sets` the two-set
mean the shipped choosers were chosen by). Writes results/tables/beat_meter_refit.{csv,md}.

    python tools/meter_refit.py [--workers 2] [--part offline|online|both] [--cache DIR]

The offline part scores every (subset, levels, L2); the online part refits the online chooser on
the online windows of the subsets named by --online-subsets and scores the forward filter with
the level check on every validation example. Candidate sets are cached under --cache (default
scratch/meter_refit, git-ignored), keyed by the model folder's weights. Nothing is shipped.
"""

from __future__ import annotations

import argparse
import hashlib
import pickle
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402


def _cached(path: Path, compute):
    if path.exists():
        return pickle.loads(path.read_bytes())
    value = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(value))
    return value


def _weights_key(folder: Path) -> str:
    """A short hash of the model's weights: the one network's weights.npz, or every member's of an
    ensemble (ensemble.json and members/NAME/weights.npz), so the cache follows the weights."""
    files = sorted(folder.glob("members/*/weights.npz")) or [folder / "weights.npz"]
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.read_bytes())
    return digest.hexdigest()[:12]


def _two_set_mean(f, examples) -> float:
    from mw_lib.music.beatdata import MIX_VALIDATION_SET, set_balanced_mean

    keep = [i for i, ex in enumerate(examples) if ex["set"] != MIX_VALIDATION_SET]
    return set_balanced_mean(np.asarray(f)[keep], [examples[i] for i in keep])


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata, meter_ablation as ab
    from mw_lib.music.neural import CHECKPOINT_DIR, load_meter
    from mw_lib.music.train_beats import (_git_commit, _offline_candidate_sets,
                                          _online_candidate_sets, _online_f, _pool_map)

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--part", choices=("offline", "online", "both"), default="both")
    parser.add_argument("--online-subsets", nargs="*", default=None,
                        help="training subsets refit online (default: the shipped one and the "
                             "best offline subset)")
    parser.add_argument("--online-l2", nargs="*", type=float, default=[1e-4, 1e-3, 1e-2])
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_refit"))
    parser.add_argument("--n-train", type=int, default=None,
                        help="training examples the choosers are fit on (default: the shipped "
                             "models' 2040, recipe v5; 2280 adds v6's cut-time dance segment)")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_meter_refit.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    cache = Path(args.cache)
    from mw_lib.music.train_beats import BeatTrainConfig

    # The shipped models' training split (recipe v5: its first 2040 examples) unless --n-train.
    n_train = args.n_train or BeatTrainConfig().n_train
    train = beatdata.build_split("train", n_train, progress=False)
    val = beatdata.validation_examples(progress=False, n_mix=None)
    meters = ab.dance_meters([ex["recipe"] for ex in train])
    groups = [ab.training_group(ex["recipe"], i, meters) for i, ex in enumerate(train)]
    out = Path(args.out)
    rows = []
    if out.with_suffix(".csv").exists():  # a part not re-run keeps its rows
        old = pd.read_csv(out.with_suffix(".csv"))
        rows = [r for r in old.to_dict("records")
                if args.part == "both" or r["part"] != args.part]
    offline_best = None
    for variant, worker in (("offline", _offline_candidate_sets), ("online", _online_candidate_sets)):
        if args.part not in (variant, "both"):
            continue
        folder = CHECKPOINT_DIR / variant
        key = _weights_key(folder)

        def sets_of(examples, name):
            per = _pool_map(worker, [(folder, ex["mel"], ex["beats"], ab.EXTENDED_RATIOS)
                                     for ex in examples], args.workers,
                            f"{variant} candidates ({name})", True)
            return per

        # The first 2040 examples' sets are cached once; examples beyond them separately.
        n0 = min(n_train, BeatTrainConfig().n_train)
        train_per = _cached(cache / f"{variant}_train_{key}.pkl", lambda: sets_of(train[:n0], "training"))
        if n_train > n0:
            train_per = train_per + _cached(cache / f"{variant}_train_{key}_{n0}-{n_train}.pkl",
                                            lambda: sets_of(train[n0:], "training, added"))
        if variant == "offline":
            val_per = _cached(cache / f"{variant}_val_{key}.pkl", lambda: sets_of(val, "validation"))
            part_rows, _ = ab.subset_rows([s for per in train_per for s in per], groups,
                                          [per[0] for per in val_per], val,
                                          reference=load_meter("offline"))
            f_cols = [c for c in part_rows[0] if c.startswith("validation_f_")]
            for r in part_rows:
                sets = {c: r[c] for c in f_cols}
                r["validation_f_2sets"] = float(np.mean([sets["validation_f_validation_split"],
                                                         sets["validation_f_dance_validation"]]))
            rows = [r for r in rows if r["part"] != "offline"] + part_rows
            # Where the shipped chooser errs, by training group and validation tune type.
            shipped = load_meter("offline")
            grp = pd.DataFrame(
                [{"data": "training", **r} for r in ab.group_rows(
                    shipped, [per[0] for per in train_per], groups)]
                + [{"data": "validation", **r} for r in ab.group_rows(
                    shipped, [per[0] for per in val_per], [ab.validation_group(ex) for ex in val])])
            gpath = out.with_name(out.stem.replace("refit", "training_groups") + ".md")
            grp.to_csv(gpath.with_suffix(".csv"), index=False)
            gpath.write_text(
                "Where the shipped offline level chooser errs, by training group (the segment, or a "
                "dance tune's type and ABC meter: `C` is 4/4 and `C|` 2/2) and by validation tune "
                "type: `chooser_f` is the mean F of its pick, `oracle_f` of the best candidate, and "
                "`share_at_2x` / `share_at_half` the shares of examples where the pick is at twice / "
                "half the best candidate's tempo (`mw_lib.music.meter_ablation.group_rows`, "
                f"`python tools/meter_refit.py --part offline`, commit {commit[:7]}"
                f"{'' if clean else ' + local changes'}). Validation data and the training split "
                "only.\n\n" + grp.to_markdown(index=False, floatfmt=".3f") + "\n")
            fitted = [r for r in part_rows if r["training"] in ab.TRAINING_SUBSETS]
            offline_best = max(fitted, key=lambda r: r["validation_f"])["training"]
        else:
            from mw_lib.music import meter

            names = args.online_subsets
            if names is None:
                best = offline_best or next(
                    (r["training"] for r in sorted((r for r in rows if r["part"] == "offline"
                                                    and r["training"] in ab.TRAINING_SUBSETS),
                                                   key=lambda r: -r["validation_f"])), None)
                names = list(dict.fromkeys(["all", best] if best else ["all"]))
            win_groups = [g for g, per in zip(groups, train_per) for _ in per]
            win_sets = [s for per in train_per for s in per]

            def online_scores(chooser):
                return np.array(_pool_map(_online_f, [(folder, ex["mel"], ex["beats"], chooser)
                                                      for ex in val], args.workers,
                                          "online decode (validation)", True))

            from mw_lib.music.beatdata import set_balanced_mean, set_means

            def row(training, levels, l2, f, n_sets):
                r = {"part": "online", "training": training, "levels": levels, "l2": l2,
                     "n_train_sets": n_sets, "validation_f": set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}}
                r["validation_f_2sets"] = _two_set_mean(f, val)
                return r

            part_rows = [row("-", "HMM alone", np.nan, online_scores(None), 0),
                         row("shipped chooser", "shipped levels (meter.RATIOS)",
                             load_meter("online").l2, online_scores(load_meter("online")), 0)]
            for name in names:
                keep = ab.subset_keeps(name)
                xs, ys = meter.labelled([ab._within(s, meter.RATIOS)
                                         for s, g in zip(win_sets, win_groups) if keep(g)])
                for l2 in args.online_l2:
                    ch = meter.fit(xs, ys, l2)
                    part_rows.append(row(name, "shipped levels (meter.RATIOS)", l2,
                                         online_scores(ch), len(xs)))
            rows = [r for r in rows if r["part"] != "online"] + part_rows
    df = pd.DataFrame(rows)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    cols = ["part", "training", "levels", "l2", "n_train_sets", "validation_f", "validation_f_2sets",
            "validation_f_validation_split", "validation_f_dance_validation",
            "validation_f_meter-mix_validation"]
    out.with_suffix(".md").write_text(
        "What the metrical-level choosers are fit on, on validation data only "
        f"({len(val)} examples: the split, the test-like dance tunes and the meter-mix tunes; "
        "`validation_f` is the mean of the three sets' means, `validation_f_2sets` the mean of the "
        "first two, the rule the shipped choosers were chosen by). Each row is fit on the named "
        f"subset of the first {n_train} examples of the training split ("
        + ("recipe v5's, the shipped models'" if n_train == BeatTrainConfig().n_train else
           "recipe v5's 2040 and v6's cut-time dance segment, with the shipped v5 networks")
        + "), "
        "(the subsets, `mw_lib.music.meter_ablation.TRAINING_SUBSETS`: "
        + "; ".join(f"`{k}`: {d}" for k, (_, d) in ab.TRAINING_SUBSETS.items()) + ") "
        "with the given levels and L2 strength; offline it is scored by the level it picks, "
        "online by the forward filter with the level check (`python tools/meter_refit.py`, "
        f"commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min).\n\n"
        + df[[c for c in cols if c in df]].to_markdown(index=False, floatfmt=".4f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
