"""The section beyond the paper: held-out real music, end to end through our beat tracker, tempo
changes, training seeds and the modulator selection, Table I from every start phase, the real-time
loop's robustness, beat tracking on real music and the plain-PPO low-level ablation. No verdicts."""

from __future__ import annotations

import numpy as np

from mw_lib.report.inputs import Inputs
from mw_lib.report.markdown import _bool, fmt, md_table
from mw_lib.report.verdicts import Section


def section_beyond(inp: Inputs) -> Section:
    body = []
    real = inp.csv("rhythm_real_music.csv")
    body += ["**Held-out real music** (public-domain dance tunes rendered with a General MIDI soundfont, "
             "60-200 BPM, beats from the score; none used in training):", ""]
    body += md_table(["reward", "tracks", "median Δt_max (s)", "mean dt_mean (s)", "mean beat F", "mean σ(ω̃)",
                      "share Δt_max < 0.1 s", "falls"],
                     [(r["reward"], fmt(r["tracks"]), fmt(r["dt_max_s_median"]), fmt(r["dt_mean_s_mean"]),
                       fmt(r["beat_f_measure_mean"]), fmt(r["omega_std_mean"]), fmt(r["share_dt_max_under_0_1"], 2),
                       fmt(r["falls"])) for r in real.to_dict("records")])
    e2e = inp.csv("rhythm_end_to_end.csv")
    body += ["", "**End to end through our beat tracker** (`python -m mw_lib dance` on the stand-ins' audio; "
             "the metrics against the tracked beats):", ""]
    body += md_table(["music", "tracked tempo (BPM)", "step f (Hz)", "fold", "tracked vs true beats, max (s)",
                      "Δt_max (s)", "beat F", "σ(ω̃)", "fell"],
                     [(r["music"], fmt(r["tempo_bpm_tracked"], 1), fmt(r["freq_hz"], 2), fmt(r["fold"], 2),
                       fmt(r["tracked_vs_true_beat_max_s"]), fmt(r["dt_max_s"]), fmt(r["beat_f_measure"]),
                       fmt(r["omega_std"]), fmt(_bool(r["fell"]))) for r in e2e.to_dict("records")])
    tc = inp.csv("rhythm_tempo_changes.csv")
    body += ["", "**Tempo changes** (synthetic beats with a tempo step at 10 s or a 3 % drift; metrics over "
             "the whole walk after the warm-up, step included):", ""]
    body += md_table(["track", "reward", "Δt_max (s)", "dt_mean (s)", "beat F", "σ(ω̃)", "fell"],
                     [(r["track"], r["reward"], fmt(r["dt_max_s"]), fmt(r["dt_mean_s"]), fmt(r["beat_f_measure"]),
                       fmt(r["omega_std"]), fmt(_bool(r["fell"]))) for r in tc.to_dict("records")])
    seeds_path = inp.path("tables/rhythm_seeds.csv", required=False)  # optional: only with extra seeds shipped
    body += ["", "**Training seeds** (Table I tracks; mean ± std over the shipped seeds of each modulator):", ""]
    if seeds_path is None:
        body += ["only seed 1 of each modulator is shipped (`tables/rhythm_seeds.csv` not written by notebook "
                 "07): no spread over seeds to report."]
    else:
        import pandas as pd

        seeds = pd.read_csv(seeds_path, header=[0, 1], index_col=[0, 1])

        def pm_(track_reward, col):
            mean, std = seeds.loc[track_reward, (col, "mean")], seeds.loc[track_reward, (col, "std")]
            return f"{mean:.3f} ± {std:.3f}" if np.isfinite(std) else f"{mean:.3f}"

        body += md_table(["track", "reward", "seeds", "Δt_max (s)", "σ(ω̃) (rad/s)", "beat F"],
                         [(t, r, fmt(int(seeds.loc[(t, r), ("dt_max_s", "count")])), pm_((t, r), "dt_max_s"),
                           pm_((t, r), "omega_std"), pm_((t, r), "beat_f_measure")) for t, r in seeds.index])
    sel_path = inp.path("tables/modulator_selection.csv", required=False)  # written when seeds are selected
    if sel_path is not None:
        import pandas as pd

        sel = pd.read_csv(sel_path)
        chosen = ", ".join(f"{r['reward']} seed {r['seed']}" for r in sel[sel["chosen"]].to_dict("records"))
        body += ["", f"The shipped modulators (Table I above) are the seeds chosen on the validation tracks "
                     f"(worst Δt_max over 5 tempos × 8 start phases; neither Table I nor the real music): {chosen}.", ""]
        body += md_table(["reward", "seed", "chosen", "worst Δt_max (s)", "worst σ(ω̃)", "mean σ(ω̃)",
                          "starts with Δt_max > 0.05 s"],
                         [(r["reward"], fmt(r["seed"]), "yes" if r["chosen"] else "", fmt(r["max_dt_max_s"]),
                           fmt(r["max_omega_std"]), fmt(r["mean_omega_std"]), fmt(r["starts_over_0.05_s"]))
                          for r in sel.to_dict("records")])
    sp_path = inp.path("tables/table1_start_phases.csv", required=False)  # notebook 07, start phases
    if sp_path is not None:
        import pandas as pd

        sp = pd.read_csv(sp_path)
        body += ["", "**Table I from every start phase** (each track walked again from evenly spread start "
                     "phases, its beats delayed by fractions of a step period; Table I above is one of them):", ""]
        body += md_table(["track", "reward", "starts", "median Δt_max (s)", "worst Δt_max (s)",
                          "starts with Δt_max > 0.05 s", "median σ(ω̃)", "worst σ(ω̃)", "falls"],
                         [(r["track"], r["reward"], fmt(r["starts"]), fmt(r["dt_max_median"]),
                           fmt(r["dt_max_worst"]), fmt(r["starts_over_50ms"]), fmt(r["omega_std_median"]),
                           fmt(r["omega_std_worst"]), fmt(r["falls"])) for r in sp.to_dict("records")])
    rob = inp.csv("realtime_median_filter_robot.csv")
    m8 = inp.metrics("08_realtime")
    body += ["", "**Robustness of the real-time loop**: the robot walking to a track with loud noise bursts "
             "(short tracker window), with and without the median filter:", ""]
    body += md_table(list(rob.columns), [[fmt(v) for v in r] for r in rob.itertuples(index=False)])
    body += ["", f"Audio underrun (the stream stalls, then returns): events {', '.join(m8['underrun_events']) or 'none'}."]
    bt = inp.csv("beat_tracking.csv")
    real_bt = bt[bt["set"].str.startswith("real music")]
    body += ["", "**Beat tracking on real music** (the test set: 24 public-domain tunes rendered with "
             "FluidR3_GM, beats from the score):", ""]
    body += md_table(["tracker", "F-measure", "CMLt", "AMLt", "tempo within 4 %", "octave errors"],
                     [(r.tracker, fmt(r.f_measure), fmt(r.cmlt), fmt(r.amlt), fmt(r.tempo_within_4pct, 2),
                       fmt(r.octave_errors)) for r in real_bt.itertuples()])
    # Optional: written by tools/test_uncertainty.py (the extended test set by tools/extended_test.py).
    unc = inp.csv("beat_test_uncertainty.csv", required=False)
    if unc is not None:
        rows = unc[unc["set"].str.startswith("real music")
                   & (unc["what"].eq("mean F") | unc["what"].str.startswith("dance: share"))]
        body += ["", "**What the test sets can resolve** (95 % bootstrap intervals over excerpts; the dance's "
                     "share of excerpts within 0.06 s of the true beats with its Wilson interval; the extended "
                     "test set is 96 more of Ryan's tunes, evaluated once, choosing nothing):", ""]
        body += md_table(["set", "tracker", "what", "n", "value", "95 % interval", "goal"],
                         [(r["set"], r["tracker"], "F-measure" if r["what"] == "mean F" else "dance within 0.06 s",
                           fmt(r["n"]), fmt(r["value"]), f"[{fmt(r['ci95_low'])}, {fmt(r['ci95_high'])}]",
                           "" if r["goal"] != r["goal"] else fmt(r["goal"], 2))
                          for r in rows.to_dict("records")])
    plain = inp.csv("frequency_tracking_plain.csv", required=False)  # optional: the ablation may be unshipped
    body += ["", "**Low-level ablation: plain joint-target PPO** (no foot-trajectory prior, shorter budget):", ""]
    if plain is not None:
        body += md_table(["f (Hz)", "mean deviation (Hz)", "variance", "speed (m/s)", "fell"],
                         [(fmt(r["freq_hz_cmd"], 1), f"{float(r['deviation_mean_hz']):+.3f}", fmt(r["deviation_var"], 4),
                           fmt(r["speed_mps"], 2), fmt(_bool(r["fell"]))) for r in plain.to_dict("records")])
    else:
        body += ["not shipped (`tables/frequency_tracking_plain.csv` not written by notebook 04)."]
    figs = [("real music: mean |Δt| per excerpt", inp.figure("rhythm_real_music.png")),
            ("the rhythm modulator through a tempo step", inp.figure("rhythm_tempo_step.png"))]
    return Section("beyond", "Beyond the paper", "Not in the paper.", body, figs, [])

