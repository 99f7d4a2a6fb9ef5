"""The neural tracker's "no beat" gate (`features.NO_BEAT_PERIODICITY`, `NO_BEAT_CONFIDENCE`)
re-checked on validation data for a level chooser: `analyze` refuses a file when the activation
is both aperiodic at the decoded period and weak at the decoded beats. The gate was set so that no
validation example meets both, with the chooser shipped then; the decoded period is the chooser's
pick, so a new chooser can move examples across it. For each chooser folder (its meter.json over
the shipped networks and HMM) this decodes every validation example (the four sets) and reports how
many meet both, and the smallest periodicity and confidence. Writes --out (.md and .csv).

    python tools/no_beat_gate.py [v9=results/checkpoints/beat_tracker/offline \
        v8=results/checkpoints/beat_tracker_v8_chooser/offline] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

DEFAULT = ("v9=results/checkpoints/beat_tracker/offline",
           "v8=results/checkpoints/beat_tracker_v8_chooser/offline")


def _gate_values(job) -> list[tuple[float, float, float]]:
    """Worker: one example's (periodicity, confidence, tempo ratio) under each chooser folder."""
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import (confidence_of, hmm_config, load_meter, load_model, offline_decode,
                                     periodicity_of, tempo_of_beats)

    mel, beats_true, folders = job
    mel = mel.astype(np.float32)
    model, hmm = load_model("offline"), hmm_config("offline")
    act2 = model.activations(mel)
    out = []
    for folder in folders:
        beats, _ = offline_decode(act2, mel, hmm, load_meter("offline", folder))
        true_bpm = 60.0 / float(np.median(np.diff(beats_true)))
        ratio = tempo_of_beats(beats) / true_bpm if beats.size >= 2 else float("nan")
        out.append((periodicity_of(act2[:, 0], beats), confidence_of(act2[:, 0], beats), ratio,
                    score_beats(beats_true, beats)["f_measure"]))
    return out


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata
    from mw_lib.music.features import NO_BEAT_CONFIDENCE, NO_BEAT_PERIODICITY, no_beat
    from mw_lib.music.train_beats import _git_commit, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("choosers", nargs="*", default=list(DEFAULT), metavar="NAME=FOLDER",
                        help="folders whose meter.json is decoded over the shipped offline networks and HMM")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_no_beat_gate.md"))
    args = parser.parse_args(argv)
    names, folders = [], []
    for spec in args.choosers:
        name, sep, folder = spec.partition("=")
        if not sep or not (Path(folder) / "meter.json").exists():
            parser.error(f"{spec!r}: expected NAME=FOLDER with a meter.json in FOLDER")
        names.append(name)
        folders.append(str(Path(folder).resolve()))
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    values = _pool_map(_gate_values, [(ex["mel"], ex["beats"], tuple(folders)) for ex in val],
                       args.workers, "validation decodes", True)
    rows, per = [], []
    for j, name in enumerate(names):
        p = np.array([v[j][0] for v in values])
        c = np.array([v[j][1] for v in values])
        both = no_beat(p, c)
        rows.append({"chooser": name, "folder": str(Path(folders[j]).relative_to(REPO_ROOT))
                     if Path(folders[j]).is_relative_to(REPO_ROOT) else folders[j],
                     "examples": len(val), "refused": int(both.sum()),
                     "periodicity_below": int((p < NO_BEAT_PERIODICITY).sum()),
                     "confidence_below": int((c < NO_BEAT_CONFIDENCE).sum()),
                     "periodicity_min": float(p.min()), "confidence_min": float(c.min()),
                     "refused_ids": " ".join(ex["id"] for ex, b in zip(val, both) if b)})
        per += [{"chooser": name, "id": ex["id"], "set": ex["set"], "periodicity": v[j][0],
                 "confidence": v[j][1], "tempo_ratio": v[j][2], "f_measure": v[j][3]}
                for ex, v in zip(val, values)]
    df = pd.DataFrame(rows)
    out = Path(args.out)
    df.to_csv(out.with_suffix(".csv"), index=False)
    pd.DataFrame(per).to_csv(out.with_name(out.stem + "_per_track.csv"), index=False)
    out.write_text(
        f"The neural tracker's no-beat gate (periodicity < {NO_BEAT_PERIODICITY} and confidence < "
        f"{NO_BEAT_CONFIDENCE}, `mw_lib.music.features`) on the {len(val)} validation examples "
        "(the split, the test-like dance tunes, the meter-mix and second-source tunes), each chooser "
        "decoding over the shipped offline networks and HMM; `refused` counts the examples that meet "
        "both, which `analyze` (and so `dance`) would refuse. Validation data only. "
        f"`python tools/no_beat_gate.py`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min.\n\n" + df.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
