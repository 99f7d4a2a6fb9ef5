"""Recipe v15 (docs/beat_tracking.md): the offline beat network's hidden state as evidence for the
metrical-level chooser, judged on validation data only.

Candidates: the shipped chooser's features (`meter.FEATURES` + `meter_bar.BAR_FEATURES`, v9's) with
the first N principal components of `meter_hidden.raw_features` after them (N in N_GRID; the
components fit on the training split's candidates), each fit on the training split as v9's
choosers were (linear over `train_beats.METER_L2_GRID`, a 16-unit MLP over MLP_L2_GRID, seed 0),
scored on the four validation sets (`validation_f_4sets`, the mean of the four sets' means). The
shipped chooser is the incumbent; v9's configuration refit here and the best MLP refit with seeds
1 and 2 are reported, never candidates. Rule (declared before any of these was fit): the best
candidate replaces the shipped chooser only if its four-set F is at least MARGIN (0.01) higher.
Writes --out (.md and .csv) and, with --write FOLDER when the rule is met, a candidate folder.

    python tools/meter_hidden.py [--folder results/checkpoints/beat_tracker/offline] [--workers 1]

Uses the candidate caches of tools/meter_features.py (scratch/meter_features, built there when
absent: 19 min); the hidden states are computed here from the examples' frames (2-3 min).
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

N_GRID = (8, 24)


def hidden_raw(job) -> list[np.ndarray]:
    """Worker: the raw hidden features (candidates, 3 C) of one example, job (folder, mel,
    candidate beat frames)."""
    from mw_lib.music import meter_hidden
    from mw_lib.music.neural import load_model

    folder, mel, beats = job
    z = meter_hidden.standardized(load_model("offline", folder).hidden(mel.astype(np.float32)))
    return [meter_hidden.raw_features(b, z) for b in beats]


def load_study_data(folder: Path, cache: Path, n_train: int, workers: int):
    """(validation examples, their cached candidate sets, training examples, theirs): the
    candidate caches of tools/meter_features.py (built there when absent)."""
    from meter_features import cached_candidates

    from mw_lib.music import beatdata

    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    val_raw = cached_candidates(folder, cache, "val", val, workers)
    train = beatdata.build_split("train", n_train, progress=False)
    train_raw = cached_candidates(folder, cache, f"train{n_train}", train, workers)
    return val, val_raw, train, train_raw


def added_feature_study(folder: Path, val, val_raw, train_raw, variants: dict, out: Path,
                        what: str, command: str, t0: float) -> int:
    """The declared rule for features added to v9's chooser: for each variant {label: (names, train
    rows, validation rows)} (rows: per example, per candidate, the added values), choosers fit on the
    training split with v9's features and the added ones after them (linear over
    train_beats.METER_L2_GRID, mlp16 over MLP_L2_GRID, seed 0), scored on the four validation sets
    beside the shipped chooser (the incumbent), v9's configuration refit (a reference) and the
    best MLP refit with SEED_CHECK seeds; the best candidate replaces the shipped chooser only when
    at least MARGIN higher. Writes out (.md and .csv); returns 0."""
    import pandas as pd

    from meter_features import MARGIN, MLP_L2_GRID, SEED_CHECK, _choose, _shown, _write_table, with_bar_features

    from mw_lib.music import meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import load_meter
    from mw_lib.music.train_beats import METER_L2_GRID, _git_commit

    commit, clean = _git_commit()
    train_sets, val_sets = with_bar_features(train_raw), with_bar_features(val_raw)

    def augmented(sets, extra):
        return [[{**c, "features": np.concatenate([c["features"], np.nan_to_num(e)])}
                 for c, e in zip(cands, rows)] for cands, rows in zip(sets, extra)]

    def row(name, model, l2, vsets, pick):
        f = np.array([cands[pick(cands)]["f"] if cands else 0.0 for cands in vsets])
        return {"features": name, "model": model, "l2": l2,
                "validation_f_4sets": set_balanced_mean(f, val),
                **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}}

    def show(r):
        print({k: r[k] for k in ("features", "model", "l2", "validation_f_4sets")}, flush=True)

    shipped = load_meter("offline", folder)
    base_names = meter.EXTENDED_FEATURES
    if tuple(shipped.features) != base_names:
        raise SystemExit(f"the incumbent chooser in {folder} reads {shipped.features[:3]}...; this "
                         "study adds to v9's features (meter.EXTENDED_FEATURES)")
    rows = [{**row("-", "oracle (best candidate)", None, val_sets,
                   lambda c: int(np.argmax([x["f"] for x in c]))), "role": "bound"},
            {**row("bar", "mlp16 (incumbent meter.json)", shipped.l2, val_sets,
                   lambda c: int(np.argmax(shipped.scores(c)))), "role": "incumbent"}]
    xs0, ys0 = meter.labelled(train_sets)
    ref = meter.fit_mlp(xs0, ys0, shipped.l2, features=base_names)
    rows.append({**row("bar", "mlp16, v9's configuration refit", shipped.l2, val_sets,
                       lambda c: int(np.argmax(ref.scores(c)))), "role": "reference"})
    show(rows[-1])
    data = {}
    for label, (added, train_extra, val_extra) in variants.items():
        tr, va = augmented(train_sets, train_extra), augmented(val_sets, val_extra)
        xs, ys = meter.labelled(tr)
        names = base_names + tuple(added)
        data[label] = (xs, ys, va, names)
        for model, grid, fit in (("linear", METER_L2_GRID, meter.fit), ("mlp16", MLP_L2_GRID, meter.fit_mlp)):
            for l2 in grid:
                ch = fit(xs, ys, l2, features=names)
                rows.append({**row(label, model, l2, va, lambda c, ch=ch: int(np.argmax(ch.scores(c)))),
                             "role": "candidate"})
                show(rows[-1])
    mlps = [r for r in rows if r["role"] == "candidate" and r["model"] == "mlp16"]
    best_mlp = max(mlps, key=lambda r: r["validation_f_4sets"])
    xs, ys, va, names = data[best_mlp["features"]]
    for seed in SEED_CHECK:
        ch = meter.fit_mlp(xs, ys, best_mlp["l2"], features=names, seed=seed)
        rows.append({**row(best_mlp["features"], f"mlp16, seed {seed}", best_mlp["l2"], va,
                           lambda c, ch=ch: int(np.argmax(ch.scores(c)))), "role": "seed check"})
        show(rows[-1])
    df, best, inc, replaces = _choose(pd.DataFrame(rows))
    verdict = (f"Best candidate: {best.features}, {best.model}, l2 {best.l2}: four-set F "
               f"{best.validation_f_4sets:.4f} against the shipped chooser's {inc.validation_f_4sets:.4f} "
               f"({best.validation_f_4sets - inc.validation_f_4sets:+.4f}; the declared margin {MARGIN}): "
               + ("it replaces the shipped chooser." if replaces else "the shipped chooser stays."))
    _write_table(Path(out), df,
        f"Offline metrical-level choosers with {what} for the model in `{_shown(folder)}`, fit on the "
        f"training split ({len(xs)} labelled candidate sets of {len(train_raw)} examples) and scored on "
        f"validation data only ({len(val)} examples, four sets; `validation_f_4sets` is the mean of the "
        "four sets' means); `mlp16` a 16-unit tanh layer (seed 0). The `reference` and `seed check` "
        f"rows are no candidates. `{command}`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min. Rule (declared in docs/beat_tracking.md before any "
        "of these was fit): the candidate with the highest four-set F replaces the shipped chooser when "
        f"it exceeds it by at least {MARGIN}. " + verdict)
    print(df.to_string())
    print(verdict)
    return 0


def study_parser(doc: str) -> argparse.ArgumentParser:
    """The arguments every added-feature study takes: --folder (the offline model), --workers,
    --n-train, --cache (the candidate caches of tools/meter_features.py)."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--n-train", type=int, default=2280)
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    return parser


def main(argv=None) -> int:
    from mw_lib.music import meter_hidden
    from mw_lib.music.train_beats import _pool_map

    parser = study_parser(__doc__)
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_meter_hidden.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    folder = Path(args.folder)
    val, val_raw, train, train_raw = load_study_data(folder, Path(args.cache), args.n_train, args.workers)

    def hidden_of(examples, raws, name):
        jobs = [(folder, ex["mel"], [c["beats_f"] for c in r["cands"]]) for ex, r in zip(examples, raws)]
        return _pool_map(hidden_raw, jobs, args.workers, f"hidden features ({name})", True)

    train_h, val_h = hidden_of(train, train_raw, "train"), hidden_of(val, val_raw, "val")
    del train
    print(f"features in {time.perf_counter() - t0:.0f} s", flush=True)
    pool = np.concatenate([np.stack(h) for h in train_h if h])
    pool = pool[np.all(np.isfinite(pool), axis=1)]
    variants = {}
    for n in N_GRID:
        proj = meter_hidden.fit_projection(pool, n)
        variants[f"bar + hidden{n}"] = (meter_hidden.names(n), [[proj(h) for h in rows] for rows in train_h],
                                        [[proj(h) for h in rows] for rows in val_h])
    return added_feature_study(
        folder, val, val_raw, train_raw, variants, Path(args.out),
        f"the hidden-state features of `mw_lib.music.meter_hidden` (recipe v15; `bar + hiddenN`: v9's "
        f"features and the first N principal components, fit on the training split's {len(pool)} "
        "candidates)", f"python {' '.join(sys.argv)}", t0)


if __name__ == "__main__":
    sys.exit(main())
