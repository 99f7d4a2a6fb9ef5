"""Whose is the predicted-G policies' frequency error at slow gaits, the estimator's or the
policy's? Each shipped seed of the predicted recipe at the slow-band validation frequencies
(never the six test ones), its oscillators fed G_pred and then G_sim, beside the estimator's
error (`mw_lib.evaluation.grf_sources.feedback_diagnosis`). Writes
results/tables/predicted_g_diagnosis.{csv,md}; about 1 minute per seed.

    python tools/predicted_g_diagnosis.py
"""

from __future__ import annotations

import sys

from mw_lib import RESULTS_DIR
from mw_lib.evaluation import grf_sources, seed_spread
from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR, load_low_level
from mw_lib.training.low_level import VALIDATION_FREQS_SLOW_BAND_HZ


def main() -> int:
    folders = seed_spread.seed_folders(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR)
    if not folders:
        print(f"no predicted slow-gait seed shipped under {LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR}", file=sys.stderr)
        return 3
    policies = {f"seed {s}": load_low_level("predicted", folder=d) for s, d in folders.items()}
    table = grf_sources.feedback_diagnosis(policies, VALIDATION_FREQS_SLOW_BAND_HZ)
    stem = RESULTS_DIR / "tables" / "predicted_g_diagnosis"
    table.to_csv(stem.with_suffix(".csv"), index=False, float_format="%.4g")
    wide = table.pivot_table(index=["policy", "freq_hz_cmd"], columns="oscillators_fed",
                             values="deviation_mean_hz").reset_index()
    est = table.dropna(subset=["mse_estimator"])[["policy", "freq_hz_cmd", "mse_estimator",
                                                  "stance_g_sim_mean", "stance_g_pred_mean"]]
    wide = wide.merge(est, on=["policy", "freq_hz_cmd"])
    stem.with_suffix(".md").write_text(
        "The predicted-G fine-tunes (`grf.PREDICTED_SLOW_GAIT_RECIPE`, seeds 1-3) at the slow-band "
        "validation frequencies (v = 0.8 m/s, 12 s, the first 3 s left out, no randomization): the "
        "mean frequency deviation (Hz) with the oscillators fed G_pred (deployment) and, the same "
        "policy, fed G_sim, and the estimator's error in the G_pred run (MSE against G_sim, mean G in "
        "stance). Validation data only (`python tools/predicted_g_diagnosis.py`).\n\n"
        + wide.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(stem.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
