"""What kind of error the shipped online tracker still makes on the validation sets, and whether
the offline tracker gets those examples right: a diagnosis from notebook 01's committed
per-excerpt tables (no tracker is run; validation data only).

Each validation excerpt of notebook 01's three dance sets (the test-like, meter-mix and
second-source validation sets) falls in one kind by the online tracker's reported tempo and F:
'right' (F >= `GOOD_F`), 'phase' (tempo within `TEMPO_PCT` % of the true one, F < `GOOD_F`) or
'level' (tempo farther off). Beside each count: how many of those excerpts the offline tracker
scores F >= `GOOD_F` on (the most that offline decisions on the whole excerpt could give back).

    python tools/online_error_kinds.py [--tracker "ours online"]

Writes results/tables/beat_online_error_kinds.md (.csv).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
SETS = ("beat_tracking_validation_per_track.csv", "beat_tracking_validation_mix_per_track.csv",
        "beat_tracking_validation_second_source_per_track.csv")
GOOD_F = 0.8
TEMPO_PCT = 4.0


def error_kinds(per_track: pd.DataFrame, tracker: str, reference: str = "ours offline") -> pd.DataFrame:
    """Counts per set and kind ('right', 'phase', 'level') of `tracker`'s excerpts, with the
    number of them on which `reference` scores F >= GOOD_F."""
    mine = per_track[per_track.tracker == tracker].set_index(["set", "track"])
    ref = per_track[per_track.tracker == reference].set_index(["set", "track"]).f_measure
    if mine.empty:
        raise SystemExit(f"error: no rows of tracker {tracker!r} in the per-excerpt tables")
    kind = pd.Series("level", index=mine.index)
    kind[mine.tempo_error_pct.abs() < TEMPO_PCT] = "phase"
    kind[mine.f_measure >= GOOD_F] = "right"
    df = pd.DataFrame({"kind": kind, "reference_right": ref.reindex(mine.index) >= GOOD_F})
    out = (df.reset_index().groupby(["set", "kind"])
           .agg(excerpts=("track", "size"), reference_right=("reference_right", "sum")).reset_index())
    total = (df.reset_index().groupby("kind")
             .agg(excerpts=("track", "size"), reference_right=("reference_right", "sum")).reset_index())
    return pd.concat([out, total.assign(set="all three")], ignore_index=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracker", default="ours online", help="the tracker's name in the tables")
    args = parser.parse_args(argv)
    per_track = pd.concat([pd.read_csv(TABLES / f) for f in SETS], ignore_index=True)
    table = error_kinds(per_track, args.tracker)
    stem = TABLES / "beat_online_error_kinds"
    table.to_csv(stem.with_suffix(".csv"), index=False)
    stem.with_suffix(".md").write_text(
        f"The kinds of error of {args.tracker!r} on notebook 01's three dance validation sets (its committed "
        f"per-excerpt tables; `python tools/online_error_kinds.py`; validation data only): 'right' F >= {GOOD_F}, "
        f"'phase' tempo within {TEMPO_PCT:g} % of the true one and F < {GOOD_F}, 'level' tempo farther off. "
        f"`reference_right`: how many of them the offline tracker scores F >= {GOOD_F} on.\n\n"
        + table.to_markdown(index=False) + "\n")
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
