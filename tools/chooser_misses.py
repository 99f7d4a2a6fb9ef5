"""The offline level chooser's large validation misses, by set, tune type and the ratio of the
picked level to the best one: a pick at least GAP F below the example's best candidate, read from
the cached candidate sets of `tools/meter_features.py` (build them with its --cache-only first).
Validation data only; the breakdown behind recipe v12's declaration (docs/beat_tracking.md).

    python tools/chooser_misses.py [--folder results/checkpoints/beat_tracker/offline]
"""

from __future__ import annotations

import argparse
import collections
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

GAP = 0.3


def main(argv=None) -> int:
    from meter_features import with_bar_features
    from meter_refit import _weights_key

    from mw_lib.music import beatdata
    from mw_lib.music.meter_ablation import tune_type
    from mw_lib.music.neural import load_meter

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    args = parser.parse_args(argv)
    folder = Path(args.folder)
    path = Path(args.cache) / f"offline_val_{_weights_key(folder)}.pkl"
    if not path.is_file():
        parser.error(f"no cached validation candidates at {path}: run tools/meter_features.py "
                     "--cache-only first")
    sets = with_bar_features(pickle.loads(path.read_bytes()))
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    chooser = load_meter("offline", folder)
    misses = collections.Counter()
    for ex, cands in zip(val, sets):
        if not cands:
            continue
        f = np.array([c["f"] for c in cands])
        pick, best = int(np.argmax(chooser.scores(cands))), int(np.argmax(f))
        if f[best] - f[pick] > GAP:
            name = ex.get("set", beatdata.VALIDATION_SPLIT_SET)
            kind = "-" if name == beatdata.VALIDATION_SPLIT_SET else tune_type(ex["id"])
            misses[(name, kind, round(cands[pick]["ratio"] / cands[best]["ratio"], 3))] += 1
    print(f"{sum(misses.values())} of {len(val)} validation examples picked at least {GAP} F below "
          "their best candidate (set, tune type, picked / best ratio: count):")
    for key, n in sorted(misses.items(), key=lambda kv: -kv[1]):
        print(key, n)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
