"""Measures changes to the shipped metrical-level choosers on validation data only
(`mw_lib.music.meter_ablation`) and writes results/tables/beat_meter_ablation.{csv,md}.

    python tools/meter_ablation.py [--workers 2] [--out results/tables/beat_meter_ablation.md]

About 2 minutes offline and 4 per online variant on the 2 cores; needs the validation feature
cache (built on first use from the manifests).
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
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import CHECKPOINT_DIR, load_meter
    from mw_lib.music.train_beats import (_git_commit, _offline_candidate_sets, _online_f,
                                          _pool_map)

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_meter_ablation.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    val = beatdata.validation_examples(progress=False)
    off, on = load_meter("offline"), load_meter("online")
    folder = CHECKPOINT_DIR / "offline"
    sets = _pool_map(_offline_candidate_sets, [(folder, ex["mel"], ex["beats"]) for ex in val],
                     args.workers, "offline candidates (validation)", True)
    rows = ab.offline_grid(off, [s[0] for s in sets], val)
    folder = CHECKPOINT_DIR / "online"
    variants = {"shipped online chooser": on,
                "offline chooser's weights": ab.linear_chooser(ab.raw_weights(off)),
                "sum of both choosers' scores": ab.linear_chooser(ab.raw_weights(on) + ab.raw_weights(off))}
    for name, chooser in variants.items():
        f = _pool_map(_online_f, [(folder, ex["mel"], ex["beats"], chooser) for ex in val],
                      args.workers, f"online: {name}", True)
        rows.append({"part": "online", "change": name, "validation_f": set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}})
    df = pd.DataFrame(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    cols = ["part", "change", "validation_f", "validation_f_validation_split",
            "validation_f_dance_validation"]
    out.with_suffix(".md").write_text(
        "Changes to the shipped metrical-level choosers, on validation data only "
        f"({len(val)} examples: the split and the test-like dance tunes; `validation_f` is the mean "
        "of the two sets' means; `mw_lib.music.meter_ablation`, `python tools/meter_ablation.py`, "
        f"commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min). Offline, the first row (margin 0, no prior) is "
        "the shipped chooser; online, the shipped chooser is the first online row. Nothing here "
        "is shipped.\n\n" + df[cols].to_markdown(index=False, floatfmt=".4f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
