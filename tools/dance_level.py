"""Recipe v13's study (docs/beat_tracking.md): the dance's metrical level by expected coverage
(`mw_lib.music.dance_level`), judged on validation data only.

For every validation example (the four sets of `beatdata.validation_examples`) the shipped offline
model's candidate levels (cached by `tools/meter_features.py`, the same cache) are scored by the
shipped chooser; for each delta in `dance_level.DELTA_GRID` the dance's level is `dance_pick`'s
and the dance proxy is the one `train_beats.choose_dance_fmin` scores (`evaluate.ideal_footfall_dt_max`,
the beats folded with `tempo.DANCE_FMIN_HZ`, 5-18 s): the share of examples whose every true beat
has a step within 0.06 s, each set's share averaged over the sets. delta = inf is the shipped
dance (the chooser's pick). Also the oracle (some candidate's steps cover every true beat), each
delta's beat F-measure of the beats it steps to, the share of examples whose level it moved and
its mean step-frequency ratio to the chooser's pick. Writes --out (.md and .csv).

    python tools/dance_level.py [--folder results/checkpoints/beat_tracker/offline] [--workers 2]
        [--write FOLDER]

Rule (declared before this study was run): the delta with the highest share wins (ties to the
larger delta, the smaller change); it replaces the shipped dance only when its share exceeds
delta = inf's by at least MARGIN. --write FOLDER writes the winner's `dance_level.json` there (only
when it wins).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

MARGIN = 0.01


def main(argv=None) -> int:
    import pandas as pd
    from meter_features import _shown, _write_table, cached_candidates, provenance, with_bar_features

    from mw_lib.music import beatdata, dance_level
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import ideal_footfall_dt_max
    from mw_lib.music.neural import hmm_config, load_meter, tempo_of_beats
    from mw_lib.music.tempo import DANCE_FMIN_HZ, tempo_to_step_freq
    from mw_lib.music.train_beats import _git_commit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cache", default=str(REPO_ROOT / "scratch/meter_features"))
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_dance_level.md"))
    parser.add_argument("--write", metavar="FOLDER", default=None,
                        help="when the best delta replaces the shipped dance, write its "
                             f"{dance_level.FILE} here")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    folder = Path(args.folder)
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    raw = cached_candidates(folder, Path(args.cache), "val", val, args.workers)
    sets_f = with_bar_features(raw)
    chooser = load_meter("offline", folder)
    keep = np.arange(len(chooser.features))
    offset = hmm_config("offline", folder).beat_offset_s

    rows_by_delta = {d: [] for d in dance_level.DELTA_GRID}
    oracle, scored = [], []
    for ex, r, cands in zip(val, raw, sets_f):
        if not cands:
            continue
        beats = [c["beats_f"] / FPS + offset for c in cands]
        dt = np.array([ideal_footfall_dt_max(b, ex["beats"], DANCE_FMIN_HZ) for b in beats])
        if np.isnan(dt).all():  # no true beat in the window: not scored, as choose_dance_fmin
            continue
        scored.append(ex)
        oracle.append(float(np.nanmin(dt) <= dance_level.TOL_S))
        probs = chooser.probabilities([{**c, "features": c["features"][keep]} for c in cands])
        window = dance_level.coverage_window(r["act"].shape[0] / FPS)
        f_pick = int(np.argmax(probs))
        f_freq = tempo_to_step_freq(tempo_of_beats(beats[f_pick]), fmin=DANCE_FMIN_HZ)[0]
        expected = dance_level.expected_coverage(beats, probs, DANCE_FMIN_HZ, window)
        for d in dance_level.DELTA_GRID:
            k = dance_level.pick_by_coverage(expected, probs, d) if math.isfinite(d) else f_pick
            freq = tempo_to_step_freq(tempo_of_beats(beats[k]), fmin=DANCE_FMIN_HZ)[0]
            rows_by_delta[d].append((float(dt[k] <= dance_level.TOL_S), cands[k]["f"], float(k != f_pick),
                                     freq / f_freq))
    sets = list(set_means(np.zeros(len(scored)), scored))

    def row(name, within, extra):
        return {"dance_level": name, "share_dt_max_le_0_06": set_balanced_mean(within, scored),
                **{f"share_{k.replace(' ', '_')}": v for k, v in set_means(within, scored).items()},
                **extra}

    rows = [{**row("oracle (some candidate's steps)", np.array(oracle), {}), "role": "bound"}]
    for d, vals in rows_by_delta.items():
        v = np.array(vals)
        rows.append({**row("chooser's pick (shipped)" if not math.isfinite(d) else f"expected coverage, delta {d:g}",
                           v[:, 0], {"delta": d, "beat_f": set_balanced_mean(v[:, 1], scored),
                                     "share_level_moved": float(v[:, 2].mean()),
                                     "step_freq_ratio_mean": float(v[:, 3].mean())}),
                     "role": "incumbent" if not math.isfinite(d) else "candidate"})
    df = pd.DataFrame(rows)
    cand = df[df.role == "candidate"]
    best = cand.loc[cand.sort_values(["share_dt_max_le_0_06", "delta"], ascending=[False, False]).index[0]]
    inc = df[df.role == "incumbent"].iloc[0]
    replaces = bool(best.share_dt_max_le_0_06 >= inc.share_dt_max_le_0_06 + MARGIN)
    df["chosen"] = False
    df.loc[best.name, "chosen"] = True
    verdict = (f"Best: delta {best.delta:g}, share {best.share_dt_max_le_0_06:.4f} against the shipped "
               f"dance's {inc.share_dt_max_le_0_06:.4f} ({best.share_dt_max_le_0_06 - inc.share_dt_max_le_0_06:+.4f}; "
               f"the declared margin {MARGIN}): "
               + ("it replaces the shipped dance's level." if replaces else "the shipped dance stays."))
    if args.write and replaces:
        out = dance_level.save(Path(args.write), float(best.delta), {
            "chosen_by": f"the largest validation dance share (dt_max <= {dance_level.TOL_S} s of the "
                         f"folded beats, each set's share averaged over the sets) over delta in "
                         f"{[str(d) for d in dance_level.DELTA_GRID]}; it replaces the chooser's pick only "
                         f"when {MARGIN} higher (docs/beat_tracking.md, v13)",
            "chosen_on": f"{', '.join(sets)} (beatdata.validation_examples, {len(scored)} scored examples)",
            "validation_share": float(best.share_dt_max_le_0_06),
            "validation_share_incumbent": float(inc.share_dt_max_le_0_06),
            "validation_share_sets": {k: float(best[f"share_{k.replace(' ', '_')}"]) for k in sets},
            "fmin_hz": DANCE_FMIN_HZ, "chooser_from": _shown(folder),
            "command": "python " + " ".join(sys.argv), "git_commit": commit, "git_clean": clean,
            "wall_clock_s": round(time.perf_counter() - t0, 1)})
        print(f"wrote {out}")
    _write_table(Path(args.out), df,
        f"The dance's metrical level (recipe v13's study, docs/beat_tracking.md) for the model in "
        f"`{_shown(folder)}`, on validation data only ({len(scored)} examples with a true beat in "
        "5-18 s, four sets): the share of examples whose every true beat in 5-18 s has a step "
        f"within {dance_level.TOL_S} s when the robot steps on the level's beats folded into "
        f"[{DANCE_FMIN_HZ}, 4] Hz (`share_dt_max_le_0_06`: each set's share averaged over the sets). "
        "`expected coverage, delta d`: `dance_level.dance_pick` moves off the chooser's pick when "
        "another level's expected coverage is more than d higher; `beat_f`: the F-measure of the "
        "beats the dance steps to; `step_freq_ratio_mean`: its step frequency over the chooser's "
        "pick's. " + provenance(commit, clean, t0) + " Rule (declared in docs/beat_tracking.md before "
        f"the study ran): the best delta replaces the shipped dance's level when its share is at "
        f"least {MARGIN} higher. " + verdict)
    print(df.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
