"""Whose is the predicted-G policies' frequency error at slow gaits, the estimator's or the
policy's? Each shipped seed of the predicted recipe at the slow-band validation frequencies
(never the six test ones), its oscillators fed G_pred and then G_sim, beside the estimator's
error (`mw_lib.evaluation.grf_sources.feedback_diagnosis`). Writes
results/tables/predicted_g_diagnosis.{csv,md}; about 1 minute per seed. With --policy NAME=FOLDER
(repeated) it runs those predicted-G policy folders instead and writes --table (a stem under
results/tables).

    python tools/predicted_g_diagnosis.py
    python tools/predicted_g_diagnosis.py --policy "seed 3=results/checkpoints/low_level_predicted_lead_s3" \
        --table predicted_g_diagnosis_lead
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mw_lib import RESULTS_DIR
from mw_lib.evaluation import grf_sources, seed_spread
from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR, load_low_level
from mw_lib.training.low_level import VALIDATION_FREQS_SLOW_BAND_HZ


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=FOLDER",
                    help="a predicted-G policy folder and its name (default: the recipe's shipped seeds)")
    ap.add_argument("--table", default="predicted_g_diagnosis", help="table stem under results/tables")
    args = ap.parse_args(argv)
    if args.policy:
        bad = [p for p in args.policy if "=" not in p]
        if bad:
            print(f"--policy takes NAME=FOLDER, got {bad[0]!r}", file=sys.stderr)
            return 2
        folders = dict(p.split("=", 1) for p in args.policy)
        missing = [d for d in folders.values() if not (Path(d) / "grf_estimator.pt").exists()]
        if missing:
            print(f"{missing[0]} holds no predicted-G policy (no grf_estimator.pt)", file=sys.stderr)
            return 3
        policies = {name: load_low_level("predicted", folder=Path(d)) for name, d in folders.items()}
    else:
        folders = seed_spread.seed_folders(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR)
        if not folders:
            print(f"no predicted slow-gait seed shipped under {LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR}", file=sys.stderr)
            return 3
        policies = {f"seed {s}": load_low_level("predicted", folder=d) for s, d in folders.items()}
    table = grf_sources.feedback_diagnosis(policies, VALIDATION_FREQS_SLOW_BAND_HZ)
    stem = RESULTS_DIR / "tables" / args.table
    table.to_csv(stem.with_suffix(".csv"), index=False, float_format="%.4g")
    wide = table.pivot_table(index=["policy", "freq_hz_cmd"], columns="oscillators_fed",
                             values="deviation_mean_hz").reset_index()
    est = table.dropna(subset=["mse_estimator"])[["policy", "freq_hz_cmd", "mse_estimator",
                                                  "stance_g_sim_mean", "stance_g_pred_mean"]]
    wide = wide.merge(est, on=["policy", "freq_hz_cmd"])
    stem.with_suffix(".md").write_text(
        ("The predicted-G fine-tunes (`grf.PREDICTED_SLOW_GAIT_RECIPE`, seeds 1-3)" if not args.policy else
         "The predicted-G policies " + ", ".join(f"{n} (`{d}`)" for n, d in folders.items()))
        + " at the slow-band "
        "validation frequencies (v = 0.8 m/s, 12 s, the first 3 s left out, no randomization): the "
        "mean frequency deviation (Hz) with the oscillators fed G_pred (deployment) and, the same "
        "policy, fed G_sim, and the estimator's error in the G_pred run (MSE against G_sim, mean G in "
        "stance). Validation data only (`python tools/predicted_g_diagnosis.py"
        + "".join(f' --policy "{n}={d}"' for n, d in folders.items() if args.policy)
        + (f" --table {args.table}" if args.policy else "") + "`).\n\n"
        + wide.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(stem.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
