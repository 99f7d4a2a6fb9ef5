"""What the beat-tracking test set can resolve: bootstrap intervals over excerpts of the committed
per-excerpt scores (no tracker is run, no test excerpt is evaluated again).

Reads the per-excerpt tables notebooks 01 and 07 write (`results/tables/beat_tracking_per_track.csv`,
the validation sets' `beat_tracking_validation*_per_track.csv`, and
`rhythm_real_music_vs_truth_per_track.csv`) and writes `results/tables/beat_test_uncertainty.md`
(and .csv; the figure `results/figures/beat_test_uncertainty.png`): each tracker's mean F-measure with its 95 % interval per set, the paired differences on
the test set, the test set against the test-like validation set, and the dance's share of excerpts
within 0.06 s with its Wilson interval, each beside the issue's goal; the same for the extended test
set (`tools/extended_test.py`) and for all 120 test tunes when its tables exist.

    python tools/test_uncertainty.py [--out results/tables/beat_test_uncertainty.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402
from mw_lib.evaluation import uncertainty as u  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
PER_TRACK = ("beat_tracking_per_track.csv", "beat_tracking_validation_per_track.csv",
             "beat_tracking_validation_mix_per_track.csv",
             "beat_tracking_validation_second_source_per_track.csv",
             "beat_tracking_extended_per_track.csv",  # when tools/extended_test.py has run
             # v7 (the online tracker before v19, now 'ours online, causal TCN') on the extended set
             "beat_tracker_online_v7/beat_tracking_extended_per_track.csv")
DANCE = {"real music (test)": "rhythm_real_music_vs_truth_per_track.csv",
         "real music (extended test)": "rhythm_real_music_extended_vs_truth_per_track.csv"}
TEST = "real music (test)"
EXTENDED = "real music (extended test)"
COMBINED = "real music (test + extended, 120)"
TEST_LIKE = "dance validation"
GOAL_F = 0.85
GOAL_SHARE = 0.95
DANCE_TOL_S = 0.06
PAIRS = (("ours offline", "librosa default"), ("ours offline", "madmom offline"),
         ("ours online", "madmom online"), ("ours offline", "ours online"),
         ("ours online", "ours online, causal TCN"))  # the last: v19 against the tracker it replaced


def _fmt(m, lo, hi) -> dict:
    return {"value": m, "ci95_low": lo, "ci95_high": hi}


def _dance_rows(dance: pd.DataFrame, set_name: str) -> list[dict]:
    ours = dance[dance.tracker == "ours"]
    k = int((ours.dt_max_s.fillna(float("inf")) <= DANCE_TOL_S).sum())
    cov = ours.truth_coverage.dropna()
    return [{"what": f"dance: share of excerpts with dt_max <= {DANCE_TOL_S} s (Wilson)", "set": set_name,
             "tracker": "ours", "n": len(ours), **_fmt(*u.wilson_interval(k, len(ours))), "goal": GOAL_SHARE},
            {"what": "dance: mean share of true beats with a footfall within 0.06 s", "set": set_name,
             "tracker": "ours", "n": len(cov), **_fmt(*u.bootstrap_mean_ci(cov))}]


def rows(per_track: pd.DataFrame, dances: dict) -> list[dict]:
    """The table's rows: per_track (every set's per-excerpt scores, `evaluate.evaluate`'s columns)
    and dances {set: dance_against_truth's per-excerpt rows}."""
    test_sets = [s for s in (TEST, EXTENDED) if s in set(per_track.set)]
    if len(test_sets) == 2:
        both = per_track[per_track.set.isin(test_sets)]
        shared = set.intersection(*(set(both[both.set == s].tracker) for s in test_sets))
        per_track = pd.concat([per_track, both[both.tracker.isin(shared)].assign(set=COMBINED)],
                              ignore_index=True)
        dances = {**dances, COMBINED: pd.concat(list(dances.values()), ignore_index=True)}
    is_test = {TEST, EXTENDED, COMBINED}
    out = []
    for (s, tracker), g in per_track.groupby(["set", "tracker"], sort=False):
        m = u.bootstrap_mean_ci(g.f_measure)
        out.append({"what": "mean F", "set": s, "tracker": tracker, "n": len(g), **_fmt(*m),
                    "goal": GOAL_F if s in is_test and tracker.startswith("ours") else None})
    for s in [x for x in (TEST, EXTENDED, COMBINED) if x in set(per_track.set)]:
        scores = per_track[per_track.set == s].pivot(index="track", columns="tracker", values="f_measure")
        for a, b in PAIRS:
            if a in scores and b in scores:
                pair = scores[[a, b]].dropna()
                out.append({"what": "paired F difference", "set": s, "tracker": f"{a} - {b}",
                            "n": len(pair), **_fmt(*u.paired_difference_ci(pair[a], pair[b]))})
        for tracker in ("ours offline", "ours online"):
            t = per_track[(per_track.set == s) & (per_track.tracker == tracker)].f_measure
            v = per_track[(per_track.set == TEST_LIKE) & (per_track.tracker == tracker)].f_measure
            if len(t) and len(v):
                out.append({"what": "F difference, test - test-like validation", "set": f"{s} - {TEST_LIKE}",
                            "tracker": tracker, "n": len(t) + len(v), **_fmt(*u.set_difference_ci(t, v))})
    for s, dance in dances.items():
        out += _dance_rows(dance, s)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(TABLES / "beat_test_uncertainty.md"))
    args = parser.parse_args(argv)
    per_track = pd.concat([pd.read_csv(TABLES / f) for f in PER_TRACK if (TABLES / f).exists()],
                          ignore_index=True)
    dances = {s: pd.read_csv(TABLES / f) for s, f in DANCE.items() if (TABLES / f).exists()}
    df = pd.DataFrame(rows(per_track, dances))
    out = Path(args.out)
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.write_text(
        "What the test set can resolve: 95 % percentile-bootstrap intervals over excerpts "
        f"({u.N_RESAMPLES} resamples, seed 0; `mw_lib.evaluation.uncertainty`) of the committed "
        "per-excerpt scores of notebooks 01 and 07 (no tracker was run for this table), and the "
        "Wilson interval of the dance's share of excerpts within 0.06 s of the true beats. `goal`: "
        "the issue's target. Paired differences resample the same test excerpts for both trackers; "
        "the test against the test-like validation set resamples each set on its own. The extended "
        "test set (96 more of Ryan's tunes, `tools/extended_test.py`) and the 120 together appear "
        "when its tables exist. "
        f"`python tools/test_uncertainty.py`.\n\n" + df.to_markdown(index=False, floatfmt=".3f") + "\n")
    figure(df, REPO_ROOT / "results/figures/beat_test_uncertainty.png")
    print(df.to_string())
    return 0


def figure(df: pd.DataFrame, path: Path) -> None:
    """Mean F with its 95 % interval per tracker on each test set, and the dance's share within
    0.06 s, each beside the issue's goal (a forest plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = [x for x in (TEST, EXTENDED, COMBINED) if x in set(df.set)]
    trackers = ["ours offline", "ours online", "madmom offline", "madmom online", "librosa default"]
    f = df[(df.what == "mean F") & df.set.isin(sets) & df.tracker.isin(trackers)]
    share = df[df.what.str.startswith("dance: share") & df.set.isin(sets)]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [3, 1.4]})
    colours = dict(zip(sets, ("tab:blue", "tab:orange", "tab:green")))
    for j, s in enumerate(sets):
        g = f[f.set == s].set_index("tracker").reindex(trackers).dropna(subset=["value"])
        y = np.array([trackers.index(t) for t in g.index]) + (j - (len(sets) - 1) / 2) * 0.22
        ax.errorbar(g.value, y, xerr=[g.value - g.ci95_low, g.ci95_high - g.value], fmt="o", capsize=3,
                    color=colours[s], label=f"{s} (n = {int(g.n.iloc[0])})")
        h = share[share.set == s]
        bx.errorbar(h.value, [j], xerr=[h.value - h.ci95_low, h.ci95_high - h.value], fmt="o", capsize=3,
                    color=colours[s])
    ax.axvline(GOAL_F, color="k", ls="--", lw=1)
    ax.text(GOAL_F, len(trackers) - 0.6, f" goal {GOAL_F}", fontsize=8, va="bottom")
    ax.set_yticks(range(len(trackers)), trackers)
    ax.set_ylim(len(trackers) - 0.5, -0.5)
    ax.set_xlabel("mean beat F-measure (mir_eval, +-70 ms), 95 % bootstrap interval")
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=len(sets), fontsize=8,
               frameon=False)
    bx.axvline(GOAL_SHARE, color="k", ls="--", lw=1)
    bx.set_yticks(range(len(sets)), [s.replace("real music ", "").strip("()").replace(", 120", "")
                                     for s in sets], fontsize=8)
    bx.set_ylim(len(sets) - 0.5, -0.5)
    bx.set_xlim(0.4, 1.0)
    bx.set_xlabel(f"share of excerpts, dt_max <= {DANCE_TOL_S} s\n(Wilson 95 %; goal {GOAL_SHARE})")
    ax.set_title("Beat tracking on the test sets (Ryan's Mammoth tunes)", fontsize=10)
    bx.set_title("Dance against the true beats", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
