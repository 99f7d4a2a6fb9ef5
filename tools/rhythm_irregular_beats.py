"""Why the score-beat real-music run of notebook 07 has a larger mean omega_std since the labels
are read from the bars as played: omega_std per excerpt beside how irregular its score beats are
(the largest |inter-beat interval / median - 1| over 0-20 s; a short bar gives 0.25-0.5). Reads
notebook 07's per-track table and the real-music manifest; writes
results/tables/rhythm_real_music_irregular_beats.{csv,md}.

    python tools/rhythm_irregular_beats.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

IRREGULAR = 0.05  # an excerpt whose beat intervals vary more than this is counted irregular


def irregularity(beats, lo_s: float = 0.0, hi_s: float = 20.0) -> float:
    """The largest |inter-beat interval / median - 1| of the beats inside [lo_s, hi_s] (0: a grid)."""
    b = np.asarray(beats, float)
    b = b[(b >= lo_s) & (b <= hi_s)]
    ibi = np.diff(b)
    return float(np.max(np.abs(ibi / np.median(ibi) - 1))) if ibi.size >= 2 else 0.0


def main(argv=None) -> int:
    import pandas as pd

    per = pd.read_csv(REPO_ROOT / "results/tables/rhythm_real_music_per_track.csv")
    man = json.loads((REPO_ROOT / "data/real_music_manifest.json").read_text())
    irr = {e["id"]: irregularity(e["beat_times"]) for e in man["excerpts"]}
    per["beat_irregularity"] = per["track"].map(irr)
    per["irregular"] = per["beat_irregularity"] > IRREGULAR
    by = per.groupby(["reward", "irregular"]).agg(excerpts=("track", "nunique"),
                                                  omega_std_mean=("omega_std", "mean")).reset_index()
    tracks = per.groupby("track").agg(beat_irregularity=("beat_irregularity", "first"),
                                      omega_std_mean=("omega_std", "mean")).reset_index()
    out = REPO_ROOT / "results/tables/rhythm_real_music_irregular_beats.md"
    by.to_csv(out.with_suffix(".csv"), index=False)
    worst = tracks.sort_values("omega_std_mean", ascending=False).head(6)
    r = float(np.corrcoef(tracks["beat_irregularity"], tracks["omega_std_mean"])[0, 1])
    out.write_text(
        "Notebook 07's score-beat run on the real-music excerpts (`rhythm_real_music_per_track.csv`): "
        "mean omega_std (rad/s) per arm for the excerpts whose score beats are irregular (largest "
        f"|inter-beat interval / median - 1| over 0-20 s above {IRREGULAR}: a short bar) and the "
        "others; then the six excerpts with the largest omega_std (mean over arms). Correlation of "
        f"irregularity and omega_std over the {len(tracks)} excerpts: {r:.2f} "
        "(`python tools/rhythm_irregular_beats.py`).\n\n"
        + by.to_markdown(index=False, floatfmt=".3f") + "\n\n"
        + worst.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
