"""Do the shipped offline tracker's beats sit early or late for some instruments? On the test-like
validation set (`realmusic.dance_validation`: O'Neill's dance tunes, the validation soundfonts;
never the test set), the signed error of the beats within 70 ms of a true beat (5 s to the end),
per tune and per GM program and soundfont. A consistent lag per instrument would show as a
timing offset the decoder could correct. Writes results/tables/beat_offset_by_instrument.{csv,md};
about 2 minutes.

    python tools/beat_offset_by_instrument.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mw_lib import RESULTS_DIR
from mw_lib.music import neural, realmusic

TOLERANCE_S = 0.07
FROM_S = 5.0


def main() -> int:
    entries = {e["id"]: e for e in realmusic.validation_manifest()}
    rows = []
    for tid, audio, sr, truth in realmusic.dance_validation():
        est = neural.track_offline(audio, sr).beat_times
        t = truth[truth >= FROM_S]
        d = np.array([est[np.argmin(np.abs(est - b))] - b for b in t]) if est.size else np.array([])
        hit = d[np.abs(d) < TOLERANCE_S]
        e = entries[tid]
        rows.append({"tune": tid, "program": e["program"], "soundfont": Path(e.get("soundfont", "")).name,
                     "beats_matched": int(hit.size), "share_matched": hit.size / max(t.size, 1),
                     "offset_median_ms": 1000 * float(np.median(hit)) if hit.size else np.nan})
    table = pd.DataFrame(rows)
    stem = RESULTS_DIR / "tables" / "beat_offset_by_instrument"
    table.to_csv(stem.with_suffix(".csv"), index=False, float_format="%.4g")
    ok = table[table.beats_matched >= 5]
    by = ok.groupby(["program", "soundfont"]).agg(tunes=("tune", "size"),
                                                  offset_median_ms=("offset_median_ms", "median"),
                                                  offset_min_ms=("offset_median_ms", "min"),
                                                  offset_max_ms=("offset_median_ms", "max")).reset_index()
    stem.with_suffix(".md").write_text(
        "Signed timing error of the shipped offline tracker's beats (ms; + late) on the test-like "
        f"validation set, per GM program and soundfont: each tune's median over its beats within "
        f"{TOLERANCE_S * 1000:.0f} ms of a true beat from {FROM_S:g} s on (tunes with at least 5 such beats: "
        f"{len(ok)} of {len(table)}); `python tools/beat_offset_by_instrument.py`. Validation data only. "
        f"Median |offset| over tunes: {ok['offset_median_ms'].abs().median():.1f} ms, largest "
        f"{ok['offset_median_ms'].abs().max():.1f} ms.\n\n" + by.to_markdown(index=False, floatfmt=".1f") + "\n")
    print(stem.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
