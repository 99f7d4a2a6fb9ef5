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


def main(argv=None) -> int:
    import pandas as pd

    from meter_features import (MARGIN, MLP_L2_GRID, SEED_CHECK, _choose, _shown, _write_table,
                                cached_candidates, with_bar_features)

    from mw_lib.music import beatdata, meter, meter_hidden
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import load_meter
    from mw_lib.music.train_beats import METER_L2_GRID, _git_commit, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--n-train", type=int, default=2280)
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_meter_hidden.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    folder, cache = Path(args.folder), Path(args.cache)
    commit, clean = _git_commit()

    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    val_raw = cached_candidates(folder, cache, "val", val, args.workers)
    train = beatdata.build_split("train", args.n_train, progress=False)
    train_raw = cached_candidates(folder, cache, f"train{args.n_train}", train, args.workers)

    def hidden_of(examples, raws, name):
        jobs = [(folder, ex["mel"], [c["beats_f"] for c in r["cands"]]) for ex, r in zip(examples, raws)]
        return _pool_map(hidden_raw, jobs, args.workers, f"hidden features ({name})", True)

    train_h, val_h = hidden_of(train, train_raw, "train"), hidden_of(val, val_raw, "val")
    del train
    print(f"features in {time.perf_counter() - t0:.0f} s", flush=True)
    train_sets, val_sets = with_bar_features(train_raw), with_bar_features(val_raw)
    pool = np.concatenate([np.stack(h) for h in train_h if h])
    pool = pool[np.all(np.isfinite(pool), axis=1)]
    projections = {n: meter_hidden.fit_projection(pool, n) for n in N_GRID}

    def augmented(sets, hs, proj):
        return [[{**c, "features": np.concatenate([c["features"], np.nan_to_num(proj(h))])}
                 for c, h in zip(cands, hrows)] for cands, hrows in zip(sets, hs)]

    sets = list(set_means(np.zeros(len(val)), val))

    def row(name, model, l2, vsets, pick):
        f = np.array([cands[pick(cands)]["f"] if cands else 0.0 for cands in vsets])
        return {"features": name, "model": model, "l2": l2,
                "validation_f_4sets": set_balanced_mean(f, val),
                **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}}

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
    print({k: rows[-1][k] for k in ("model", "validation_f_4sets")}, flush=True)
    data = {}
    for n, proj in projections.items():
        tr, va = augmented(train_sets, train_h, proj), augmented(val_sets, val_h, proj)
        xs, ys = meter.labelled(tr)
        names = base_names + meter_hidden.names(n)
        data[n] = (xs, ys, va, names)
        for model, grid, fit in (("linear", METER_L2_GRID, meter.fit), ("mlp16", MLP_L2_GRID, meter.fit_mlp)):
            for l2 in grid:
                ch = fit(xs, ys, l2, features=names)
                rows.append({**row(f"bar + hidden{n}", model, l2, va,
                                   lambda c, ch=ch: int(np.argmax(ch.scores(c)))), "role": "candidate"})
                print({k: rows[-1][k] for k in ("features", "model", "l2", "validation_f_4sets")}, flush=True)
    mlps = [r for r in rows if r["role"] == "candidate" and r["model"] == "mlp16"]
    best_mlp = max(mlps, key=lambda r: r["validation_f_4sets"])
    n_best = int(best_mlp["features"].removeprefix("bar + hidden"))
    xs, ys, va, names = data[n_best]
    for seed in SEED_CHECK:
        ch = meter.fit_mlp(xs, ys, best_mlp["l2"], features=names, seed=seed)
        rows.append({**row(best_mlp["features"], f"mlp16, seed {seed}", best_mlp["l2"], va,
                           lambda c, ch=ch: int(np.argmax(ch.scores(c)))), "role": "seed check"})
        print({k: rows[-1][k] for k in ("features", "model", "validation_f_4sets")}, flush=True)
    df, best, inc, replaces = _choose(pd.DataFrame(rows))
    verdict = (f"Best candidate: {best.features}, {best.model}, l2 {best.l2}: four-set F "
               f"{best.validation_f_4sets:.4f} against the shipped chooser's {inc.validation_f_4sets:.4f} "
               f"({best.validation_f_4sets - inc.validation_f_4sets:+.4f}; the declared margin {MARGIN}): "
               + ("it replaces the shipped chooser." if replaces else "the shipped chooser stays."))
    _write_table(Path(args.out), df,
        f"Offline metrical-level choosers with the hidden-state features of `mw_lib.music.meter_hidden` "
        f"(recipe v15) for the model in `{_shown(folder)}`, fit on the training split ({len(xs)} "
        f"labelled candidate sets of {len(train_raw)} examples; the principal components fit on its "
        f"{len(pool)} candidates) and scored on validation data only ({len(val)} examples, four sets; "
        "`validation_f_4sets` is the mean of the four sets' means). `bar + hiddenN`: v9's features and "
        "the first N components; `mlp16` a 16-unit tanh layer (seed 0). The `reference` and `seed check` "
        f"rows are no candidates. `python {' '.join(sys.argv)}`, commit {commit[:7]}"
        f"{'' if clean else ' + local changes'}, {(time.perf_counter() - t0) / 60:.0f} min. Rule "
        "(declared in docs/beat_tracking.md before any of these was fit): the candidate with the highest "
        f"four-set F replaces the shipped chooser when it exceeds it by at least {MARGIN}. " + verdict)
    print(df.to_string())
    print(verdict)
    return 0


if __name__ == "__main__":
    sys.exit(main())
