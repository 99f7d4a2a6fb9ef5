"""Beat tracker recipes compared on validation data only, each model folder decoded as it would
ship: its own HMM (hmm.json) and, when it has one, its metrical-level chooser (meter.json), on
the three validation sets (the split, the test-like dance tunes, the meter-mix tunes;
`validation_f` is the mean of the three sets' means, `validation_f_2sets` of the first two); with
`--second-source` also the second-source tunes (`validation_f_4sets`, the mean of the four sets'
means; `validation_f` stays the three sets', on which the shipped folders were chosen).
`--per-track CSV` writes every example's F-measure, tempo ratio (estimated / true) and, offline,
the ideal footfalls' dt_max (`dance_share_le_0_06`: the share within 0.06 s, the dance goal's proxy).
Writes --out (.md and .csv); with --ship, copies the candidate with the highest `validation_f` to
results/checkpoints/beat_tracker/<variant> and records the selection in its sidecar
(`train_beats.ship_chosen`). With `--incumbent NAME --margin M` a challenger replaces the
incumbent (the folder shipped now) only when its `validation_f` is at least M higher
(`train_beats.choose_with_margin`); when the incumbent stays nothing is copied.

    python tools/compare_beat_recipes.py --variant offline v5=results/checkpoints/beat_tracker/offline \
        v6=runs/beat_v6/offline [--out results/tables/beat_recipe_selection_v6.md]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402


def _f_of(job) -> float:
    from mw_lib.music.evaluate import ideal_footfall_dt_max, score_beats
    from mw_lib.music.neural import filter_track, hmm_config, load_meter, load_model, offline_beats
    from mw_lib.music.tempo import DANCE_FMIN_HZ

    variant, folder, mel, beats, hmm_only = job
    model, hmm = load_model(variant, folder), hmm_config(variant, folder)
    chooser = None if hmm_only else load_meter(variant, folder)
    mel = mel.astype(np.float32)
    act = model.activations(mel)
    if variant == "offline":
        est = offline_beats(act, mel, hmm, chooser)
    else:
        est = filter_track(act[:, 0], hmm, chooser, act[:, 1], mel)["beats"]
    est = np.asarray(est, float)
    ratio = float(np.median(np.diff(beats)) / np.median(np.diff(est))) if est.size > 2 else float("nan")
    # The dance's proxy (offline: the fold `dance` steps with): dt_max of the ideal footfalls.
    dt = ideal_footfall_dt_max(est, beats, DANCE_FMIN_HZ) if variant == "offline" else float("nan")
    return score_beats(beats, est)["f_measure"], ratio, dt


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.commands.train_beats import name_and_folder
    from mw_lib.music import beatdata
    from mw_lib.music.train_beats import _git_commit, _pool_map, choose_with_margin, ship_chosen

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", choices=("offline", "online"), required=True)
    parser.add_argument("candidates", nargs="+", type=name_and_folder, metavar="NAME=FOLDER")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--hmm-only", action="store_true",
                        help="decode every folder with its HMM alone (no level chooser): the networks "
                             "compared as such")
    parser.add_argument("--ship", action="store_true",
                        help="ship the candidate with the highest three-set validation F (four-set with --four-set-rule)")
    parser.add_argument("--incumbent", metavar="NAME",
                        help="the candidate shipped now: another replaces it only by --margin")
    parser.add_argument("--margin", type=float, default=0.0,
                        help="how much higher a challenger's validation_f must be than the incumbent's")
    parser.add_argument("--second-source", action="store_true",
                        help="also score the second-source validation tunes (validation_f_4sets); "
                             "the choice (--ship) stays on the three sets")
    parser.add_argument("--four-set-rule", action="store_true",
                        help="choose (and apply --margin) on the four sets' validation_f_4sets, the "
                             "rule of every recipe declared since the second-source set (implies "
                             "--second-source)")
    parser.add_argument("--per-track", metavar="CSV", help="write each example's F and tempo ratio here")
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_recipe_selection_v6.md"))
    args = parser.parse_args(argv)
    args.second_source = args.second_source or args.four_set_rule
    rule_key = "validation_f_4sets" if args.four_set_rule else "validation_f"
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    if args.ship and args.hmm_only:
        raise SystemExit("error: --ship ships a folder as it decodes; leave --hmm-only out")
    try:  # the rule's own checks, before the validation runs (minutes) rather than after
        choose_with_margin(dict.fromkeys((name for name, _ in args.candidates), 0.0),
                           args.incumbent, args.margin)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    for name, folder in args.candidates:
        model_file = "ensemble.json" if (Path(folder) / "ensemble.json").is_file() else "weights.npz"
        if not (Path(folder) / model_file).is_file() or not (Path(folder) / "hmm.json").is_file():
            raise SystemExit(f"error: {name}={folder} holds no trained model with its decoder "
                             "(weights.npz or ensemble.json, and hmm.json)")
    val = beatdata.validation_examples(progress=False, n_mix=None,
                                       n_second=None if args.second_source else 0)
    three = [ex["set"] != beatdata.SECOND_SOURCE_VALIDATION_SET for ex in val]
    rows, per_track = [], []
    for name, folder in args.candidates:
        scored = np.array(_pool_map(_f_of, [(args.variant, folder, ex["mel"], ex["beats"], args.hmm_only)
                                            for ex in val],
                                    args.workers, f"{name} (validation)", True))
        f = scored[:, 0]
        per_track += [{"variant": args.variant, "candidate": name, "set": ex["set"], "id": ex["id"],
                       "f_measure": fi, "tempo_ratio": ri, "ideal_dt_max_s": di}
                      for ex, (fi, ri, di) in zip(val, scored)]
        dt = scored[:, 2]
        judged = np.isfinite(dt) | np.isinf(dt)  # NaN: no true beat in the window (or online)
        means = beatdata.set_means(f, val)
        side = json.loads((Path(folder) / "sidecar.json").read_text())
        ensemble = side.get("kind") == "beat_ensemble"
        rows.append({"variant": args.variant, "candidate": name, "folder": str(folder), "n_train": side["n_train"],
                     "members": "+".join(m["name"] for m in side["members"]) if ensemble else "",
                     "epochs": None if ensemble else side["config"]["epochs"],
                     "chosen_epoch": side.get("chosen_epoch"),
                     "level_chooser": (Path(folder) / "meter.json").is_file() and not args.hmm_only,
                     "validation_f": beatdata.set_balanced_mean(
                         f[three], [ex for ex, k in zip(val, three) if k]),
                     **({"validation_f_4sets": beatdata.set_balanced_mean(f, val)}
                        if args.second_source else {}),
                     "validation_f_2sets": float(np.mean([means[beatdata.VALIDATION_SPLIT_SET],
                                                          means[beatdata.DANCE_VALIDATION_SET]])),
                     **{f"validation_f_{k.replace(' ', '_')}": v for k, v in means.items()},
                     **({"dance_share_le_0_06": beatdata.set_balanced_mean(
                         (dt[judged] <= 0.06).astype(float), [ex for ex, k in zip(val, judged) if k])}
                        if judged.any() else {})})
    out = Path(args.out)
    csv = out.with_suffix(".csv")
    chosen_name = choose_with_margin({r["candidate"]: r[rule_key] for r in rows},
                                     args.incumbent, args.margin)
    best = next(r for r in rows if r["candidate"] == chosen_name)
    for r in rows:
        r["chosen"] = bool(args.ship and r is best)
    df = pd.DataFrame(rows).drop(columns=["folder"])
    if csv.exists():
        old = pd.read_csv(csv)
        df = pd.concat([old[old["variant"] != args.variant], df], ignore_index=True)
    df.to_csv(csv, index=False)
    if args.per_track:
        pd.DataFrame(per_track).to_csv(args.per_track, index=False)
    out.with_suffix(".md").write_text(
        "Beat tracker recipes compared on validation data only "
        f"({len(val)} examples: the split, the test-like dance tunes and the meter-mix tunes"
        + (", and the second-source tunes" if args.second_source else "") + "; "
        "`validation_f` is the mean of the three sets' means, `validation_f_2sets` of the first "
        "two" + (", `validation_f_4sets` of all four" if args.second_source else "") + "), each folder decoded with its own HMM and, where `level_chooser` says so, its level "
        "chooser; offline, `dance_share_le_0_06` is the share of examples whose ideal footfalls "
        "(the beats folded as `dance` folds them, `evaluate.ideal_footfall_dt_max`) are within "
        "0.06 s of every true beat in 5-18 s, each set's share averaged over the sets "
        "(`python tools/compare_beat_recipes.py`, "
        f"commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min). "
        + ((f"The candidate with the highest `{rule_key}` ships (`--ship`; `chosen`)"
            + (f", except that the incumbent {args.incumbent} stays unless another exceeds its "
               f"`{rule_key}` by at least {args.margin:g}" if args.incumbent else "") + ".")
           if args.ship else "Nothing here is shipped.")
        + (f" Rule: the incumbent {args.incumbent} is replaced only by a candidate whose "
           f"`{rule_key}` is at least {args.margin:g} higher; the rule's pick is "
           f"{chosen_name}." if args.incumbent and not args.ship else "") + "\n\n"
        + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(f"wrote {out.with_suffix('.md')}")
    if args.ship and args.incumbent is not None and best["candidate"] == args.incumbent:
        print(f"the incumbent {args.incumbent} stays (no candidate exceeds it by {args.margin:g}); "
              "nothing copied")
    elif args.ship:
        md = out.with_suffix(".md").resolve()
        dest = ship_chosen(Path(best["folder"]), args.variant, [r["candidate"] for r in rows],
                           best["candidate"], ("highest mean validation F over the four validation "
                           "sets (the split, the test-like dance tunes, the meter-mix tunes, the "
                           "second-source tunes)" if args.four_set_rule else "highest mean validation "
                           "F over the three validation sets (the split, the test-like dance tunes, "
                           "the meter-mix tunes)") + ", each candidate decoded as it ships (its HMM "
                           "and level chooser)"
                           + (f"; it replaces the incumbent {args.incumbent} only by at least "
                              f"{args.margin:g}" if args.incumbent else ""),
                           str(md.relative_to(REPO_ROOT)) if md.is_relative_to(REPO_ROOT) else str(md))
        print(f"shipped {best['candidate']} ({best['folder']}) to {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
