"""The issue's regression gates for the online decoder, on validation perturbations: re-lock after
a phase jump and after a tempo step, the lock held afterwards, and the cost of one 20-ms block,
for the look-back decoder (chosen on validation F by tools/ship_online_decoder.py) and the
causal-TCN tracker. The shipped online decoder is the highest validation F among the decoders
that pass (`--ship` rewrites results/checkpoints/beat_tracker/online/decoder.json accordingly;
a rejected look-back decoder is kept in it under 'rejected_lookback').

    python tools/online_decoder_gates.py [--ship] [--smoke]
    python tools/online_decoder_gates.py --candidate NAME=FOLDER --out results/tables/STEM

With --candidate, the causal tracker of another online folder (its network, HMM and level
chooser) is gated against the shipped causal tracker instead of the look-back decoder (a new
online model must pass the same gates before it ships); the table goes to --out.

The perturbed tracks are synthesized here with seeds, tempi and styles of their own (not the
recovery check of notebook 01, seed 11 at 120 -> 140 BPM, and not the stand-ins). Gate rule,
fixed before it was run: a decoder passes when, for each perturbation, its median re-lock time is
at most the causal tracker's + 1 s and it re-locks on at least as many tracks, its share of true
beats hit from 5 s after the change on is at least the causal tracker's - 0.05, and its p99 block
cost is at most half the block (10 ms). About 1 minute on the 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mw_lib import REPO_ROOT  # noqa: E402

# (bpm before, bpm after the step, style, seed): validation draws of this tool only.
PERTURBATIONS = [(96.0, 112.0, "pop", 201), (104.0, 88.0, "hiphop", 202), (112.0, 132.0, "breakbeat", 203),
                 (126.0, 108.0, "jazz", 204), (136.0, 156.0, "house", 205), (150.0, 128.0, "pop", 206),
                 (100.0, 125.0, "house", 207), (144.0, 120.0, "hiphop", 208)]
LOOKBACK, CAUSAL = "look-back decoder", "causal TCN"
DECODERS = {LOOKBACK: {"lookback": True}, CAUSAL: {"causal": True}}  # name -> track_online_neural flags
RELOCK_SLACK_S = 1.0
HELD_SLACK = 0.05
P99_BUDGET_SHARE = 0.5
BLOCK_S = 0.02


def gates_pass(summ, name: str, reference: str) -> bool:
    """The gate rule on a summary table (one row per perturbation and decoder): `name` against
    `reference` on every perturbation; the block-cost gate only where the table has its column."""
    ref = summ[summ.decoder == reference].set_index("perturbation")
    mine = summ[summ.decoder == name].set_index("perturbation")
    return bool(all(mine.loc[k, "relock_median_s"] <= ref.loc[k, "relock_median_s"] + RELOCK_SLACK_S
                    and mine.loc[k, "relocked"] >= ref.loc[k, "relocked"]
                    and mine.loc[k, "held_share_mean"] >= ref.loc[k, "held_share_mean"] - HELD_SLACK
                    and ("block_p99_ms" not in mine
                         or mine.loc[k, "block_p99_ms"] <= P99_BUDGET_SHARE * 1e3 * BLOCK_S)
                    for k in ref.index))


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import evaluate as ev
    from mw_lib.music.lookback import DECODER_FILE
    from mw_lib.commands.train_beats import name_and_folder
    from mw_lib.music.neural import (CHECKPOINT_DIR, hmm_config, load_meter, load_model,
                                     lookback_record, online_decoder, track_online_neural)
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ship", action="store_true", help="rewrite the shipped decoder record by the gates")
    parser.add_argument("--smoke", action="store_true", help="two perturbations, nothing written to results/")
    parser.add_argument("--candidate", type=name_and_folder, metavar="NAME=FOLDER",
                        help="gate this online folder's causal tracker against the shipped one "
                             "(instead of the look-back decoder)")
    parser.add_argument("--heard", action="store_true",
                        help="gate the causal tracker with v19's heard level (mw_lib.music.heard_level, "
                             "its default HeardLevelConfig) against the shipped causal tracker")
    parser.add_argument("--out", help="table stem (.md, .csv, _per_track.csv); default "
                                      "results/tables/beat_online_gates")
    args = parser.parse_args(argv)
    if args.candidate and args.heard:
        raise SystemExit("error: --candidate and --heard are two different challengers; give one")
    if (args.candidate or args.heard) and args.ship:
        raise SystemExit("error: --ship rewrites the shipped decoder record; a --candidate ships "
                         "with its folder, not through this record")
    if args.ship and (lookback_rec := online_decoder()) is not None and lookback_rec["decoder"] == "heard":
        raise SystemExit("error: the shipped record names the heard level (v19), which --ship does not "
                         "weigh (it chooses between the look-back decoder and the causal tracker); "
                         "v19 ships through tools/ship_heard_level.py")
    decoders = dict(DECODERS)
    if args.candidate:
        name, folder = args.candidate
        decoders = {f"causal TCN, {name}": {"causal": True, "model": load_model("online", folder),
                                             "hmm": hmm_config("online", folder),
                                             "chooser": load_meter("online", folder)},
                    CAUSAL: {"causal": True}}
    if args.heard:
        from mw_lib.music.heard_level import HeardLevelConfig

        decoders = {"causal TCN + heard level (v19)": {"causal": True, "heard": HeardLevelConfig()},
                    CAUSAL: {"causal": True}}
    stem = Path(args.out) if args.out else REPO_ROOT / "results/tables/beat_online_gates"
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    lookback = lookback_record()  # the shipped record's look-back decoder, or the one it rejected
    perts = PERTURBATIONS[:2] if args.smoke else PERTURBATIONS
    rows = []
    for bpm, step, style, seed in perts:
        tracks = ev.perturbed_tracks(bpm=bpm, step_bpm=step, style=style, seed=seed)
        for kind, (audio, sr, truth, change) in tracks.items():
            for name, flags in decoders.items():
                tr = track_online_neural(audio, sr, block_s=BLOCK_S, **flags)
                ann = np.asarray(tr.announced_beats)
                cost = ev.block_cost_stats(tr.block_costs_s, BLOCK_S)
                rows.append({"perturbation": kind, "bpm": bpm, "step_bpm": step if kind == "tempo step" else bpm,
                             "style": style, "seed": seed, "decoder": name,
                             "relock_s": ev.relock_time(truth, ann, change),
                             "held_share": ev.held_share(truth, ann, change),
                             "block_p99_ms": cost["p99_ms"], "block_median_ms": cost["median_ms"]})
                print(rows[-1], flush=True)
    per = pd.DataFrame(rows)
    summ = []
    for (kind, name), g in per.groupby(["perturbation", "decoder"], sort=False):
        finite = np.isfinite(g.relock_s)
        summ.append({"perturbation": kind, "decoder": name, "tracks": len(g),
                     "relock_median_s": float(np.median(g.relock_s)), "relocked": int(finite.sum()),
                     "held_share_mean": float(g.held_share.mean()),
                     "block_p99_ms": float(g.block_p99_ms.median())})
    summ = pd.DataFrame(summ)
    passes = {name: gates_pass(summ, name, CAUSAL) for name in decoders}
    summ["passes_gates"] = summ.decoder.map(passes)
    load = os.getloadavg()[0]
    print(summ.to_string(index=False))
    print(f"gates: {passes}; load average {load:.2f}; {time.perf_counter() - t0:.0f} s")
    if args.smoke:
        return 0
    per.to_csv(stem.parent / (stem.name + "_per_track.csv"), index=False)
    summ.to_csv(stem.with_suffix(".csv"), index=False)
    stem.with_suffix(".md").write_text(
        "The issue's regression gates for the online decoder on validation perturbations (8 synthesized tracks, "
        "seeds 201-208, each with half a beat cut out at 15 s and, separately, a tempo step at 15 s; "
        "`python tools/online_decoder_gates.py" + (f" --candidate {args.candidate[0]}={args.candidate[1]}"
                                                  if args.candidate else "")
        + (" --heard" if args.heard else "") + "`, commit " + commit[:7] + f", load average {load:.2f} while it ran). "
        "`relock_median_s`: median time from the change to the first of 4 true beats in a row hit within 70 ms; "
        "`held_share_mean`: share of true beats hit from 5 s after the change on; `block_p99_ms`: median over "
        "tracks of each run's p99 cost of a 20-ms block. Gate: median re-lock <= the causal tracker's + 1 s, as "
        "many tracks re-locked, held share >= the causal's - 0.05, p99 block cost <= 10 ms.\n\n"
        + summ.to_markdown(index=False, floatfmt=".3f") + "\n")
    if args.ship:
        # The causal tracker's validation F as it ships, on the sets the look-back decoder's was
        # measured on: its level chooser's record (meter.json), else its HMM's (hmm.json); a table
        # row would go stale when the online model is replaced.
        online = CHECKPOINT_DIR / "online"
        source = "meter.json" if (online / "meter.json").is_file() else "hmm.json"
        side = json.loads((online / source).read_text())
        causal_f = float(side.get("record", side)["validation_f"])
        cands = {LOOKBACK: float(lookback["validation_f"]), CAUSAL: causal_f}
        passing = {k: v for k, v in cands.items() if passes[k]}
        chosen = max(passing, key=passing.get) if passing else CAUSAL
        path = CHECKPOINT_DIR / "online" / DECODER_FILE
        if chosen == LOOKBACK:
            rec = dict(lookback)
        else:  # the causal tracker's parameters are its own (online/hmm.json, meter.json)
            rec = {"decoder": "causal", "validation_f": cands[CAUSAL],
                   "validation_f_source": f"results/checkpoints/beat_tracker/online/{source} "
                                          "(the decoder as shipped, on the look-back decoder's sets)",
                   "rejected_lookback": lookback}
        rec["gates"] = {"table": "results/tables/beat_online_gates.md", "passes": passes,
                        "validation_f": cands, "git_commit": commit, "clean_tree": clean,
                        "rule": "the highest validation F among the decoders that pass the gates "
                                "(tools/online_decoder_gates.py)",
                        "wall_s": round(time.perf_counter() - t0, 1)}
        path.write_text(json.dumps(rec, indent=1) + "\n")
        print(f"wrote {path}: {chosen}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
