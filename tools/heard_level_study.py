"""v19's study (docs/beat_tracking.md): the online tracker's metrical level from the offline tracker
on the audio heard so far (`mw_lib.music.heard_level`), against the shipped online tracker, on the
four validation sets, and the online gates' perturbed validation tracks in the same emulation.

Both decoders read the shipped online ensemble's causal activation and the shipped online HMM and
level chooser; the candidate adds the shipped offline tracker's decisions (`HeardLevelConfig`, one
configuration, fixed before the run). Validation data only.

    python tools/heard_level_study.py [--workers 2] [--smoke]
    python tools/heard_level_study.py --phase-share 0.25   # v20 against v19 (docs/beat_tracking.md)

Writes results/tables/beat_heard_level.md (.csv), beat_heard_level_per_example.csv and
beat_heard_level_gates.md (.csv); --smoke runs 8 examples and 2 tracks into scratch/. With
--phase-share (v20: the decisions also move the phase at the filter's own level,
`HeardLevelConfig.phase_share`) the candidate is v20 and the incumbent v19, the shipped tracker,
on the same decisions (v7 alone reported beside them), and the tables are beat_heard_phase*.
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
CAUSAL, PHASE = "causal TCN, filter + level check (v7)", "heard level + phase (v20)"  # --phase-share's rows


def _decode_both(mel: np.ndarray, phase_share: float | None = None) -> dict:
    """Both decoders' beats (s) on one example's network input features, the candidate's moves
    and the offline decodes' wall times (s); with `phase_share`, v20's beats and moves on the same
    decisions too ('phase', 'phase_moves')."""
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
    out = {"base": base, "heard": res["beats"], "moves": len(res["moves"]), "decisions": len(dec),
           "decode_s": per_decode}
    if phase_share is not None:
        ph = filter_track_heard(act[:, 0], hmm, chooser, act[:, 1], mel, dec, phase_share=phase_share)
        out.update(phase=ph["beats"], phase_moves=len(ph["moves"]))
    return out


def _example_job(job):
    from mw_lib.music.evaluate import score_beats

    mel, beats, phase_share = job
    out = _decode_both(mel, phase_share)
    return (score_beats(beats, out["base"])["f_measure"], score_beats(beats, out["heard"])["f_measure"],
            out["moves"], out["decisions"], out["decode_s"],
            score_beats(beats, out["phase"])["f_measure"] if "phase" in out else None, out.get("phase_moves"))


def _gate_job(job):
    from mw_lib.music import evaluate as ev
    from mw_lib.music.activation import spectral_frames

    bpm, step, style, seed, kind, phase_share = job
    audio, sr, truth, change = ev.perturbed_tracks(bpm=bpm, step_bpm=step, style=style, seed=seed)[kind]
    out = _decode_both(spectral_frames(audio, sr), phase_share)
    names = (((PHASE, "phase"), (HEARD, "heard"), (CAUSAL, "base")) if phase_share is not None
             else ((HEARD, "heard"), (SHIPPED, "base")))
    return [{"perturbation": kind, "seed": seed, "decoder": name,
             "relock_s": ev.relock_time(truth, out[key], change),
             "held_share": ev.held_share(truth, out[key], change)}
            for name, key in names]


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
    parser.add_argument("--phase-share", type=float, default=None,
                        help="v20 against v19: the decisions also move the phase at the filter's own "
                             "level past this share of the beat (HeardLevelConfig.phase_share)")
    args = parser.parse_args(argv)
    ps = args.phase_share
    if ps is not None:
        HeardLevelConfig(phase_share=ps)  # refuses a bad share by name before anything runs
    t0 = time.perf_counter()
    commit, clean = _git_commit()
    out_dir = REPO_ROOT / ("scratch" if args.smoke else "results/tables")
    out_dir.mkdir(parents=True, exist_ok=True)
    val = beatdata.validation_examples(progress=False, n_mix=None, n_second=None)
    if args.smoke:
        val = val[::50][:8]
    scored = _pool_map(_example_job, [(ex["mel"], ex["beats"], ps) for ex in val], args.workers,
                       "validation", True)
    per = pd.DataFrame([{"set": ex["set"], "id": ex["id"], "f_shipped": s[0], "f_heard": s[1],
                         "moves": s[2], "decisions": s[3], "decode_s_mean": s[4],
                         **({"f_phase": s[5], "phase_moves": s[6]} if ps is not None else {})}
                        for ex, s in zip(val, scored)])
    rows = []
    names = (((CAUSAL, "f_shipped"), (HEARD, "f_heard"), (PHASE, "f_phase")) if ps is not None
             else ((SHIPPED, "f_shipped"), (HEARD, "f_heard")))
    for name, col in names:
        f = per[col].to_numpy()
        rows.append({"decoder": name, "validation_f_4sets": beatdata.set_balanced_mean(f, val),
                     **{f"validation_f_{k.replace(' ', '_')}": v
                        for k, v in beatdata.set_means(f, val).items()},
                     "share_f_ge_0.8": float(np.mean(f >= 0.8))})
    table = pd.DataFrame(rows)
    cand, incumbent = (PHASE, HEARD) if ps is not None else (HEARD, SHIPPED)
    f4 = table.set_index("decoder").validation_f_4sets
    gain = float(f4[cand] - f4[incumbent])
    perts = PERTURBATIONS[:1] if args.smoke else PERTURBATIONS
    gate_rows = sum(_pool_map(_gate_job, [(b, s, st, sd, kind, ps) for b, s, st, sd in perts
                                          for kind in ("phase jump", "tempo step")],
                              args.workers, "gate tracks", True), [])
    g = pd.DataFrame(gate_rows)
    summ = g.groupby(["perturbation", "decoder"], sort=False).agg(
        tracks=("seed", "size"), relock_median_s=("relock_s", "median"),
        relocked=("relock_s", lambda x: int(np.isfinite(x).sum())),
        held_share_mean=("held_share", "mean")).reset_index()
    gates_pass = gates_pass_rule(summ, cand, incumbent)
    verdict = (("replaces v19 (it then needs the stream's and the real-time gates and its one test "
                "evaluation)" if ps is not None else
                "replaces the shipped level check (it then needs its streaming implementation and "
                "its one test evaluation)") if gain >= 0.01 and gates_pass else "the shipped online tracker stays")
    dec_s = per.decode_s_mean[per.decisions > 0]
    cfg = dataclasses.asdict(HeardLevelConfig(phase_share=ps))
    if ps is not None:
        head = (f"v20 against v19 (the shipped online tracker) on validation data only ({len(val)} examples, "
                f"four sets weighed equally; `python tools/heard_level_study.py --phase-share {ps:g}`, commit "
                f"{commit[:7]}{'' if clean else ' + local changes'}, {(time.perf_counter() - t0) / 60:.0f} min). "
                f"All on the shipped online ensemble's causal activation, HMM and level chooser and the same "
                f"offline decisions ({cfg}); v20 also moves the phase at the filter's own level; v7 alone beside "
                "them. Rule (declared before the run): v20 wins only if its four-set F is at least 0.01 above "
                f"v19's and it passes the re-lock gates against v19 in the same emulation. Gain {gain:+.4f}; "
                f"gates {'pass' if gates_pass else 'fail'}: {verdict}. v20's moves: "
                f"{int(per.phase_moves.sum())} on {int((per.phase_moves > 0).sum())} examples (v19's "
                f"{int(per.moves.sum())}).\n\n")
    else:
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
    name = "beat_heard_phase" if ps is not None else "beat_heard_level"
    stem = out_dir / name
    table.to_csv(stem.with_suffix(".csv"), index=False)
    per.to_csv(out_dir / f"{name}_per_example.csv", index=False)
    stem.with_suffix(".md").write_text(head + table.to_markdown(index=False, floatfmt=".4f") + "\n")
    gstem = out_dir / f"{name}_gates"
    summ.to_csv(gstem.with_suffix(".csv"), index=False)
    gstem.with_suffix(".md").write_text(
        "The online gates' perturbed validation tracks (tools/online_decoder_gates.py's seeds 201-208: half a "
        "beat cut out at 15 s, and a tempo step at 15 s) decoded by each decoder in v19's emulation "
        f"(`python tools/heard_level_study.py{'' if ps is None else f' --phase-share {ps:g}'}`, commit "
        f"{commit[:7]}). Gate ({cand} against {incumbent}): median re-lock <= the incumbent's + "
        f"{RELOCK_SLACK_S:g} s, as many tracks re-locked, held share >= the incumbent's - {HELD_SLACK:g}: "
        f"{'pass' if gates_pass else 'fail'}. The block-cost gate is not measured here: the offline decode "
        "runs beside the audio thread, and a decision's application costs one state-vector write.\n\n"
        + summ.to_markdown(index=False, floatfmt=".3f") + "\n")
    print(stem.with_suffix(".md").read_text())
    print(gstem.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
