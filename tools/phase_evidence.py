"""Does anything tell the beat from the off-beat where the shipped offline decoder misses it?
Validation data only (the four sets of `beatdata.validation_examples`).

For each example: the shipped offline decode (network, HMM and level chooser as shipped), its
half-beat shift (`phase.half_shift`), their F-measures, and the cues of `phase.PHASE_FEATURES` on
the decoded grid, on its shift, on the true beats and on theirs. Reports
1. how often each cue sides with the true beats against their half-beat shift;
2. on the examples decoded on the off-beat (the shift scores >= OFF_BEAT_GAIN higher), how often
   each cue sides with the shift (the truth) against the decoded grid;
3. the four-set F of the decode, of the better of decode and shift per example (the bound of any
   global phase choice), and of logistic phase choosers fit on these validation examples
   themselves (in-sample, optimistic: an upper bound of such a chooser, not a candidate);
4. local phase: the four-set F of the chosen level decoded again with phase jumps allowed
   (`phase.decode_level_with_jumps`) at each log probability of JUMP_LOG_PROBS (-inf: the level's
   own decode, which must reproduce the shipped decode's F).

    python tools/phase_evidence.py [--folder results/checkpoints/beat_tracker/offline] [--workers 2]

Writes --out (.md) and its per-example CSV beside it. Nothing is shipped.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

OFF_BEAT_GAIN = 0.3
L2_GRID = (1e-3, 1e-2, 1e-1)
MARGINS = (0.0, 1.0, 2.0, 3.0)
JUMP_LOG_PROBS = (-np.inf, -100.0, -50.0, -25.0, -15.0)


def decode(job) -> dict:
    """Worker: the shipped offline decode of one example (folder, mel, true beats in s)."""
    from mw_lib.music import phase
    from mw_lib.music.envelope import FPS
    from mw_lib.music.evaluate import score_beats
    from mw_lib.music.neural import hmm_config, load_meter, load_model, offline_decode

    folder, mel, beats = job
    mel = mel.astype(np.float32)
    model, hmm = load_model("offline", folder), hmm_config("offline", folder)
    act = model.activations(mel)
    times, levels = offline_decode(act, mel, hmm, load_meter("offline", folder))
    level = next((lv for lv in levels if lv["chosen"]), {"ratio": 1.0, "bpm": 0.0})
    grid = (times - hmm.beat_offset_s) * FPS
    sig = phase.Signals.of(act[:, 0], act[:, 1], mel)
    shift = phase.half_shift(grid, sig.act.size)
    truth = np.asarray(beats, float) * FPS
    jumps = [score_beats(beats, phase.decode_level_with_jumps(act[:, 0], hmm, level["ratio"], level["bpm"], lj)
                         / FPS + hmm.beat_offset_s)["f_measure"] for lj in JUMP_LOG_PROBS]
    return {"f_decoded": score_beats(beats, times)["f_measure"],
            "f_shift": score_beats(beats, shift / FPS + hmm.beat_offset_s)["f_measure"],
            "f_jumps": jumps,
            "d_decoded": phase.pair_features(sig, grid), "d_truth": phase.pair_features(sig, truth)}


def main(argv=None) -> int:
    import pandas as pd

    from mw_lib.music import beatdata, phase
    from mw_lib.music.beatdata import set_balanced_mean, set_means
    from mw_lib.music.train_beats import _git_commit, _pool_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=str(REPO_ROOT / "results/checkpoints/beat_tracker/offline"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=str(REPO_ROOT / "results/tables/beat_phase_evidence.md"))
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    folder = Path(args.folder)
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    res = _pool_map(decode, [(folder, ex["mel"], ex["beats"]) for ex in val], args.workers,
                    "phase evidence", True)
    names = phase.PHASE_FEATURES
    f0 = np.array([r["f_decoded"] for r in res])
    f1 = np.array([r["f_shift"] for r in res])
    dd = np.array([r["d_decoded"] for r in res])
    dt = np.array([r["d_truth"] for r in res])
    sets = list(set_means(f0, val))
    off = f1 >= f0 + OFF_BEAT_GAIN

    # 1 and 2: a cue sides with the truth when the truth's value is the higher (d_truth < 0: the
    # shift of the truth has less) or, on the off-beat decodes, when the shift's is (d_decoded > 0).
    cue_rows = []
    for k, name in enumerate(names):
        ok_t, ok_d = np.isfinite(dt[:, k]), np.isfinite(dd[:, k]) & off
        cue_rows.append({
            "cue": name,
            **{f"truth_over_shift_{s.replace(' ', '_')}": float(np.mean(dt[ok_t & np.array([e['set'] == s for e in val]), k] < 0))
               for s in sets},
            "truth_over_shift_all": float(np.mean(dt[ok_t, k] < 0)),
            "off_beat_decodes_cue_for_shift": f"{int(np.sum(dd[ok_d, k] > 0))} of {int(ok_d.sum())}"})

    # 3: the decode, the bound of a global phase choice, and in-sample logistic choosers.
    def row(name, f, n_shift=0, n_right=0):
        return {"decoder": name, "validation_f_4sets": set_balanced_mean(f, val),
                **{f"validation_f_{s.replace(' ', '_')}": v for s, v in set_means(f, val).items()},
                "shifted": n_shift, "shifted_rightly": n_right}

    better = f1 > f0
    f_rows = [row("shipped decode", f0), row("better of decode and shift (bound)", np.maximum(f0, f1),
                                             int(better.sum()), int(better.sum()))]
    ok = np.all(np.isfinite(dd), axis=1)
    okt = np.all(np.isfinite(dt), axis=1)
    for label, (x, y, sym) in {"on the decodes (label: the better grid; with bias)": (dd[ok], better[ok].astype(float), False),
                               "on the true beats and their shift (antisymmetric)": (dt[okt], np.zeros(okt.sum()), True)}.items():
        for l2 in L2_GRID:
            w, b, std = phase.fit(x, y, l2, symmetric=sym)
            lo = np.full(len(val), -np.inf)
            lo[ok] = (dd[ok] / std) @ w + b
            for m in MARGINS:
                s = lo > m
                f_rows.append(row(f"logistic fit {label}, l2 {l2:g}, margin {m:g} (in-sample)",
                                  np.where(s, f1, f0), int(s.sum()), int((s & better).sum())))
    n_choosers = len(f_rows)
    fj = np.array([r["f_jumps"] for r in res])
    for k, lj in enumerate(JUMP_LOG_PROBS):
        f_rows.append(row(f"phase jumps: the chosen level decoded again, jump log p {lj:g}"
                          + (" (no jumps: the shipped decode)" if not np.isfinite(lj) else ""), fj[:, k]))
    cues, fs = pd.DataFrame(cue_rows), pd.DataFrame(f_rows)
    per = pd.DataFrame({"id": [e["id"] for e in val], "set": [e["set"] for e in val],
                        "f_decoded": f0, "f_shift": f1,
                        **{f"d_decoded_{n}": dd[:, k] for k, n in enumerate(names)},
                        **{f"d_truth_{n}": dt[:, k] for k, n in enumerate(names)}})
    out = Path(args.out)
    per.to_csv(out.with_suffix(".csv"), index=False)
    best = fs.iloc[2:n_choosers].validation_f_4sets.max()
    jump_gain = fs.iloc[n_choosers + 1:].validation_f_4sets.max() - fs.iloc[n_choosers].validation_f_4sets
    out.write_text(
        f"Phase evidence for the offline decoder in `{folder.relative_to(REPO_ROOT) if folder.is_relative_to(REPO_ROOT) else folder}`, "
        f"validation data only ({len(val)} examples, four sets). `python tools/phase_evidence.py`, commit "
        f"{commit[:7]}{'' if clean else ' + local changes'}, {(time.perf_counter() - t0) / 60:.0f} min. "
        f"Cues: `mw_lib.music.phase.PHASE_FEATURES`. {int(off.sum())} examples are decoded on the "
        f"off-beat (the half-beat shift scores >= {OFF_BEAT_GAIN} higher).\n\n"
        "**How often each cue sides with the true beats** against their half-beat shift (per set and "
        "over all), and on the off-beat decodes, with the shift (the truth) against the decoded grid:\n\n"
        + cues.to_markdown(index=False, floatfmt=".2f") + "\n\n"
        f"**Four-set F** of the decode, of each example's better of decode and shift (the bound of "
        f"any global phase choice: {f_rows[1]['validation_f_4sets'] - f_rows[0]['validation_f_4sets']:+.4f}), "
        f"and of logistic choosers fit on these validation examples themselves (in-sample, so "
        f"optimistic; the best reaches {best:.4f} against the decode's {f_rows[0]['validation_f_4sets']:.4f}), "
        f"and of the chosen level decoded again with phase jumps allowed (`phase.decode_level_with_jumps`; "
        f"the best jump setting against the same decode without jumps: {jump_gain:+.4f}):\n\n"
        + fs.to_markdown(index=False, floatfmt=".4f") + "\n")
    print(cues.to_string())
    print(fs[["decoder", "validation_f_4sets", "shifted", "shifted_rightly"]].to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
