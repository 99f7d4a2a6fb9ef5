"""Recipe v16 (docs/beat_tracking.md): melodic repetition (`meter_selfsim.SELFSIM_FEATURES`, the
spectrum's self-similarity at a candidate's beat period, its fractions and bars) as evidence for
the offline metrical-level chooser, judged on validation data only by the rule of
`tools/meter_hidden.added_feature_study` (v9's features with the six after them; the best of the
linear and MLP choosers replaces the shipped chooser only if its four-set F is at least 0.01 higher).

    python tools/meter_selfsim.py [--folder results/checkpoints/beat_tracker/offline] [--workers 1]
        [--peak]   # v16b: the peak heights (meter_selfsim.SELFSIM_PEAK_FEATURES) instead

Uses the candidate caches of tools/meter_features.py (scratch/meter_features); the features are
computed here from the examples' frames (a few minutes).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mw_lib import REPO_ROOT  # noqa: E402


def selfsim_rows(job) -> list:
    """Worker: the self-similarity features of each candidate of one example, job (mel, candidate
    beat frames)."""
    from mw_lib.music import meter_selfsim

    mel, beats, peak = job
    z = meter_selfsim.unit_frames(mel)
    fn = meter_selfsim.selfsim_peak_features if peak else meter_selfsim.selfsim_features
    return [fn(b, z) for b in beats]


def main(argv=None) -> int:
    from meter_hidden import added_feature_study, load_study_data, study_parser

    from mw_lib.music.meter_selfsim import SELFSIM_FEATURES, SELFSIM_PEAK_FEATURES
    from mw_lib.music.train_beats import _pool_map

    parser = study_parser(__doc__)
    parser.add_argument("--peak", action="store_true",
                        help="v16b: the peak features (meter_selfsim.SELFSIM_PEAK_FEATURES) instead")
    parser.add_argument("--out", default=None,
                        help="default results/tables/beat_meter_selfsim.md (--peak: beat_meter_selfsim_peak.md)")
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = str(REPO_ROOT / "results/tables" / ("beat_meter_selfsim_peak.md" if args.peak
                                                      else "beat_meter_selfsim.md"))
    t0 = time.perf_counter()
    folder = Path(args.folder)
    val, val_raw, train, train_raw = load_study_data(folder, Path(args.cache), args.n_train, args.workers)

    def rows_of(examples, raws, name):
        jobs = [(ex["mel"], [c["beats_f"] for c in r["cands"]], args.peak) for ex, r in zip(examples, raws)]
        return _pool_map(selfsim_rows, jobs, args.workers, f"self-similarity ({name})", True)

    label, names = ("bar + selfsim peak", SELFSIM_PEAK_FEATURES) if args.peak else ("bar + selfsim", SELFSIM_FEATURES)
    variants = {label: (names, rows_of(train, train_raw, "train"), rows_of(val, val_raw, "val"))}
    del train
    print(f"features in {time.perf_counter() - t0:.0f} s", flush=True)
    return added_feature_study(
        folder, val, val_raw, train_raw, variants, Path(args.out),
        "the melodic-repetition features of `mw_lib.music.meter_selfsim` (" + (
            "recipe v16b; `bar + selfsim peak`: v9's features and the six peak heights of the "
            "self-similarity" if args.peak else
            "recipe v16; `bar + selfsim`: v9's features and the six self-similarities") + ")",
        f"python {' '.join(sys.argv)}", t0)


if __name__ == "__main__":
    sys.exit(main())
