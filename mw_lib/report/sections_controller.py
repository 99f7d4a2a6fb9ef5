"""The sections on the whole controller: the real-time loop (section IV-C) and notebook 09's own
walks, the simulation counterparts of the hardware figures (Fig. 1, 9) and the hierarchy (Fig. 3)."""

from __future__ import annotations

import numpy as np

from mw_lib.paper import PAPER
from mw_lib.report.inputs import Inputs, low_level_label, modulator_label
from mw_lib.report.markdown import _bool, fmt, md_table
from mw_lib.report.thresholds import (DEADLINE_MISS_SHARE_MAX, DISTINCT_GAIT_RATIO, FIG9_SHARE_CLOSE,
                                      FIG9_SHARE_REPRODUCED, REAL_TIME_FACTOR_MIN)
from mw_lib.report.verdicts import Section, Setup, Verdict


def section_realtime(inp: Inputs) -> Section:
    m = inp.metrics("08_realtime")
    timing = inp.csv("realtime_timing.csv")
    latency = inp.csv("realtime_latency.csv")
    figs = [("compute time per component against its budget", inp.figure("realtime_timing.png")),
            ("latency compensation", inp.figure("realtime_latency.png")),
            ("median filter and noise bursts", inp.figure("realtime_median_filter.png")),
            ("audio underrun: walk on, stand, resume", inp.figure("realtime_underrun.png"))]
    body = md_table(["component", "calls", "budget (ms)", "median (ms)", "p99 (ms)", "max (ms)", "p99 / budget"],
                    [(r["component"], fmt(r["calls"]), fmt(r["budget_ms"], 1), fmt(r["median_ms"], 3),
                      fmt(r["p99_ms"], 3), fmt(r["max_ms"], 3), fmt(r["p99_of_budget"], 3))
                     for r in timing.to_dict("records")])
    rtf, misses, ticks = float(m["real_time_factor"]), int(m["deadline_misses"]), int(m["ticks"])
    over = [r["component"] for r in timing.to_dict("records") if float(r["p99_of_budget"]) > 1.0]
    body += ["", f"Wall clock, {fmt(m['timing_seconds'], 0)} s: real-time factor {rtf:.4f}, {misses} deadline misses "
             f"of {ticks} ticks; unthrottled (simulated clock) factor {fmt(m['unthrottled_real_time_factor'], 2)}; "
             f"machine load (1 min) {fmt(m.get('machine_load_1min'), 2)}; modulator: {m.get('modulator')}.", ""]
    keeps_up = rtf >= REAL_TIME_FACTOR_MIN and misses <= DEADLINE_MISS_SHARE_MAX * ticks
    modulator = str(m.get("modulator", ""))
    if "shipped" in modulator:
        model, seeds = modulator_label(inp)
    else:
        model, seeds = f"modulator: {modulator}", ""
    tracks = sorted(set(latency["track"].astype(str)), key=list(PAPER["table1_bpm"]).index)
    level = "reproduced" if keeps_up and not over else "close" if keeps_up else "not reproduced"
    verdicts = [Verdict(level, f"1000 / 100 / 20 Hz on this machine: p99 over budget for {over or 'no component'}; "
                               f"real-time factor {rtf:.3f} (≥ {REAL_TIME_FACTOR_MIN}), deadline misses "
                               f"{misses}/{ticks} (≤ {100 * DEADLINE_MISS_SHARE_MAX:g} %)",
                        Setup(model=model, data=f"mJS4 stand-in (notebook 08's timing track) for {fmt(m['timing_seconds'], 0)} s on the wall "
                                                f"clock, this machine (load {fmt(m.get('machine_load_1min'), 2)})",
                              seeds=seeds))]
    lat = int(m["max_latency_ms"])
    pe_c, pe_u = float(m["phase_error_signed_s_compensated"]), float(m["phase_error_signed_s_uncompensated"])
    dt_c, dt_u = float(m["dt_max_s_compensated"]), float(m["dt_max_s_uncompensated"])
    body += [f"Latency compensation at {lat} ms added latency (mean over the swept tracks): signed error of the "
             f"phase the high level used {pe_c:+.3f} s compensated, {pe_u:+.3f} s not; Δt_max {dt_c:.3f} s "
             f"compensated, {dt_u:.3f} s not.", ""]
    fixed = abs(pe_c) < 0.25 * lat / 1e3 and abs(pe_u) > 0.5 * lat / 1e3
    verdicts.append(Verdict("reproduced" if fixed and dt_c <= dt_u else "close" if fixed else "not reproduced",
                            f"timestamped phase: |phase error| {abs(pe_c):.3f} s with compensation against "
                            f"{abs(pe_u):.3f} s without at {lat} ms (criterion: under a quarter of the latency with, "
                            "over half without, and Δt_max no worse)",
                            Setup(model=model, data=f"Table I stand-ins {', '.join(tracks)} (test) at {lat} ms added "
                                                    "latency, simulated clock", seeds=seeds)))
    off1, off5 = int(m["burst_estimates_off_no_median"]), int(m["burst_estimates_off_median5"])
    mf = inp.csv("realtime_median_filter.csv")
    mf = mf[mf["tracker"] == "classic"]
    burst_s, window_s = float(mf["burst_s"].min()), float(mf["window_s"].min())
    body += [f"Median filter (5 estimates), short tracker window with noise bursts: tempo estimates off by "
             f"> 4 %: {off1} without, {off5} with.", ""]
    verdicts.append(Verdict("reproduced" if off5 < off1 or (off5 == off1 == 0) else "not reproduced",
                            f"median filter: {off1} → {off5} tempo estimates off by > 4 % under noise bursts"
                            + (" (the bursts moved no estimate: nothing to remove)" if off1 == 0 else ""),
                            Setup(model=f"the classic online tempo tracker, {window_s:g}-s window, median of 1 and 5",
                                  data=f"a synthetic track with {burst_s:g}-s white-noise bursts (no robot)",
                                  seeds="deterministic")))
    body += ["Latency sweep (simulated clock):", ""]
    body += md_table(["track", "latency (ms)", "compensate", "Δt_max (s)", "phase error signed (s)", "fell"],
                     [(r["track"], fmt(r["latency_ms"]), fmt(_bool(r["compensate"])), fmt(r["dt_max_s"]),
                       f"{float(r['music_phase_error_signed_s']):+.3f}", fmt(_bool(r["fell"])))
                      for r in latency.to_dict("records")])
    return Section("realtime", "Section IV-C: the real-time controller", (
        "On the robot: oscillators 1000 Hz, low level and GRF estimator 100 Hz (TorchScript), high level "
        "20 Hz, microphone input; remedies: a balanced music window, timestamped audio with the phase "
        "computed for the current time before each inference, a median filter over 5 tempo estimates. "
        "Claimed to run in real time on hardware (no timing numbers given)."),
        body, figs, verdicts)


def section_own_figures(own: Inputs, inp: Inputs) -> list[Section]:
    """Fig. 1, 9 and 3, made by notebook 09 (figures and metrics under its own output folder; the
    shipped modulator's sidecar from inp)."""
    m = own.metrics("09_report")

    def controller_setup(controller: str, data: str) -> Setup:
        if "shipped rhythm modulator" in controller:
            model, seeds = modulator_label(inp)
            return Setup(model=model, data=data, seeds=seeds)
        model, seeds = low_level_label(inp, "sim")
        return Setup(model=controller + f"; {model}", data=data, seeds=seeds)

    fig1, fig9, fig3 = own.figure("fig1_two_gaits.png"), own.figure("fig9_beat_lamp.png"), own.figure("fig3_hierarchy.png")
    g = m["fig1"]
    tracks = list(g["tracks"])
    freqs = [float(g["freq_hz"][t]) for t in tracks]
    ratio = max(freqs) / min(freqs)
    fell = any(g["fell"][t] for t in tracks)
    body1 = md_table(["track", "tempo (BPM)", "fold", "step frequency (Hz)", "fell"],
                     [(t, fmt(g["tempo_bpm"][t], 1), fmt(g["fold"][t], 2), fmt(g["freq_hz"][t], 2), fmt(g["fell"][t]))
                      for t in tracks])
    body1 += ["", f"Frames from the {g['controller']}."]
    s1 = Section("fig1", "Fig. 1: the robot walking to mLO1 and mJB1 (simulation counterpart)", (
        "Outdoors on a Go1: rhythm-synchronized walking to mLO1 (89.6 BPM) and mJB1 (181.8 BPM), two "
        "distinct gaits, the RF leg lit."), body1, [("our Fig. 1", fig1)],
        [Verdict("reproduced" if ratio >= DISTINCT_GAIT_RATIO and not fell else "not reproduced",
                 f"step frequencies {' and '.join(f'{f:.2f}' for f in freqs)} Hz ({ratio:.2f}×), "
                 f"{'a fall' if fell else 'no fall'} (criterion: ≥ {DISTINCT_GAIT_RATIO}×, no fall)",
                 controller_setup(g["controller"], f"{' and '.join(tracks)} stand-ins (test), true beats, one "
                                                   f"{fmt(m.get('seconds'), 0)}-s walk"))])
    a = m["fig9"]
    share = float(a["share_within_window"])
    level = "reproduced" if share >= FIG9_SHARE_REPRODUCED else "close" if share >= FIG9_SHARE_CLOSE else "not reproduced"
    body9 = [f"{a['track']} stand-in, {a['beats']} beats after {fmt(a['start_s'], 1)} s: the lamp (on within "
             f"±{1e3 * a['window_s']:.0f} ms of a beat) meets an RF kinematic beat on {100 * share:.0f} % of them; "
             f"beat-to-footfall signed mean {1e3 * a['dt_signed_mean_s']:+.0f} ms, max |Δt| "
             f"{1e3 * a['dt_max_s']:.0f} ms. {a['controller']}."]
    s9 = Section("fig9", "Fig. 9: key frames with a beat light beside the RF leg (simulation counterpart)", (
        "The robot suspended; a light strip near the sound source flashes on the music beats beside "
        "the RF leg's light strip: the footfall visibly meets the beat."), body9, [("our Fig. 9", fig9)],
        [Verdict(level, f"{100 * share:.0f} % of beats meet an RF footfall within the lamp's ±{1e3 * a['window_s']:.0f} ms "
                        f"(reproduced ≥ {100 * FIG9_SHARE_REPRODUCED:.0f} %, close ≥ {100 * FIG9_SHARE_CLOSE:.0f} %)",
                 controller_setup(a["controller"], f"{a['track']} stand-in (test), true beats, {a['beats']} beats "
                                                   f"after {fmt(a['start_s'], 1)} s of one walk"))])
    h = m["fig3"]
    body3 = [f"Drawn from {h['track']} at t = {fmt(h['t_s'], 2)} s of the rollout: θ = {fmt(h['theta'], 2)} rad, "
             f"φ = ({', '.join(fmt(p, 2) for p in h['phi'])}) rad, f_m = {fmt(h['f_m_hz'], 3)} Hz, δω = "
             f"{h['delta_omega']:+.3f} rad/s, ω̃ = {fmt(h['omega_tilde'], 3)} rad/s, G = "
             f"({', '.join(fmt(x, 2) for x in h['grf'])})."]
    finite = bool(np.all(np.isfinite(h["phi"])) and np.isfinite(h["theta"]))
    s3 = Section("fig3", "Fig. 3: the controller hierarchy", (
        "The hierarchy with the music phase ring (green dot: the current music frame) and the "
        "oscillator phase ring (four legs; oscillator 1, RF, bound to the beat). A diagram."),
        body3, [("our Fig. 3, drawn from a rollout", fig3)],
        [Verdict("illustration" if finite and not h["fell"] else "not reproduced",
                 "a diagram with no claim to test: ours draws the hierarchy (music ring, high level, oscillator "
                 "ring, low level) with every number taken from one instant of a real walk"
                 + ("" if finite and not h["fell"] else ": the walk FELL or its state is not finite"),
                 controller_setup(m["fig9"]["controller"], f"{h['track']} stand-in (test), t = {fmt(h['t_s'], 2)} s "
                                                           "of one walk"))])
    return [s1, s9, s3]

