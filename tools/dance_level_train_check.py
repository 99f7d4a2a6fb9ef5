"""The train-only check behind recipe v13 (docs/beat_tracking.md): on the training split alone, with
choosers cross-fitted in 5 folds (MLP over the bar features, weight decay 1e-3, seed 0: v9's kind),
the dance proxy's share (every true beat in 5-18 s within 0.06 s of a step, the beats folded with
`tempo.DANCE_FMIN_HZ`) of the chooser's pick, of `dance_level.dance_pick` at each delta, and of the
oracle. No validation data is read. Reads the training candidate cache of `tools/meter_features.py`.

    python tools/dance_level_train_check.py [--cache scratch/meter_features]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402


def main(argv=None) -> int:
    from meter_features import with_bar_features
    from train_checks import cross_fit, parse_args, train_candidates

    from mw_lib.music import beatdata, dance_level, meter
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import ideal_footfall_dt_max
    from mw_lib.music.neural import hmm_config
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    args = parse_args(__doc__, argv)
    raw = train_candidates(args.cache, args.n_train)
    train = beatdata.build_split("train", args.n_train, progress=False)
    sets = with_bar_features(raw)
    probs = [None] * len(raw)
    for ch, held_out in cross_fit(sets, meter.EXTENDED_FEATURES):
        for i in held_out:
            if sets[i]:
                probs[i] = ch.probabilities(sets[i])
    off = hmm_config("offline").beat_offset_s
    within = {d: [] for d in dance_level.DELTA_GRID}
    moved = {d: [] for d in dance_level.DELTA_GRID}
    oracle = []
    for i, (cands, ex, r) in enumerate(zip(sets, train, raw)):
        if not cands:
            continue
        beats = [c["beats_f"] / FPS + off for c in cands]
        dt = np.array([ideal_footfall_dt_max(b, ex["beats"], DANCE_FMIN_HZ) for b in beats])
        if np.isnan(dt).all():
            continue
        oracle.append(np.nanmin(dt) <= dance_level.TOL_S)
        window = dance_level.coverage_window(r["act"].shape[0] / FPS)
        pick = int(np.argmax(probs[i]))
        expected = dance_level.expected_coverage(beats, probs[i], DANCE_FMIN_HZ, window)
        for d in dance_level.DELTA_GRID:
            k = dance_level.pick_by_coverage(expected, probs[i], d) if math.isfinite(d) else pick
            within[d].append(dt[k] <= dance_level.TOL_S)
            moved[d].append(k != pick)
    print(f"training split, {len(oracle)} examples, 5-fold cross-fitted choosers")
    print(f"oracle share {np.mean(oracle):.4f}")
    for d in dance_level.DELTA_GRID:
        print(f"delta {d:g}: share {np.mean(within[d]):.4f}, levels moved {np.mean(moved[d]):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
