"""Recipe v11's study (docs/beat_tracking.md): MLP level choosers for the online tracker, judged on
validation data only. The candidates are the five-seed ensembles (`meter.fit_mlp`, seeds 0-4,
merged by `meter.ensemble`) of the 16-unit MLP chooser over the shipped online features at each
weight decay of MLP_L2_GRID, fit on the online candidate sets of the training split (every
`meter.WINDOW_S` window ending at `train_beats.METER_WINDOW_ENDS_S`, as `train_beats.fit_meter`
builds them); each is scored by the decoder it would ship in (the forward filter with the level
check, `neural.filter_track`) on the four validation sets, beside the shipped chooser and the filter
alone in the same run. The best ensemble replaces the shipped chooser only when its four-set F
(`validation_f_4sets`, the mean of the four sets' means) is at least MARGIN higher; the single seeds
of the best configuration are reported, never candidates. Writes --out (.md and .csv).

    python tools/online_meter_mlp.py [--folder results/checkpoints/beat_tracker/online]
        [--workers 2] [--write FOLDER] [--smoke]

Training candidate sets and the validation examples' causal activations are cached under --cache
(default scratch/online_meter, git-ignored), keyed by the model's weights. --smoke fits and scores
on a few examples into a temporary table and writes no candidate.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

MARGIN = 0.01
MLP_L2_GRID = (1e-3, 1e-2, 1e-1)
N_SEEDS = 5


def causal_activation(job) -> np.ndarray:
    """Worker: the online model's beat and downbeat activation of one example, job (folder, mel)."""
    from mw_lib.music.neural import load_model

    folder, mel = job
    return load_model("online", folder).activations(mel.astype(np.float32)).astype(np.float32)


def online_f(job) -> float:
    """Worker: the F-measure of the online decoder (the forward filter with the level check of
    `chooser`, none for the filter alone) on one example's cached activation, as
    `train_beats._online_f` decodes it; job (folder, act, mel, beats, chooser)."""
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import filter_track, hmm_config

    folder, act, mel, beats, chooser = job
    act = act.astype(np.float64)
    est = filter_track(act[:, 0], hmm_config("online", folder), chooser, act[:, 1],
                       mel.astype(np.float32))["beats"]
    return score_beats(beats, est)["f_measure"]


def write_candidate(folder: Path, out: Path, chooser, best, inc, without, sets: list, n_sets: int,
                    n_train: int, n_val: int, commit: str, clean: bool, t0: float) -> None:
    """The v11 candidate folder: the online model folder's files with the chosen chooser's
    meter.json (its record as `train_beats.fit_meter` writes one, plus the incumbent's F)."""
    import shutil

    from mw_lib.music import meter
    from mw_lib.music.train_beats import METER_WINDOW_ENDS_S

    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(folder, out)
    for name in ("meter_selection.md", "meter_selection.csv"):
        (out / name).unlink(missing_ok=True)
    chooser.record = {
        "variant": "online", "validation_f": float(best.validation_f_4sets),
        "validation_f_incumbent": float(inc.validation_f_4sets),
        "validation_f_without": float(without.validation_f_4sets),
        "validation_f_sets": {k: float(best[f"validation_f_{k.replace(' ', '_')}"]) for k in sets},
        "chosen_by": (f"highest validation F (the mean of the four validation sets' means) over the "
                      f"{N_SEEDS}-seed ensembles of mlp16 at weight decay {MLP_L2_GRID}; it replaces "
                      f"the shipped online chooser only when {MARGIN} higher (docs/beat_tracking.md, v11)"),
        "fit_on": f"training split: {n_sets} labelled online candidate sets (8-s windows) of {n_train} "
                  f"examples (a set is labelled when a candidate reaches F {meter.MIN_LABEL_F})",
        "chosen_on": f"{', '.join(sets)} (beatdata.validation_examples, {n_val} examples)",
        "validation_sets": list(sets), "model": best.model,
        "meter_constants": {"ratios": list(meter.RATIOS), "band": meter.BAND,
                            "min_label_f": meter.MIN_LABEL_F, "window_s": meter.WINDOW_S,
                            "check_s": meter.CHECK_S, "window_ends_s": list(METER_WINDOW_ENDS_S)},
        "n_train_examples": n_train, "n_validation_examples": n_val,
        "network_and_hmm_from": _shown(folder),
        "command": "python " + " ".join(sys.argv), "git_commit": commit, "git_clean": clean,
        "wall_clock_s": round(time.perf_counter() - t0, 1)}
    chooser.save(out)
    print(f"wrote {out}")


def _shown(folder: Path) -> str:
    folder = Path(folder).resolve()
    return str(folder.relative_to(REPO_ROOT) if folder.is_relative_to(REPO_ROOT) else folder)


def main(argv=None) -> int:
    import pickle
    import tempfile

    import pandas as pd

    from meter_refit import _weights_key

    from mw_lib.music import beatdata, meter
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.neural import CHECKPOINT_DIR, load_meter
    from mw_lib.music.train_beats import _git_commit, _online_candidate_sets, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(CHECKPOINT_DIR / "online"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--n-train", type=int, default=2280)
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/online_meter"))
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_online_meter_mlp.md"))
    parser.add_argument("--write", metavar="FOLDER", default=None,
                        help="when the best ensemble replaces the shipped chooser, write the model "
                             "folder with its meter.json here (the v11 candidate)")
    parser.add_argument("--smoke", action="store_true",
                        help="12 training and 8 validation examples, one seed, a temporary table")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    folder = Path(args.folder)
    if not (folder / "meter.json").is_file():
        parser.error(f"{folder} has no meter.json: the study needs the shipped online chooser as "
                     "its incumbent")
    commit, clean = _git_commit()
    n_seeds = 1 if args.smoke else N_SEEDS
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    if args.smoke:
        by_set = {}
        for ex in val:
            by_set.setdefault(ex.get("set", beatdata.VALIDATION_SPLIT_SET), []).append(ex)
        val = [ex for group in by_set.values() for ex in group[:2]]
        train = beatdata.build_split("train", 12, progress=False)
        cache = Path(tempfile.mkdtemp(prefix="online_meter_smoke_"))
        out = cache / "beat_online_meter_mlp.md"
    else:
        train = beatdata.build_split("train", args.n_train, progress=False)
        cache, out = Path(args.cache), Path(args.out)
    cache.mkdir(parents=True, exist_ok=True)
    key = _weights_key(folder)

    def cached(name, fn, jobs):
        path = cache / f"online_{name}_{key}.pkl"
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = _pool_map(fn, jobs, args.workers, f"online {name}", True)
        path.write_bytes(pickle.dumps(value))
        return value

    train_sets = cached(f"train{len(train)}", _online_candidate_sets,
                        [(folder, ex["mel"], ex["beats"]) for ex in train])
    val_act = cached(f"val{len(val)}", causal_activation, [(folder, ex["mel"]) for ex in val])
    print(f"cached in {time.perf_counter() - t0:.0f} s", flush=True)
    xs, ys = meter.labelled([s for per_example in train_sets for s in per_example])
    sets = list(set_means(np.zeros(len(val)), val))

    def row(model, l2, chooser, role):
        f = np.array(_pool_map(online_f, [(folder, a, ex["mel"], ex["beats"], chooser)
                                          for a, ex in zip(val_act, val)],
                               args.workers, f"online decode ({model}, l2 {l2})", False))
        out_row = {"model": model, "l2": l2, "role": role,
                   "validation_f_4sets": set_balanced_mean(f, val),
                   **{f"validation_f_{k.replace(' ', '_')}": v for k, v in set_means(f, val).items()}}
        print({k: out_row[k] for k in ("model", "l2", "role", "validation_f_4sets")}, flush=True)
        return out_row

    inc = load_meter("online", folder)
    rows = [row("none (filter alone)", None, None, "reference"),
            row(f"{'mlp16' if inc.hidden is not None else 'linear'} (incumbent meter.json)", inc.l2,
                inc, "incumbent")]
    fitted, members_of = {}, {}
    for l2 in MLP_L2_GRID:
        members = [meter.fit_mlp(xs, ys, l2, features=inc.features, seed=s) for s in range(n_seeds)]
        ens = meter.ensemble(members)
        ens.check = inc.check  # the shipped level check acts on its picks
        for m in members:
            m.check = inc.check
        fitted[l2], members_of[l2] = ens, members
        rows.append(row(f"mlp16 x {n_seeds} seeds (ensemble)", l2, ens, "candidate"))
    df = pd.DataFrame(rows)
    cand = df[df.role == "candidate"]
    best = cand.loc[cand.validation_f_4sets.idxmax()]
    for s, m in enumerate(members_of[best.l2]):
        rows.append(row(f"mlp16, seed {s}", float(best.l2), m, "single seed"))
    df = pd.DataFrame(rows)
    df["chosen"] = False
    df.loc[best.name, "chosen"] = True
    inc_row = df[df.role == "incumbent"].iloc[0]
    replaces = bool(best.validation_f_4sets >= inc_row.validation_f_4sets + MARGIN)
    singles = df[df.role == "single seed"]
    verdict = (f"Best ensemble: l2 {best.l2:g}, four-set F {best.validation_f_4sets:.4f} against the "
               f"incumbent's {inc_row.validation_f_4sets:.4f} "
               f"({best.validation_f_4sets - inc_row.validation_f_4sets:+.4f}; the declared margin "
               f"{MARGIN}): " + ("it replaces the incumbent chooser." if replaces else
                                 "the incumbent stays.")
               + f" Its {n_seeds} single seeds: {singles.validation_f_4sets.min():.4f}-"
               f"{singles.validation_f_4sets.max():.4f}.")
    if args.write and replaces and not args.smoke:
        write_candidate(folder, Path(args.write), fitted[best.l2], best, inc_row,
                        df[df.role == "reference"].iloc[0], sets, len(xs), len(train), len(val),
                        commit, clean, t0)
    df.to_csv(out.with_suffix(".csv"), index=False)
    out.write_text(
        f"Online level choosers for the model in `{_shown(folder)}` (recipe v11's study, "
        f"docs/beat_tracking.md): {n_seeds}-seed ensembles of the 16-unit MLP chooser "
        f"(`meter.ensemble`) over the shipped online features, fit on the training split's online "
        f"candidate sets ({len(xs)} labelled 8-s windows of {len(train)} examples) and scored by the "
        f"forward filter with the level check on validation data only ({len(val)} examples, four "
        "sets; `validation_f_4sets` is the mean of the four sets' means). `single seed` rows are the "
        "best ensemble's members, reported and never candidates. "
        f"`python tools/online_meter_mlp.py`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
        f"{(time.perf_counter() - t0) / 60:.0f} min. Rule (declared in docs/beat_tracking.md before "
        f"any online MLP chooser was fit): the best ensemble replaces the incumbent when it exceeds "
        f"it by at least {MARGIN}. " + verdict + "\n\n"
        + df.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(df.to_string())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
