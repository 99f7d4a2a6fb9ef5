"""What the train-only checks share (`tools/dance_level_train_check.py`,
`tools/meter_repetition_train_check.py`): their command line, the cached training candidate sets of
`tools/meter_features.py`, and choosers cross-fitted in folds of the training split (no validation
data is read)."""

from __future__ import annotations

import argparse
import glob
import pickle
from pathlib import Path

import numpy as np

from mw_lib import REPO_ROOT

FOLDS = 5
L2 = 1e-3  # v9's weight decay


def parse_args(doc: str, argv=None) -> argparse.Namespace:
    """--cache (the candidate cache folder) and --n-train (the training split's size)."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    parser.add_argument("--n-train", type=int, default=2280)
    return parser.parse_args(argv)


def train_candidates(cache, n_train: int) -> list[dict]:
    """The cached offline candidate sets of the training split (built by tools/meter_features.py)."""
    paths = glob.glob(str(Path(cache) / f"offline_train{n_train}_*.pkl"))
    if len(paths) != 1:
        raise SystemExit(f"expected one training candidate cache in {cache}, found {len(paths)}: "
                         "run tools/meter_features.py --cache-only first")
    return pickle.loads(Path(paths[0]).read_bytes())


def cross_fit(sets: list[list[dict]], names: tuple, seed: int = 0):
    """Yields (chooser, held-out example indices) per fold: the 16-unit MLP chooser (weight decay
    L2) fit on the other folds' labelled sets; the folds are drawn with seed 0 whatever `seed`
    (the MLP's initialization)."""
    from mw_lib.music import meter

    folds = np.random.default_rng(0).integers(0, FOLDS, len(sets))
    for k in range(FOLDS):
        xs, ys = meter.labelled([sets[i] for i in range(len(sets)) if folds[i] != k])
        yield meter.fit_mlp(xs, ys, L2, features=names, seed=seed), np.where(folds == k)[0]
