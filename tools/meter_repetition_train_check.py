"""A train-only check of melodic repetition as evidence for the offline level chooser (the open
direction after v12, docs/beat_tracking.md): does the spectrum's self-similarity at a level's beat
period, against its 1/3, 1/2, 2/3, 3/2, 2 and 3 multiples, help the MLP chooser pick the level?

A jig's even eighths leave onset features blind to 6/8 against 3/4; its melodic figures may repeat
at the dotted quarter rather than the quarter. For each example the mel spectrum (mean removed per
band, smoothed over 7 frames, each frame unit-normed) gives S(L), the mean cosine similarity of
frames L apart; a candidate of period P gets S(P) - S(mP) for the multiples m and S(P)
(`REP_FEATURES`). The MLP chooser (16 units, weight decay 1e-3, v9's kind) over v9's features with
and without them is cross-fitted in 5 folds of the training split, with seeds 0 and 1 (the seed's
own spread); no validation data is read. Reads the training candidate cache of
`tools/meter_features.py`; caches S under --cache.

    python tools/meter_repetition_train_check.py [--cache scratch/meter_features]
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

MAX_LAG = 700  # frames (7 s): 3 periods of the slowest level (55 BPM)
MULTIPLES = (1 / 3, 1 / 2, 2 / 3, 3 / 2, 2, 3)
REP_FEATURES = tuple(f"rep_vs_{m:.3g}" for m in MULTIPLES) + ("rep_beat",)


def lag_similarity(mel: np.ndarray) -> np.ndarray:
    """S(L) for L = 0 .. MAX_LAG - 1 frames (see the module docstring)."""
    from scipy.ndimage import uniform_filter1d

    x = mel.astype(np.float64)
    x = uniform_filter1d(x - x.mean(0), 7, axis=0)
    x /= np.linalg.norm(x, axis=1, keepdims=True) + 1e-6
    return np.array([1.0] + [float((x[:-lag] * x[lag:]).sum(1).mean()) for lag in range(1, MAX_LAG)])


def rep_features(s: np.ndarray, period: float) -> np.ndarray:
    """REP_FEATURES of a candidate of `period` frames (S interpolated at fractional lags; a
    multiple beyond MAX_LAG gives 0)."""
    def at(lag):
        i = int(np.floor(lag))
        return (1 - (lag - i)) * s[i] + (lag - i) * s[i + 1]

    sp = at(period)
    return np.array([sp - at(m * period) if m * period < MAX_LAG - 1 else 0.0 for m in MULTIPLES] + [sp])


def main(argv=None) -> int:
    from meter_features import with_bar_features
    from train_checks import cross_fit, parse_args, train_candidates

    from mw_lib.music import beatdata, meter

    args = parse_args(__doc__, argv)
    raw = train_candidates(args.cache, args.n_train)
    sim_path = Path(args.cache) / f"repetition_train{args.n_train}.pkl"
    if sim_path.exists():
        sims = pickle.loads(sim_path.read_bytes())
    else:
        train = beatdata.build_split("train", args.n_train, progress=False)
        sims = [lag_similarity(ex["mel"]) for ex in train]
        sim_path.write_bytes(pickle.dumps(sims))
    bar = with_bar_features(raw)
    rep = [[{**c, "features": np.concatenate([c["features"], rep_features(s, float(np.median(np.diff(c["beats_f"]))))])}
            for c in cands] for cands, s in zip(bar, sims)]
    oracle = np.mean([max(c["f"] for c in cands) if cands else 0.0 for cands in bar])
    print(f"training split, {len(raw)} examples, 5-fold cross-fitted MLP choosers; oracle {oracle:.4f}")
    for name, sets, names in (("v9's features", bar, meter.EXTENDED_FEATURES),
                              ("+ repetition", rep, meter.EXTENDED_FEATURES + REP_FEATURES)):
        for seed in (0, 1):
            f = np.zeros(len(sets))
            for ch, held_out in cross_fit(sets, names, seed=seed):
                for i in held_out:
                    f[i] = sets[i][int(np.argmax(ch.scores(sets[i])))]["f"] if sets[i] else 0.0
            print(f"{name}, seed {seed}: cross-fitted F {f.mean():.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
