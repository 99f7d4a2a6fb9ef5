"""Where the right beat sits among the metrical levels, on validation data only, and whether the
levels 3:4 and 4:3 would raise the ceiling of the level choosers (`mw_lib.music.meter_ablation`,
`level_rows`, `best_level_shares`). Writes results/tables/beat_meter_levels.{csv,md}.

    python tools/meter_levels.py [--workers 2] [--out results/tables/beat_meter_levels.md]

A diagnosis before a refit: nothing here is shipped. About 5 minutes on the 2 cores with the
validation feature cache built (built on first use from the manifests).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata, meter_ablation as ab
    from mw_lib.music.neural import CHECKPOINT_DIR, load_meter
    from mw_lib.music.train_beats import (_git_commit, _offline_candidate_sets,
                                          _online_candidate_sets, _pool_map)

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_meter_levels.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    val = beatdata.validation_examples(progress=False)
    rows, shares = [], []
    for variant, worker in (("offline", _offline_candidate_sets), ("online", _online_candidate_sets)):
        folder = CHECKPOINT_DIR / variant
        per_example = _pool_map(worker, [(folder, ex["mel"], ex["beats"], ab.EXTENDED_RATIOS)
                                         for ex in val], args.workers,
                                f"{variant} candidates (validation)", True)
        # Online: one candidate set per window, each counted under its example's set.
        sets = [s for per in per_example for s in per]
        owners = [ex for ex, per in zip(val, per_example) for _ in per]
        rows += ab.level_rows(load_meter(variant), sets, owners, variant)
        shares += [{"part": variant, **r}
                   for r in ab.best_level_shares(sets, [ab.tune_type(ex["id"]) for ex in owners])]
    df, sh = pd.DataFrame(rows), pd.DataFrame(shares).fillna(0.0)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    sh.to_csv(out.with_name(out.stem + "_shares.csv"), index=False)
    cols = ["part", "levels", "pick", "validation_f", "validation_f_validation_split",
            "validation_f_dance_validation"]
    out.with_suffix(".md").write_text(
        "Metrical levels on validation data only "
        f"({len(val)} examples: the split and the test-like dance tunes; `validation_f` is the mean "
        "of the two sets' means; online, every 8-s window of the causal activation is one "
        "candidate set, scored over the window). `chooser` is the shipped chooser, not refit for "
        "the added levels; `oracle` is the best candidate, a ceiling no chooser reaches "
        "(`mw_lib.music.meter_ablation.level_rows`, `python tools/meter_levels.py`, "
        f"commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min). Nothing here is shipped.\n\n"
        + df[cols].to_markdown(index=False, floatfmt=".4f")
        + "\n\nShare of candidate sets whose best candidate is at each level (ratio to the free "
          "decode's tempo), by tune type (`split`: the validation split):\n\n"
        + sh.to_markdown(index=False, floatfmt=".2f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
