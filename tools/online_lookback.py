"""The online beat decoders compared on validation data only: the shipped causal tracker, the
look-back decoder (`mw_lib.music.lookback`) at several delays, with and without the level check,
and diagnosis rows with the tempo held near the true one (how much is the level, how much the
activation). Writes results/tables/beat_online_diagnosis.{csv,md} (and the per-example csv).

    python tools/online_lookback.py [--workers 2] [--out results/tables/beat_online_diagnosis.md]

About 6 minutes on the 2 cores with the validation feature cache built (built on first use).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402


def main(argv=None) -> int:
    import numpy as np
    import pandas as pd

    from mw_lib.music import beatdata, lookback
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import CHECKPOINT_DIR
    from mw_lib.music.train_beats import _git_commit, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_online_diagnosis.md"))
    parser.add_argument("--smoke", action="store_true", help="4 validation examples (a scratch --out)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()  # of the code that runs, read before anything else
    val = beatdata.validation_examples(progress=False)
    if args.smoke:
        val = val[:2] + val[-2:]
    jobs = [(ex["mel"], ex["beats"], CHECKPOINT_DIR / "online", CHECKPOINT_DIR / "offline") for ex in val]
    per = _pool_map(lookback.example_rows, jobs, args.workers, "online decoders (validation)", True)
    names = list(per[0])
    rows = []
    for name in names:
        f = np.array([p[name] for p in per])
        rows.append({"decoder": name, "validation_f": set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()},
                     "share_f_ge_0.8": float(np.mean(f >= 0.8))})
    df = pd.DataFrame(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out.with_suffix(".csv"), index=False)
    pd.DataFrame([{"id": ex["id"], **p} for ex, p in zip(val, per)]).to_csv(
        out.with_name(out.stem + "_per_example.csv"), index=False)
    out.with_suffix(".md").write_text(
        "Online beat decoders on validation data only "
        f"({len(val)} examples: the split and the test-like dance tunes; `validation_f` is the mean "
        "of the two sets' means; `share_f_ge_0.8`: examples at F >= 0.8). Look-back: the centred "
        "(offline) TCN over the last 10 s heard, the filter that many ms behind, beats predicted "
        "ahead (`mw_lib.music.lookback`). Rows in [true tempo] hold the HMM within 4 % of the true "
        "tempo: a diagnosis of what the activation allows once the level is right, not a decoder. "
        f"`python tools/online_lookback.py`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min.\n\n"
        + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
