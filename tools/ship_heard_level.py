"""Ships v19 (docs/beat_tracking.md): rewrites results/checkpoints/beat_tracker/online/decoder.json
to name the heard level (`"decoder": "heard"`, the causal-TCN tracker with the offline tracker's
metrical level on the audio heard so far, `mw_lib.music.heard_level`), when the records of its
declared rule say it won on validation data:

- `results/tables/beat_heard_level.csv` (`python tools/heard_level_study.py`): four-set validation F
  at least `MARGIN` above the shipped online tracker's, in the same emulation;
- `results/tables/beat_heard_level_gates.csv` (the same run) and `beat_online_gates_heard.csv`
  (`python tools/online_decoder_gates.py --heard --out results/tables/beat_online_gates_heard`,
  the streaming tracker): the re-lock and block-cost gates pass;
- `results/tables/realtime_tracker_cost_heard.csv` (`python tools/realtime_tracker_cost.py`): the
  real-time loop's whole-tick gate passes.

It runs nothing heavy (a few seconds): it reads those tables, refuses when any is missing or says
no, and keeps the record it replaces (under 'replaced') and the look-back decoder the gates
rejected (under 'rejected_lookback'). The test data chose nothing.

    python tools/ship_heard_level.py [--dry-run]
    python tools/ship_heard_level.py --candidate-folder scratch/v19_candidate/online

`--candidate-folder` only writes a copy of the shipped online folder whose record names the heard
level (what `tools/realtime_tracker_cost.py v19=FOLDER` times before the real-time gate exists).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the study's and the gate tools' names

from mw_lib import REPO_ROOT  # noqa: E402

TABLES = REPO_ROOT / "results/tables"
MARGIN = 0.01  # the declared rule's margin of four-set validation F (7136d9b)
STUDY, EMULATED_GATES = TABLES / "beat_heard_level.csv", TABLES / "beat_heard_level_gates.csv"
STREAM_GATES, REALTIME = TABLES / "beat_online_gates_heard.csv", TABLES / "realtime_tracker_cost_heard.csv"
V19 = "heard level (v19)"


def _read(path: Path):
    import pandas as pd

    if not path.is_file():
        raise SystemExit(f"error: {path.relative_to(REPO_ROOT)} is missing: run the tool its "
                         "docstring names first (tools/ship_heard_level.py)")
    return pd.read_csv(path)


def main(argv=None) -> int:
    from heard_level_study import HEARD, SHIPPED  # the study's row names
    from online_decoder_gates import gates_pass
    from realtime_tracker_cost import whole_tick_gate

    from mw_lib.music.heard_level import HeardLevelConfig
    from mw_lib.music.lookback import DECODER_FILE
    from mw_lib.music.neural import CHECKPOINT_DIR, online_decoder
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dry-run", action="store_true", help="print the record, write nothing")
    parser.add_argument("--candidate-folder", type=Path,
                        help="write a copy of the shipped online folder naming the heard level there "
                             "(for the real-time gate), nothing else")
    args = parser.parse_args(argv)
    if args.candidate_folder is not None:
        import shutil

        dest = args.candidate_folder.resolve()
        if dest == (CHECKPOINT_DIR / "online").resolve() or REPO_ROOT / "results" in dest.parents:
            raise SystemExit(f"error: --candidate-folder {dest} is under results/: give a scratch folder")
        shutil.rmtree(dest, ignore_errors=True)
        shutil.copytree(CHECKPOINT_DIR / "online", dest)
        old = online_decoder(dest)
        base = old.get("replaced", old) if old else {}
        (dest / DECODER_FILE).write_text(json.dumps(
            {**base, "decoder": "heard", "heard_level": dataclasses.asdict(HeardLevelConfig())}, indent=1) + "\n")
        online_decoder(dest)
        print(f"wrote {dest}: the shipped online folder, its record naming the heard level")
        return 0
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    old = online_decoder()
    if old is None or old["decoder"] != "causal":
        raise SystemExit(f"error: the shipped online decoder is {None if old is None else old['decoder']!r}, "
                         "not 'causal' (the incumbent the study measured v19 against)")
    study = _read(STUDY).set_index("decoder")
    gain = float(study.loc[HEARD, "validation_f_4sets"] - study.loc[SHIPPED, "validation_f_4sets"])
    emulated = _read(EMULATED_GATES)
    stream = _read(STREAM_GATES)
    realtime = _read(REALTIME)
    rt = whole_tick_gate(realtime)
    rt = rt[rt.tracker == "v19"]
    heard_stream = [d for d in stream.decoder.unique() if "v19" in d]
    checks = {
        f"four-set validation F gain >= {MARGIN}": gain >= MARGIN,
        "re-lock gates in the study's emulation": gates_pass(emulated, HEARD, SHIPPED),
        "re-lock and block-cost gates in the stream": len(heard_stream) == 1 and bool(
            stream.loc[stream.decoder == heard_stream[0], "passes_gates"].all()),
        "real-time whole-tick gate": bool(len(rt) and rt["passes"].all()),
    }
    failed = [k for k, ok in checks.items() if not ok]
    if failed:
        raise SystemExit(f"error: v19 does not ship: {'; '.join(failed)}")
    cfg = dataclasses.asdict(HeardLevelConfig())
    sets = {c.removeprefix("validation_f_").replace("_", " "): float(study.loc[HEARD, c])
            for c in study.columns if c.startswith("validation_f_") and c != "validation_f_4sets"}
    replaced = dict(old)
    rejected = replaced.pop("rejected_lookback")
    replaced["validation_f_4sets"] = float(study.loc[SHIPPED, "validation_f_4sets"])
    rec = {
        "decoder": "heard",
        "heard_level": cfg,
        "validation_f": float(study.loc[HEARD, "validation_f_4sets"]),
        "validation_f_sets": sets,
        "validation_f_source": f"{STUDY.relative_to(REPO_ROOT)} (row {HEARD!r}: the four validation sets "
                               "weighed equally; python tools/heard_level_study.py)",
        "chosen_by": (f"the rule declared in 7136d9b before the study ran, on validation data only: four-set "
                      f"validation F at least {MARGIN} above the shipped online tracker's in the same emulation "
                      f"(gain {gain:+.4f}: {study.loc[HEARD, 'validation_f_4sets']:.4f} against "
                      f"{study.loc[SHIPPED, 'validation_f_4sets']:.4f}), and the online regression gates "
                      "(re-lock after a phase jump and a tempo step, p99 block cost) and the real-time "
                      "loop's whole-tick gate passed; one configuration, fixed before the run, no grid"),
        "checks": checks,
        "tables": {k: str(p.relative_to(REPO_ROOT)) for k, p in
                   (("study", STUDY), ("emulated_gates", EMULATED_GATES), ("stream_gates", STREAM_GATES),
                    ("realtime_gate", REALTIME))},
        "emulated_gates": emulated.to_dict(orient="records"),
        "stream_gates": stream.to_dict(orient="records"),
        "realtime_gate": rt.to_dict(orient="records"),
        "beat_offset_s_and_low_confidence": "the online model's own (online/hmm.json), as the causal tracker's",
        "replaced": replaced,
        "rejected_lookback": rejected,
        "git_commit": commit, "clean_tree": clean, "made_by": "python tools/ship_heard_level.py",
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    text = json.dumps(rec, indent=1) + "\n"
    if args.dry_run:
        print(text)
        return 0
    path = CHECKPOINT_DIR / "online" / DECODER_FILE
    path.write_text(text)
    online_decoder()  # the record reads back as the tracker's
    print(f"wrote {path}: heard level {cfg}, validation F {rec['validation_f']:.4f} ({gain:+.4f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
