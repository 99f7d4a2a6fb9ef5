"""What the beat-tracking test set can resolve: bootstrap intervals over excerpts of the committed
per-excerpt scores (no tracker is run, no test excerpt is evaluated again).

Reads the per-excerpt tables notebooks 01 and 07 write (`results/tables/beat_tracking_per_track.csv`,
the validation sets' `beat_tracking_validation*_per_track.csv`, and
`rhythm_real_music_vs_truth_per_track.csv`) and writes `results/tables/beat_test_uncertainty.md`
(and .csv): each tracker's mean F-measure with its 95 % interval per set, the paired differences on
the test set, the test set against the test-like validation set, and the dance's share of excerpts
within 0.06 s with its Wilson interval, each beside the issue's goal.

    python tools/test_uncertainty.py [--out results/tables/beat_test_uncertainty.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402
from mw_lib.evaluation import uncertainty as u  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
PER_TRACK = ("beat_tracking_per_track.csv", "beat_tracking_validation_per_track.csv",
             "beat_tracking_validation_mix_per_track.csv",
             "beat_tracking_validation_second_source_per_track.csv")
TEST = "real music (test)"
TEST_LIKE = "dance validation"
GOAL_F = 0.85
GOAL_SHARE = 0.95
DANCE_TOL_S = 0.06
PAIRS = (("ours offline", "librosa default"), ("ours offline", "madmom offline"),
         ("ours online", "madmom online"), ("ours offline", "ours online"))


def _fmt(m, lo, hi) -> dict:
    return {"value": m, "ci95_low": lo, "ci95_high": hi}


def rows(per_track: pd.DataFrame, dance: pd.DataFrame) -> list[dict]:
    out = []
    for (s, tracker), g in per_track.groupby(["set", "tracker"], sort=False):
        m = u.bootstrap_mean_ci(g.f_measure)
        out.append({"what": "mean F", "set": s, "tracker": tracker, "n": len(g), **_fmt(*m),
                    "goal": GOAL_F if s == TEST and tracker.startswith("ours") else None})
    test = per_track[per_track.set == TEST].pivot(index="track", columns="tracker", values="f_measure")
    for a, b in PAIRS:
        if a in test and b in test:
            pair = test[[a, b]].dropna()
            out.append({"what": "paired F difference", "set": TEST, "tracker": f"{a} - {b}",
                        "n": len(pair), **_fmt(*u.paired_difference_ci(pair[a], pair[b]))})
    for tracker in ("ours offline", "ours online"):
        t = per_track[(per_track.set == TEST) & (per_track.tracker == tracker)].f_measure
        v = per_track[(per_track.set == TEST_LIKE) & (per_track.tracker == tracker)].f_measure
        if len(t) and len(v):
            out.append({"what": "F difference, test - test-like validation", "set": f"{TEST} - {TEST_LIKE}",
                        "tracker": tracker, "n": len(t) + len(v), **_fmt(*u.set_difference_ci(t, v))})
    ours = dance[dance.tracker == "ours"]
    k = int((ours.dt_max_s.fillna(float("inf")) <= DANCE_TOL_S).sum())
    out.append({"what": f"dance: share of excerpts with dt_max <= {DANCE_TOL_S} s (Wilson)", "set": TEST,
                "tracker": "ours", "n": len(ours), **_fmt(*u.wilson_interval(k, len(ours))),
                "goal": GOAL_SHARE})
    cov = ours.truth_coverage.dropna()
    out.append({"what": "dance: mean share of true beats with a footfall within 0.06 s", "set": TEST,
                "tracker": "ours", "n": len(cov), **_fmt(*u.bootstrap_mean_ci(cov))})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(TABLES / "beat_test_uncertainty.md"))
    args = parser.parse_args(argv)
    per_track = pd.concat([pd.read_csv(TABLES / f) for f in PER_TRACK], ignore_index=True)
    dance = pd.read_csv(TABLES / "rhythm_real_music_vs_truth_per_track.csv")
    df = pd.DataFrame(rows(per_track, dance))
    out = Path(args.out)
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.write_text(
        "What the test set can resolve: 95 % percentile-bootstrap intervals over excerpts "
        f"({u.N_RESAMPLES} resamples, seed 0; `mw_lib.evaluation.uncertainty`) of the committed "
        "per-excerpt scores of notebooks 01 and 07 (no tracker was run for this table), and the "
        "Wilson interval of the dance's share of excerpts within 0.06 s of the true beats. `goal`: "
        "the issue's target. Paired differences resample the same test excerpts for both trackers; "
        "the test against the test-like validation set resamples each set on its own. "
        f"`python tools/test_uncertainty.py`.\n\n" + df.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(df.to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
