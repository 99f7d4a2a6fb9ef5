"""How the online metrical-level check acts on its chooser's picks (`meter.OnlineCheck`: window
length, the two-in-a-row rule or evidence summed over checks), measured on validation data only
with the shipped online model and chooser (`mw_lib.music.meter_ablation.online_check_f`). Writes
results/tables/beat_online_check.{csv,md}.

    python tools/online_level_check.py [--out results/tables/beat_online_check.md] [--smoke]

A selection table: the row with the highest validation F is the candidate to ship
(`tools/online_level_check.py --ship` writes its OnlineCheck into the shipped online meter.json;
the rule and the data are recorded there). About 1 minute per check on one core with the
validation feature cache built (built on first use from the manifests).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402

COLS = ["change", "validation_f", "validation_f_validation_split", "validation_f_dance_validation",
        "share_f_ge_0.8"]


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata, meter_ablation as ab
    from mw_lib.music.neural import CHECKPOINT_DIR, load_meter
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_online_check.md"))
    parser.add_argument("--smoke", action="store_true",
                        help="4 validation examples and 3 checks, into --out (a scratch path)")
    parser.add_argument("--ship", action="store_true",
                        help="write the best row's OnlineCheck into the shipped online meter.json")
    args = parser.parse_args(argv)
    if args.smoke and args.ship:
        parser.error("--smoke --ship: a smoke run never writes the shipped chooser")
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    val = beatdata.validation_examples(progress=False)
    checks = ab.online_checks()
    if args.smoke:
        val = val[:2] + val[-2:]
        checks = dict(list(checks.items())[:2] + list(checks.items())[-1:])
    folder = CHECKPOINT_DIR / "online"
    chooser = load_meter("online")
    if chooser is None:
        raise SystemExit(f"{folder} has no meter.json: there is no online chooser to check")
    per = ab.online_check_f(folder, val, chooser, checks)
    rows = ab.online_check_rows(per, checks, val)
    df = pd.DataFrame(rows)
    best = df.loc[df["validation_f"].idxmax()]
    df["chosen"] = df["change"] == best["change"]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    minutes = (time.perf_counter() - t0) / 60
    out.with_suffix(".md").write_text(
        "The online metrical-level check (`meter.OnlineCheck`, `neural.LevelCorrector`) with the "
        "shipped online model and chooser (fit on 8-s windows, not refit), on validation data only "
        f"({len(val)} examples: the split and the test-like dance tunes; `validation_f` is the mean "
        "of the two sets' means; `share_f_ge_0.8`: examples at F >= 0.8). The first row is the rule "
        "the chooser was shipped with; `chosen` is the highest validation F "
        f"(`python tools/online_level_check.py`, commit {commit[:7]}"
        f"{'' if clean else ' + local changes'}, {minutes:.0f} min).\n\n"
        + df[COLS + ["chosen"]].to_markdown(index=False, floatfmt=".4f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    if args.ship:
        check = checks[best["change"]]
        path = folder / "meter.json"
        d = json.loads(path.read_text())
        d["online_check"] = dataclasses.asdict(check)
        d["online_check_selection"] = {
            "chosen": best["change"], "validation_f": float(best["validation_f"]),
            "validation_f_shipped_rule": float(df.iloc[0]["validation_f"]),
            "rule": "highest validation F (the mean of the two validation sets' means) over the "
                    "checks of meter_ablation.online_checks, the chooser's weights unchanged",
            "data": "validation split and dance validation (beatdata.validation_examples); never "
                    "the test set",
            "table": str(out.with_suffix(".md").relative_to(REPO_ROOT)),
            "command": "python tools/online_level_check.py --ship",
            "git_commit": commit, "git_clean": clean, "wall_clock_s": round(60 * minutes, 1)}
        path.write_text(json.dumps(d, indent=1))
        print(f"shipped {best['change']} into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
