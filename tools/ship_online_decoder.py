"""Ships the online decoder chosen on validation data (results/tables/beat_online_diagnosis.md):
the look-back decoder with the online level check. Runs it on every validation example,
re-chooses its beat offset and low-confidence threshold there (as the HMMs' are chosen), and
writes results/checkpoints/beat_tracker/online/decoder.json, which `neural.online_tracker` reads.

    python tools/ship_online_decoder.py [--workers 2] [--smoke]

About 6 minutes on the 2 cores with the validation feature cache built (built on first use).
--smoke runs 4 examples and writes into scratch/ (never over the shipped record).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata, lookback
    from mw_lib.music.neural import CHECKPOINT_DIR, hmm_config
    from mw_lib.music.train_beats import _git_commit, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--smoke", action="store_true",
                        help="4 validation examples, written to scratch/decoder.json")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    table = REPO_ROOT / "results/tables/beat_online_diagnosis.csv"
    diag = pd.read_csv(table)
    best = diag.loc[diag["decoder"].str.startswith("[") == False, :]  # noqa: E712 (not diagnosis rows)
    best = best.loc[best["validation_f"].idxmax()]
    if best["decoder"] != lookback.SHIPPED_ROW:
        raise SystemExit(f"the best validation row of {table.name} is {best['decoder']!r}, not the "
                         f"decoder this tool ships ({lookback.SHIPPED_ROW!r}): update the tool")
    val = beatdata.validation_examples(progress=False)
    if args.smoke:
        val = val[:2] + val[-2:]
    jobs = [(ex["mel"], CHECKPOINT_DIR / "online", CHECKPOINT_DIR / "offline") for ex in val]
    per = _pool_map(lookback.shipped_row_job, jobs, args.workers, "shipped online decoder (validation)", True)
    rec = lookback.decoder_record(per, val, hmm_config("offline"),
                                  diagnosis={k: (float(v) if not isinstance(v, str) else v)
                                             for k, v in best.items()})
    rec.update(git_commit=commit, clean_tree=clean, made_by="python tools/ship_online_decoder.py",
               wall_s=round(time.perf_counter() - t0, 1), n_validation=len(val))
    out = (REPO_ROOT / "scratch" if args.smoke else CHECKPOINT_DIR / "online") / lookback.DECODER_FILE
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=1) + "\n")
    print(f"wrote {out}: validation F {rec['validation_f']:.4f} {rec['validation_f_sets']}, "
          f"offset {rec['beat_offset_s']} s, low confidence < {rec['low_confidence']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
