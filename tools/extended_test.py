"""The extended test set (docs/protocols.md, "The extended test set"): 96 more of Ryan's tunes,
evaluated once with the shipped trackers and the dance against the true beats; it chooses nothing.

Builds `data/real_music_extended_manifest.json` when absent (`realmusic.build_extended_manifest`,
needs fluidsynth), then writes

- `results/tables/beat_tracking_extended.md` (.csv) and `beat_tracking_extended_per_track.csv`:
  ours offline and online, librosa, and madmom offline and online where `MW_MADMOM_PYTHON` names a
  Python with madmom (`mw_lib.music.evaluate`, the protocol of notebook 01's test table);
- `results/tables/rhythm_real_music_extended_vs_truth_per_track.csv` and the summary
  `rhythm_real_music_extended_vs_truth.md`: the dance of the shipped rhythm modulator to our tracker's
  beats, scored against the true beats (`dance_against_truth`, notebook 07's protocol: 20 s, seed 0).

    MW_MADMOM_PYTHON=/tmp/mmvenv/bin/python python tools/extended_test.py [--n 96]

`python tools/test_uncertainty.py` then reports the intervals of the 24, the 96 and all 120.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
SET = "real music (extended test)"
SECONDS = 20.0
SEED = 0


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib import rhythm
    from mw_lib.music import evaluate as ev
    from mw_lib.music import realmusic

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=realmusic.EXTENDED_N,
                        help="excerpts evaluated (the first n of the manifest; a smaller n is a smoke run)")
    parser.add_argument("--out-dir", default=str(TABLES),
                        help="where the tables go (a smoke run: anywhere but results/tables)")
    args = parser.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if not realmusic.EXTENDED_MANIFEST_PATH.exists():
        realmusic.build_extended_manifest()
        print(f"built {realmusic.EXTENDED_MANIFEST_PATH} in {time.perf_counter() - t0:.0f} s", flush=True)
    real = realmusic.real_music_extended(args.n)
    trackers = [ev.OURS_OFFLINE, ev.OURS_ONLINE, ev.LIBROSA]
    if ev.madmom_available() is None:
        trackers += [ev.MADMOM_OFFLINE, ev.MADMOM_ONLINE]
    else:
        print("madmom not compared:", ev.madmom_available())
    tic = time.perf_counter()
    rows = ev.evaluate([(i, a, sr, b, SET) for i, a, sr, b in real], trackers=trackers)
    print(f"{len(real)} excerpts x {len(trackers)} trackers in {time.perf_counter() - tic:.0f} s", flush=True)
    rows.to_csv(out / "beat_tracking_extended_per_track.csv", index=False)
    ev.write_table(ev.summary_table(rows), out / "beat_tracking_extended")
    tic = time.perf_counter()
    high = rhythm.load_high_level("rhythm")
    dance = rhythm.dance_against_truth(real, seconds=SECONDS, tracker="ours", high_policy=high,
                                       low_policy=rhythm.low_level_for(high), seed=SEED)
    print(f"danced {len(real)} excerpts in {time.perf_counter() - tic:.0f} s", flush=True)
    dance.to_csv(out / "rhythm_real_music_extended_vs_truth_per_track.csv", index=False)
    summary = pd.DataFrame([{
        "tracker": "ours", "excerpts": len(dance), "dt_max_s_median": float(dance.dt_max_s.median()),
        "share_dt_max_le_0_06": float(np.mean(dance.dt_max_s.fillna(np.inf) <= 0.06)),
        "beat_f_measure_mean": float(dance.beat_f_measure.mean()),
        "truth_coverage_mean": float(dance.truth_coverage.mean()),
        "falls": int(dance.fell.fillna(False).astype(bool).sum()),
        "no_beat_found": int(dance.dt_max_s.isna().sum())}])
    (out / "rhythm_real_music_extended_vs_truth.md").write_text(
        f"The dance against the true beats on the extended test set ({len(dance)} of Ryan's tunes after "
        "the 24 of the test set; docs/protocols.md): our offline tracker's beats, folded as `dance` "
        f"folds them, the shipped rhythm modulator, {SECONDS:.0f} s, seed {SEED}, every true beat from "
        "5 s scored. Test data, run once; it chose nothing. `python tools/extended_test.py`.\n\n"
        + summary.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(summary.to_string())
    print(f"done in {(time.perf_counter() - t0) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
