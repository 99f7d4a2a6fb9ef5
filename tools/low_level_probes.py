"""Low-level recipe probes on validation frequencies only: each run's checkpoints scored at
1.25, 1.4, 1.6, 1.75, 2.25, ..., 3.75 Hz (`low_level.VALIDATION_FREQS_SLOW_BAND_HZ`), the best
per run in one table (`mw_lib.training.low_level_selection.probe_rows`).

    python tools/low_level_probes.py NAME=RUN_FOLDER [NAME=RUN_FOLDER ...] [--out results/tables/low_level_probes.md]

Rows of probes already in the table and not given are kept (the table grows probe by probe); the
run folders are the `python -m mw_lib train-low` outputs whose sidecar records the command. About
20 s per checkpoint on the 2 cores.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.training.low_level_selection import probe_rows

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="NAME=RUN_FOLDER")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/low_level_probes.md"))
    args = parser.parse_args(argv)
    runs = {}
    for spec in args.runs:
        name, sep, folder = spec.partition("=")
        if not sep or not (Path(folder) / "policy.json").exists():
            parser.error(f"{spec!r}: expected NAME=RUN_FOLDER with a finished run (policy.json) in it")
        runs[name] = folder
    new = pd.DataFrame(probe_rows(runs))
    out = Path(args.out)
    csv = out.with_suffix(".csv")
    if csv.exists():
        old = pd.read_csv(csv, keep_default_na=False)
        new = pd.concat([old[~old["probe"].isin(new["probe"])], new], ignore_index=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    new.to_csv(csv, index=False)
    out.with_suffix(".md").write_text(
        "Low-level recipe probes (issue 18: the extra RF step of slow gaits), on validation "
        "frequencies only: every checkpoint of each run scored by `low_level.validation_score` "
        "(worst |mean deviation| + 1 per fall + speed error summed; 12 s, the first 3 s left out, "
        "v = 0.8 m/s) at 1.25, 1.4, 1.6, 1.75, 2.25, 2.75, 3.25 and 3.75 Hz, the best checkpoint's "
        "row shown; `changes` are the run's flags beyond the default recipe (128 x 64, 8 M steps "
        "unless said); a `shipped_*` row scores a shipped folder's one policy (its checkpoint was chosen "
        "at 1.25, 1.75, ..., 3.75 Hz). `python tools/low_level_probes.py NAME=RUN ...`.\n\n"
        + new.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
