"""v19's study (docs/beat_tracking.md): the online tracker's metrical level from the offline tracker
on the audio heard so far (`mw_lib.music.heard_level`), against the shipped online tracker, on the
four validation sets, and the online gates' perturbed validation tracks in the same emulation.

Both decoders read the shipped online ensemble's causal activation and the shipped online HMM and
level chooser; the candidate adds the shipped offline tracker's decisions (`HeardLevelConfig`, one
configuration, fixed before the run). Validation data only.

    python tools/heard_level_study.py [--workers 2] [--smoke]

Writes results/tables/beat_heard_level.md (.csv), beat_heard_level_per_example.csv and
beat_heard_level_gates.md (.csv); --smoke runs 8 examples and 2 tracks into scratch/.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from mw_lib import REPO_ROOT  # noqa: E402

SHIPPED, HEARD = "shipped online (causal TCN, filter + level check)", "heard level (v19)"


def _decode_both(mel: np.ndarray) -> dict:
    """Both decoders' beats (s) on one example's network input features, the candidate's moves
    and the offline decodes' wall times (s)."""
    from mw_lib.music.heard_level import HeardLevelConfig, filter_track_heard, offline_decisions
    from mw_lib.music.neural import filter_track, hmm_config, load_meter, load_model

    mel = mel.astype(np.float32)
    online, hmm, chooser = load_model("online"), hmm_config("online"), load_meter("online")
    act = online.activations(mel)
    base = filter_track(act[:, 0], hmm, chooser, act[:, 1], mel)["beats"]
    t0 = time.perf_counter()
    dec = offline_decisions(mel, load_model("offline"), hmm_config("offline"), load_meter("offline"),
                            HeardLevelConfig())
    per_decode = (time.perf_counter() - t0) / max(len(dec), 1)
    res = filter_track_heard(act[:, 0], hmm, chooser, act[:, 1], mel, dec)
    return {"base": base, "heard": res["beats"], "moves": len(res["moves"]), "decisions": len(dec),
            "decode_s": per_decode}


def _example_job(job):
    from mw_lib.music.evaluate import score_beats

    mel, beats = job
    out = _decode_both(mel)
    return (score_beats(beats, out["base"])["f_measure"], score_beats(beats, out["heard"])["f_measure"],
            out["moves"], out["decisions"], out["decode_s"])


def _gate_job(job):
    from mw_lib.music import evaluate as ev
    from mw_lib.music.activation import spectral_frames

    bpm, step, style, seed, kind = job
    audio, sr, truth, change = ev.perturbed_tracks(bpm=bpm, step_bpm=step, style=style, seed=seed)[kind]
    out = _decode_both(spectral_frames(audio, sr))
    return [{"perturbation": kind, "seed": seed, "decoder": name,
             "relock_s": ev.relock_time(truth, out[key], change),
             "held_share": ev.held_share(truth, out[key], change)}
            for name, key in ((HEARD, "heard"), (SHIPPED, "base"))]


def main(argv=None) -> int:
    import dataclasses

    import pandas as pd

    from mw_lib.music import beatdata
    from mw_lib.music.heard_level import HeardLevelConfig
    from mw_lib.music.train_beats import _git_commit, _pool_map

    sys.path.insert(0, str(REPO_ROOT / "tools"))
    from online_decoder_gates import HELD_SLACK, PERTURBATIONS, RELOCK_SLACK_S
    from online_decoder_gates import gates_pass as gates_pass_rule

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--smoke", action="store_true", help="8 examples, 2 tracks, tables to scratch/")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    out_dir = REPO_ROOT / ("scratch" if args.smoke else "results/tables")
    out_dir.mkdir(parents=True, exist_ok=True)
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    if args.smoke:
        val = val[::50][:8]
    scored = _pool_map(_example_job, [(ex["mel"], ex["beats"]) for ex in val], args.workers,
                       "validation", True)
    per = pd.DataFrame([{"set": ex["set"], "id": ex["id"], "f_shipped": s[0], "f_heard": s[1],
                         "moves": s[2], "decisions": s[3], "decode_s_mean": s[4]}
                        for ex, s in zip(val, scored)])
    rows = []
    for name, col in ((SHIPPED, "f_shipped"), (HEARD, "f_heard")):
        f = per[col].to_numpy()
        rows.append({"decoder": name, "validation_f_4sets": beatdata.set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v
                        for k, v in beatdata.set_means(f, val).items()},
                     "share_f_ge_0.8": float(np.mean(f >= 0.8))})
    table = pd.DataFrame(rows)
    gain = float(table.validation_f_4sets.iloc[1] - table.validation_f_4sets.iloc[0])
    perts = PERTURBATIONS[:1] if args.smoke else PERTURBATIONS
    gate_rows = sum(_pool_map(_gate_job, [(b, s, st, sd, kind) for b, s, st, sd in perts
                                          for kind in ("phase jump", "tempo step")],
                              args.workers, "gate tracks", True), [])
    g = pd.DataFrame(gate_rows)
    summ = g.groupby(["perturbation", "decoder"], sort=False).agg(
        tracks=("seed", "size"), relock_median_s=("relock_s", "median"),
        relocked=("relock_s", lambda x: int(np.isfinite(x).sum())),
        held_share_mean=("held_share", "mean")).reset_index()
    gates_pass = gates_pass_rule(summ, HEARD, SHIPPED)
    verdict = ("replaces the shipped level check (it then needs its streaming implementation and "
               "its one test evaluation)" if gain >= 0.01 and gates_pass else "the shipped online tracker stays")
    dec_s = per.decode_s_mean[per.decisions > 0]
    cfg = dataclasses.asdict(HeardLevelConfig())
    head = (f"v19 on validation data only ({len(val)} examples, four sets weighed equally; "
            f"`python tools/heard_level_study.py`, commit {commit[:7]}{'' if clean else ' + local changes'}, "
            f"{(time.perf_counter() - t0) / 60:.0f} min). Both decoders: the shipped online ensemble's causal "
            "activation, HMM and level chooser; the candidate adds the shipped offline tracker's level "
            f"decisions on the audio heard so far (`mw_lib.music.heard_level`, {cfg}). "
            f"Rule (declared before the run): the candidate wins only if its four-set F is at least 0.01 higher "
            f"and it passes the re-lock gates in the same emulation. Gain {gain:+.4f}; gates "
            f"{'pass' if gates_pass else 'fail'}: {verdict}. Mean time per offline decode "
            f"{dec_s.median():.2f} s median, {dec_s.max():.2f} s worst example (against the latency "
            f"{cfg['latency_s']} s; two busy cores). Moves made: {int(per.moves.sum())} on "
            f"{int((per.moves > 0).sum())} examples.\n\n")
    stem = out_dir / "beat_heard_level"
    table.to_csv(stem.with_suffix(".csv"), index=False)
    per.to_csv(out_dir / "beat_heard_level_per_example.csv", index=False)
    stem.with_suffix(".md").write_text(head + table.to_markdown(index=False, floatfmt=".4f") + "\n")
    gstem = out_dir / "beat_heard_level_gates"
    summ.to_csv(gstem.with_suffix(".csv"), index=False)
    gstem.with_suffix(".md").write_text(
        "The online gates' perturbed validation tracks (tools/online_decoder_gates.py's seeds 201-208: half a "
        "beat cut out at 15 s, and a tempo step at 15 s) decoded by both decoders in v19's emulation "
        f"(`python tools/heard_level_study.py`, commit {commit[:7]}). Gate: median re-lock <= the shipped's + "
        f"{RELOCK_SLACK_S:g} s, as many tracks re-locked, held share >= the shipped's - {HELD_SLACK:g}: "
        f"{'pass' if gates_pass else 'fail'}. The block-cost gate is not measured here: the offline decode "
        "runs beside the audio thread, and a decision's application costs one state-vector write.\n\n"
        + summ.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(stem.with_suffix(".md").read_text())
    print(gstem.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
