"""The sections on the building blocks and the low level: the music features (Fig. 2), the oscillator
loop (Fig. 4), the low level's gaits, frequency tracking and base height (Fig. 5, 6, 7) and the GRF
estimator with the initial phases (section III-C)."""

from __future__ import annotations

import numpy as np

from mw_lib.paper import PAPER
from mw_lib.report.inputs import Inputs, low_level_label
from mw_lib.report.markdown import _bool, fmt, md_table
from mw_lib.report.thresholds import (BASE_HEIGHT_RHO, CONSTANT_G_FREQ_TOL_HZ, DISTINCT_GAIT_RATIO,
                                      FREQ_CLOSE_FACTOR, STAND_ERROR_RAD)
from mw_lib.report.verdicts import MissingInputError, Section, Setup, Verdict


def section_fig2(inp: Inputs) -> Section:
    bt = inp.csv("beat_tracking.csv")
    fig = inp.figure("fig2_music_features.png")
    rows = bt  # every tracker the notebook compared (ours, classic, librosa, madmom when installed)
    body = md_table(["set", "tracker", "tracks", "F-measure", "CMLt", "AMLt", "median tempo error (%)"],
                    [(r.set, r.tracker, fmt(r.tracks), fmt(r.f_measure), fmt(r.cmlt), fmt(r.amlt),
                      fmt(r.tempo_error_median_pct, 2)) for r in rows.itertuples()])
    ours = bt[(bt["set"] == "stand-ins") & (bt["tracker"] == "ours offline")]
    if ours.empty:
        raise MissingInputError(f"{inp.root / 'tables/beat_tracking.csv'} has no 'stand-ins, ours offline' row")
    f, n = float(ours["f_measure"].iloc[0]), int(ours["tracks"].iloc[0])
    return Section("fig2", "Fig. 2: music features", (
        "Envelope, beats, the beat train smoothed by a 1-D convolution and the interpolated beat "
        "phase (3π/2 on each beat) at 100 Hz, for 3 s of 120-BPM music. A visualization: no number."),
        body, [("our Fig. 2 (120-BPM stand-in)", fig)],
        [Verdict("illustration", "a visualization with no claim to test: ours draws the same four features "
                                 "(envelope, tracked beats, smoothed beat train, phase reaching 3π/2 on every "
                                 f"beat) for 3 s of the 120-BPM stand-in; the beats under it are tracked, and "
                                 f"our offline tracker finds the {n} stand-ins' known beats with F = {f:.3f} "
                                 "(table above; not a claim of the paper)",
                 Setup(model="our offline beat tracker (shipped, `checkpoints/beat_tracker/offline`)",
                       data=f"mJS4 stand-in ({PAPER['table1_bpm']['mJS4']:g} BPM), a 3-s clip; F over the {n} "
                            "stand-ins (test)"))])


def section_fig4(inp: Inputs) -> Section:
    m = inp.metrics("02_oscillator")
    fig = inp.figure("fig4_oscillator_loop.png")
    err = float(m["stand_final_error_rad"])
    rows, worst_err, freqs = [], 0.0, []
    for key in sorted(k for k in m if k.startswith("constant_g_freq_hz_at_")):
        f_cmd = float(key.rsplit("_", 1)[1])
        expected = np.sqrt(f_cmd ** 2 - 0.25 ** 2)  # sigma G / 2 pi = 2 pi 0.25 / 2 pi
        worst_err = max(worst_err, abs(m[key] - expected))
        rows.append((fmt(f_cmd, 1), fmt(m[key]), fmt(expected)))
        freqs.append(f"{f_cmd:g}")
    # What the figure shows is the equation against its own integral: a check of our integrator
    # (it fails loudly if the integration is wrong), not a claim of the paper.
    integrated = err < STAND_ERROR_RAD and worst_err < CONSTANT_G_FREQ_TOL_HZ
    setup = Setup(model="our oscillators (`mw_lib` phase oscillators integrated at 1 kHz, no robot)",
                  data=f"the oscillator equation alone: stand mode, and G = 0.25 at f = {', '.join(freqs)} Hz",
                  seeds="deterministic")
    verdicts = [Verdict("illustration" if integrated else "not reproduced",
                        "a diagram with no claim to test: ours draws the phase ring with φ̇ = ω̃ − σG(cos φ + ξ) "
                        "faster in [π/2, 3π/2) and slower in the other half, and compares the equation with "
                        f"its own integral: stand mode (ω̃ = 1, σ = 4, ξ = 1) holds every phase at 3π/2 "
                        f"(final error {err:.1e} rad, check < {STAND_ERROR_RAD:g}); feedback-free (G = 0.25) "
                        f"oscillators run at √(f² − 0.25²) Hz (largest error {worst_err:.4f} Hz, check < "
                        f"{CONSTANT_G_FREQ_TOL_HZ})" + ("" if integrated else ": the integrator FAILS its check"),
                        setup)]
    body = ["Feedback-free oscillator (G = 0.25), measured against the analytic mean frequency:", ""]
    body += md_table(["f command (Hz)", "measured (Hz)", "√(f² − 0.25²) (Hz)"], rows)
    body += ["", f"M-based start: final diagonal-pair error {fmt(m.get('trot_m_based_final_diagonal_error_rad'), 4)} rad; "
             f"without intervention {fmt(m.get('trot_no_intervention_final_diagonal_error_rad'), 4)} rad."]
    return Section("fig4", "Fig. 4: the oscillator phase loop", (
        "φ̇ = ω̃ − σ G (cos φ + ξ): the phase accelerates in [π/2, 3π/2) at landing and decelerates in "
        "the other half; swing [0, π), stance [π, 2π). A diagram: no number."),
        body, [("our Fig. 4", fig)], verdicts)


def paper_freqs_data(rows, what: str = "the paper's six frequencies") -> str:
    """'the paper's six frequencies 1.5-4 Hz at v = 0.8 m/s (test frequencies)' from the rows."""
    freqs = sorted(float(r["freq_hz_cmd"]) for r in rows)
    span = f"{freqs[0]:g}-{freqs[-1]:g} Hz" if len(freqs) > 2 else " and ".join(f"{f:g}" for f in freqs) + " Hz"
    return f"{what} {span} at v = {PAPER['vx_mps']:g} m/s (the test frequencies; validation used those between)"


def section_fig5(inp: Inputs) -> Section:
    ft = inp.csv("frequency_tracking.csv")
    fig = inp.figure("fig5_film_strips.png")
    model, seeds = low_level_label(inp, "sim")
    lo, hi = ft[ft.freq_hz_cmd == 1.5].iloc[0], ft[ft.freq_hz_cmd == 4.0].iloc[0]
    ratio = float(lo.stride_m / hi.stride_m)
    fell = _bool(lo.fell) or _bool(hi.fell)
    body = md_table(["f (Hz)", "stride (m)", "duty factor", "base-height range (cm)", "fell"],
                    [(fmt(r.freq_hz_cmd, 1), fmt(r.stride_m), fmt(r.duty_factor), fmt(100 * r.base_height_range_m, 1),
                      fmt(_bool(r.fell))) for r in (lo, hi)])
    level = "reproduced" if ratio >= DISTINCT_GAIT_RATIO and not fell else "not reproduced"
    return Section("fig5", "Fig. 5: gait film strips at 4.0 and 1.5 Hz", (
        "Five frames every 10 frames of a 60-fps video at 4.0 and 1.5 Hz (hardware): diverse gaits."),
        body, [("our Fig. 5 (simulation, same frame spacing)", fig)],
        [Verdict(level, f"stride at 1.5 Hz is {ratio:.2f}× that at 4.0 Hz, {'a fall' if fell else 'no fall'}: "
                        f"{'two distinct gaits' if level == 'reproduced' else 'not two distinct gaits'} "
                        f"(criterion: ratio ≥ {DISTINCT_GAIT_RATIO}, no fall)",
                 Setup(model=model, data=paper_freqs_data([lo, hi], "two of the paper's frequencies,"),
                       seeds=seeds))])


def freq_verdict(rows, label: str, setup) -> Verdict:
    """The Fig. 6 criterion on rows with deviation_mean_hz, deviation_var, fell; setup: the deciding
    Setup (or dict)."""
    bound, var_bound = PAPER["freq_dev_mean_hz"], PAPER["freq_dev_var"]
    dev = np.array([abs(float(r["deviation_mean_hz"])) for r in rows])
    var = np.array([float(r["deviation_var"]) for r in rows])
    fell = np.array([_bool(r["fell"]) for r in rows])
    ok = (dev < bound) & (var < var_bound) & ~fell
    text = (f"{label}: |mean deviation| ≤ {dev.max():.3f} Hz, variance ≤ {var.max():.4f}, "
            f"{int(fell.sum())} falls; paper's bounds (< {bound} Hz, < {var_bound}) met at {int(ok.sum())} of {len(ok)} f")
    missed = [f"{float(r['freq_hz_cmd']):g}" for r, k in zip(rows, ok) if not k and "freq_hz_cmd" in r]
    if missed:
        text += f" (missed at {', '.join(missed)} Hz)"
    if ok.all():
        return Verdict("reproduced", text, setup)
    if (not fell.any()) and ((~ok).sum() <= 1 or (dev < FREQ_CLOSE_FACTOR * bound).all()):
        return Verdict("close", text + f" (close: one miss at most, or all under {FREQ_CLOSE_FACTOR:g}× the bound)",
                       setup)
    return Verdict("not reproduced", text, setup)


def section_fig6(inp: Inputs) -> Section:
    ft = inp.csv("frequency_tracking.csv")
    figs = [("Fig. 6(a): G_RF at 2 Hz with touchdowns", inp.figure("fig6a_grf_touchdowns.png")),
            ("Fig. 6(b): deviation per f", inp.figure("fig6b_frequency_deviation.png"))]
    rows = ft.to_dict("records")
    model, seeds = low_level_label(inp, "sim")
    body = md_table(["f (Hz)", "measured (Hz)", "mean deviation (Hz)", "paper: mean", "variance", "paper: variance",
                     "speed (m/s)", "fell"],
                    [(fmt(r["freq_hz_cmd"], 1), fmt(r["freq_hz_measured"]), f"{r['deviation_mean_hz']:+.3f}",
                      f"< {PAPER['freq_dev_mean_hz']}", fmt(r["deviation_var"], 4), f"< {PAPER['freq_dev_var']}",
                      fmt(r["speed_mps"], 2), fmt(_bool(r["fell"]))) for r in rows])
    return Section("fig6", "Fig. 6: frequency tracking of the low level", (
        f"v = 0.8 m/s, f = 1.5 ... 4.0 Hz: mean frequency deviation < {PAPER['freq_dev_mean_hz']} Hz and "
        f"variance < {PAPER['freq_dev_var']} at every f (section IV-A)."),
        body, figs, [freq_verdict(rows, "ours (G from the simulator)",
                                  Setup(model=model, data=paper_freqs_data(rows), seeds=seeds))])


def section_fig7(inp: Inputs) -> Section:
    ft = inp.csv("frequency_tracking.csv").sort_values("freq_hz_cmd")
    fig = inp.figure("fig7_base_height.png")
    f, rng = ft["freq_hz_cmd"].to_numpy(float), ft["base_height_range_m"].to_numpy(float)
    rho = float(np.corrcoef(np.argsort(np.argsort(f)), np.argsort(np.argsort(rng)))[0, 1])
    monotone = bool(np.all(np.diff(rng) < 0))
    level = "reproduced" if rho <= BASE_HEIGHT_RHO else "close" if rho < 0 else "not reproduced"
    model, seeds = low_level_label(inp, "sim")
    body = md_table(["f (Hz)", "base-height mean (m)", "range (cm)"],
                    [(fmt(a, 1), fmt(m), fmt(100 * r, 1)) for a, m, r in
                     zip(f, ft["base_height_mean_m"], rng)])
    return Section("fig7", "Fig. 7: base height against step frequency", (
        "(a) base height at 2 Hz over 5 s shows good stability; (b) the range of base height "
        "decreases with increasing frequency (no numbers given)."),
        body, [("our Fig. 7", fig)],
        [Verdict(level, f"range from {100 * rng[0]:.1f} cm at {f[0]:g} Hz to {100 * rng[-1]:.1f} cm at {f[-1]:g} Hz, "
                        f"Spearman ρ = {rho:.2f}{' (strictly decreasing)' if monotone else ''} "
                        f"(reproduced at ρ ≤ {BASE_HEIGHT_RHO}, close at ρ < 0)",
                 Setup(model=model, data=paper_freqs_data(ft.to_dict("records")),
                       seeds=seeds))])


def section_grf(inp: Inputs) -> Section:
    m = inp.metrics("05_grf_estimator")
    by_source = inp.csv("05_frequency_tracking_by_source.csv")
    mse = inp.csv("05_estimator_mse.csv")
    settle = inp.csv("05_settling.csv")
    figs = [("frequency deviation per G source", inp.figure("05_fig6b_deviation_by_source.png")),
            ("G_RF per G source", inp.figure("05_fig6a_grf_rf_by_source.png")),
            ("G_sim against G_pred", inp.figure("05_grf_prediction_trace.png")),
            ("settling into a trot from standing", inp.figure("05_settling.png"))]
    body = ["Estimator MSE on held-out rollouts (against the simulator's G):", ""]
    body += md_table(["rollouts of", "samples", "MSE estimator", "MSE constant 0.25", "MSE contact × c", "R²"],
                     [(r["rollouts_of"], fmt(r["samples"]), fmt(r["mse_estimator"], 4), fmt(r["mse_constant_0.25"], 4),
                       fmt(r["mse_contact_x_c"], 4), fmt(r["r2_estimator"])) for r in mse.to_dict("records")])
    body += ["", "Fig. 6 protocol per G source (each policy runs on the G it was trained with):", ""]
    rows = []
    verdicts = []
    for source in ("sim", "predicted", "constant"):
        sel = by_source[by_source.grf_source == source].to_dict("records")
        if not sel:
            raise MissingInputError(f"{inp.root / 'tables/05_frequency_tracking_by_source.csv'} has no {source!r} rows")
        dev = max(abs(float(r["deviation_mean_hz"])) for r in sel)
        var = max(float(r["deviation_var"]) for r in sel)
        model, seeds = low_level_label(inp, source)
        rows.append((source, model, f"{dev:.3f}", f"{var:.4f}", fmt(sum(_bool(r["fell"]) for r in sel))))
        if source == "predicted":  # the claim: the estimator stands in for force sensors
            verdicts.append(freq_verdict(sel, "G predicted", Setup(model=model, data=paper_freqs_data(sel),
                                                                   seeds=seeds)))
        if source == "constant":  # a baseline: the paper claims nothing of its frequency tracking
            base = freq_verdict(sel, "G constant 0.25", Setup(model=model, data=paper_freqs_data(sel), seeds=seeds))
    body += md_table(["G source", "policy", "max |mean deviation| (Hz)", "max variance", "falls"], rows)
    body += ["", f"Baseline, not a claim of the paper (it only says a constant G degrades the oscillators to "
                 f"feedback-free clocks): {base.reason}."]
    body += ["", "Settling into a steady trot after a walk command from standing (M-based initial phases "
             "against none):", ""]
    body += md_table(list(settle.columns), [[fmt(v, 2) if isinstance(v, float) else v for v in r]
                                            for r in settle.itertuples(index=False)])
    sim_m, sim_s = m.get("settle_sim_M_median_s"), m.get("settle_sim_stand_median_s")
    if sim_m is None or sim_s is None:
        raise MissingInputError(f"{inp.root / 'metrics/05_grf_estimator.json'} lacks settle_sim_* keys")
    share_m, share_s = m.get("settle_sim_M_settled_share", 0), m.get("settle_sim_stand_settled_share", 0)
    faster = (np.isfinite(sim_m) and (not np.isfinite(sim_s) or sim_m < sim_s)) or share_m > share_s
    sim_settle = settle[settle["grf_source"] == "sim"]
    freqs = ", ".join(f"{f:g}" for f in sorted(set(sim_settle["freq_hz"].astype(float))))
    runs = sorted(set(sim_settle["runs"].astype(int)))
    model, seeds = low_level_label(inp, "sim")
    verdicts.append(Verdict("reproduced" if faster else "not reproduced",
                            f"with the M-based initial phases the sim policy trots after a median {fmt(sim_m, 2)} s "
                            f"({100 * share_m:.0f} % settled) against {fmt(sim_s, 2)} s ({100 * share_s:.0f} %) "
                            "without (criterion: faster, or more runs settled)",
                            Setup(model=model, data=f"walk commands from standing at f = {freqs} Hz, "
                                                    f"{'/'.join(map(str, runs))} robots each (settling table)",
                                  seeds=seeds)))
    return Section("grf", "Section III-C: the GRF estimator (and the initial-phase setup)", (
        "A network predicting G from proprioception (joint states, contact indicators), trained "
        "online with MSE and a curriculum ρ = iteration / N, lets the feedback oscillators run "
        "without force sensors; a constant G = 0.25 degrades them to feedback-free clocks. The "
        "initial phases of eq. 7 let the tracker converge quickly to a stable gait (no numbers given)."),
        body, figs, verdicts)

