"""Recipe v17 (docs/beat_tracking.md): test-time tempo augmentation of the offline activation
(`activation.tta_activations`, stretch factors `activation.TTA_FACTORS`), decoded by the shipped HMM
and level chooser unchanged, against the shipped decode, on the four validation sets only. Rule
(declared before this ran): it replaces the shipped activation only if its four-set F is at least
0.01 higher. Writes results/tables/beat_tta.md (.csv).

    python tools/tta_study.py [--folder results/checkpoints/beat_tracker/offline] [--workers 2]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

MARGIN = 0.01


def tta_f(job) -> float:
    """Worker: the F-measure of one example decoded as the shipped offline tracker decodes it, on
    the augmented activation; job (folder, mel, true beats)."""
    from mw_lib.music import meter
    from mw_lib.music.activation import tta_activations
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import hmm_config, load_meter, load_model

    folder, mel, beats = job
    mel = mel.astype(np.float32)
    model, hmm, chooser = load_model("offline", folder), hmm_config("offline", folder), load_meter("offline", folder)
    act = tta_activations(model, mel)
    cands = meter.candidates(act[:, 0], act[:, 1], mel, hmm, names=chooser.features)
    if not cands:
        return 0.0
    pick = chooser.choose(cands)
    return float(score_beats(beats, pick["beats_f"] / FPS + hmm.beat_offset_s)["f_measure"])


def main(argv=None) -> int:
    import pandas as pd
    from meter_features import cached_candidates, with_bar_features
    from meter_hidden import study_parser

    from mw_lib.music import beatdata
    from mw_lib.music.activation import TTA_FACTORS
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import load_meter
    from mw_lib.music.train_beats import _git_commit, _pool_map

    parser = study_parser(__doc__)
    parser.set_defaults(workers=2)
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_tta.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    folder = Path(args.folder)
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    val_raw = cached_candidates(folder, Path(args.cache), "val", val, args.workers)
    shipped = load_meter("offline", folder)
    plain = np.array([c[int(np.argmax(shipped.scores(c)))]["f"] if c else 0.0
                      for c in with_bar_features(val_raw)])
    tta = np.array(_pool_map(tta_f, [(folder, ex["mel"], ex["beats"]) for ex in val], args.workers,
                             "augmented decode (val)", True))
    rows = []
    for name, f in (("shipped (plain activation)", plain), (f"tempo augmentation {TTA_FACTORS}", tta)):
        rows.append({"activation": name, "validation_f_4sets": set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}})
    df = pd.DataFrame(rows)
    gain = df.validation_f_4sets.iloc[1] - df.validation_f_4sets.iloc[0]
    verdict = (f"Tempo augmentation: four-set F {df.validation_f_4sets.iloc[1]:.4f} against the shipped "
               f"{df.validation_f_4sets.iloc[0]:.4f} ({gain:+.4f}; the declared margin {MARGIN}): "
               + ("it replaces the shipped activation (ships with its test evaluation)." if gain >= MARGIN
                  else "the shipped activation stays."))
    out = Path(args.out)
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.write_text(
        f"Test-time tempo augmentation of the offline activation (recipe v17; `activation.tta_activations`) "
        f"for the model in `{folder.relative_to(REPO_ROOT) if folder.is_relative_to(REPO_ROOT) else folder}`, "
        f"decoded by its shipped HMM and level chooser unchanged, on validation data only ({len(val)} "
        f"examples, four sets weighed equally). `python {' '.join(sys.argv)}`, commit {commit[:7]}"
        f"{'' if clean else ' + local changes'}, {(time.perf_counter() - t0) / 60:.0f} min. Rule (declared "
        f"in docs/beat_tracking.md before this ran): replaces the shipped activation only if at least "
        f"{MARGIN} higher. {verdict}\n\n" + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(df.to_string())
    print(verdict)
    return 0


if __name__ == "__main__":
    sys.exit(main())
