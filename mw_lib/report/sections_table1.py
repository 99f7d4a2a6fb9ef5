"""The sections on the high level: Table I under the paper's setup (the paper arm) and with this
project's additions (the ours arm), with the helpers that turn seeds into cells and claims, and Fig. 8
(beat alignment of the shipped rhythm modulator on Table I's tracks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mw_lib.conventions import REWARDS
from mw_lib.paper import PAPER
from mw_lib.report.inputs import ARMS_FILE, TABLE1_DATA, Inputs, modulator_label, seeds_text
from mw_lib.report.markdown import _bool, fmt, md_table
from mw_lib.report.thresholds import (ABLATION_OMEGA_FACTOR, ABLATION_OMEGA_REL_TOL, DT_MAX_CLOSE_S,
                                      DT_MAX_TOL_S, FIG8_F_CLOSE, FIG8_F_REPRODUCED, OMEGA_STD_CLOSE,
                                      OMEGA_STD_TOL, RANK_DT_TOL_S)
from mw_lib.report.verdicts import MissingInputError, Section, Setup, Verdict


def _table1(inp: Inputs):
    t1 = inp.csv("table1_rhythm_sync.csv")
    t1["track"] = t1["music"].str.split().str[0]
    return t1


T1_METRICS = ("dt_max_s", "omega_std", "dt_mean_s", "beat_f_measure")
T1_TRACKS = tuple(PAPER["table1_bpm"])


def table1_cells(records) -> dict:
    """{(track, reward): {metric: [values over seeds], 'fell': [...], 'seed': [...]}} from rows with
    track (or music, 'mLO1 (89.6)'), reward, the T1_METRICS, fell and optionally seed."""
    cells = {}
    for r in records:
        track = str(r.get("track", r.get("music"))).split()[0]
        c = cells.setdefault((track, str(r["reward"])), {k: [] for k in (*T1_METRICS, "fell", "seed")})
        for k in T1_METRICS:
            c[k].append(float(r[k]))
        c["fell"].append(_bool(r["fell"]))
        if r.get("seed") is not None and np.isfinite(float(r["seed"])):
            c["seed"].append(int(r["seed"]))
    return cells


def _mean(cell, key) -> float:
    return float(np.mean(cell[key]))


def _pm(cell, key, nd: int = 3) -> str:
    """'mean ± std' over seeds (sample std), the mean alone for one seed."""
    vals = np.asarray(cell[key], float)
    if vals.size > 1:
        return f"{vals.mean():.{nd}f} ± {vals.std(ddof=1):.{nd}f}"
    return f"{vals.mean():.{nd}f}"


def table1_seed_table(cells) -> list[str]:
    """One arm's Table I: mean ± std over seeds per track × reward, the paper's values beside."""
    rows = []
    for track, bpm in PAPER["table1_bpm"].items():
        for reward in REWARDS:
            c = cells.get((track, reward))
            paper = PAPER["table1"][(track, reward)]
            if c is None:
                rows.append((f"{track} ({bpm})", reward, "0", "-", f"{paper[0]:.2f}", "-", f"{paper[1]:.3f}",
                             "-", "-", "-"))
                continue
            rows.append((f"{track} ({bpm})", reward, seeds_text(c["seed"]) or str(len(c["dt_max_s"])),
                         _pm(c, "dt_max_s"), f"{paper[0]:.2f}", _pm(c, "omega_std"), f"{paper[1]:.3f}",
                         _pm(c, "dt_mean_s"), _pm(c, "beat_f_measure"),
                         f"{sum(c['fell'])} of {len(c['fell'])}"))
    return md_table(["music (BPM)", "reward", "seeds", "Δt_max (s)", "paper Δt_max", "σ(ω̃) (rad/s)",
                     "paper σ(ω̃)", "dt_mean (s)", "beat F", "falls"], rows)


def table1_claims(cells, who: str, setup_for) -> list[Verdict]:
    """The verdicts on Table I's claims from cells (table1_cells; means over seeds): per track the
    rhythm reward's Δt_max and σ(ω̃) against the paper's, the ranking (rhythm lowest σ(ω̃) and best
    Δt_max on every track) and the ablation rewards' σ(ω̃) (0.7-3.8 rad/s in the paper). A claim
    whose rows are missing is `not tested`. who labels the reasons; setup_for(rewards, tracks)
    returns each verdict's Setup."""
    verdicts = []
    for track in T1_TRACKS:
        c = cells.get((track, "rhythm"))
        p_dt, p_om = PAPER["table1"][(track, "rhythm")]
        setup = setup_for(("rhythm",), (track,))
        if c is None:
            verdicts.append(Verdict("not tested", f"{who}, {track}, rhythm reward: Δt_max and σ(ω̃) not "
                                                  f"tested: no {track}/rhythm rows", setup))
            continue
        dt, om, n, falls = _mean(c, "dt_max_s"), _mean(c, "omega_std"), len(c["fell"]), sum(c["fell"])
        over = f" (mean of {n} seeds)" if n > 1 else ""
        fall = (f"; {falls} of {n} seeds fell" if n > 1 else "; the robot fell") if falls else ""
        lvl_dt = ("reproduced" if dt <= p_dt + DT_MAX_TOL_S else "close" if dt <= DT_MAX_CLOSE_S else "not reproduced")
        lvl_om = ("reproduced" if om <= p_om + OMEGA_STD_TOL else "close" if om <= OMEGA_STD_CLOSE
                  else "not reproduced")
        verdicts.append(Verdict("not reproduced" if falls else lvl_dt,
                                f"{who}, {track}, rhythm reward: Δt_max {dt:.3f} s{over} vs the paper's {p_dt} s "
                                f"(reproduced within +{DT_MAX_TOL_S} s, close ≤ {DT_MAX_CLOSE_S} s){fall}", setup))
        verdicts.append(Verdict("not reproduced" if falls else lvl_om,
                                f"{who}, {track}, rhythm reward: σ(ω̃) {om:.3f}{over} vs the paper's {p_om} rad/s "
                                f"(reproduced within +{OMEGA_STD_TOL}, close ≤ {OMEGA_STD_CLOSE}){fall}", setup))
    # The ranking: the rhythm reward has the lowest sigma and the best alignment on every track.
    setup = setup_for(REWARDS, T1_TRACKS)
    missing = [f"{t}/{r}" for t in T1_TRACKS for r in REWARDS if (t, r) not in cells]
    if missing:
        verdicts.append(Verdict("not tested", f"{who}, ranking (paper: the rhythm reward has the lowest σ(ω̃) and "
                                              f"the best Δt_max on every track) not tested: no rows for "
                                              f"{', '.join(missing)}", setup))
    else:
        lowest_sigma, best_dt = [], []
        for track in T1_TRACKS:
            ours = cells[(track, "rhythm")]
            others = [cells[(track, r)] for r in REWARDS[1:]]
            lowest_sigma.append(all(_mean(ours, "omega_std") < _mean(o, "omega_std") for o in others))
            best_dt.append(all(_mean(ours, "dt_max_s") <= _mean(o, "dt_max_s") + RANK_DT_TOL_S for o in others))
        n = len(lowest_sigma)
        level = ("reproduced" if all(lowest_sigma) and all(best_dt) else
                 "close" if all(lowest_sigma) or all(best_dt) else "not reproduced")
        verdicts.append(Verdict(level, f"{who}, ranking: the rhythm reward has the lowest σ(ω̃) on "
                                       f"{sum(lowest_sigma)} of {n} tracks and the best Δt_max (within "
                                       f"{RANK_DT_TOL_S} s) on {sum(best_dt)} of {n} (paper: best on both, every "
                                       "track)", setup))
    # The ablation rewards' frequency adjustments: sigma 0.7-3.8 rad/s in the paper.
    p_sig = [PAPER["table1"][(t, r)][1] for t in T1_TRACKS for r in REWARDS[1:]]
    lo, hi = min(p_sig), max(p_sig)
    setup = setup_for(REWARDS[1:], T1_TRACKS)
    missing = [f"{t}/{r}" for t in T1_TRACKS for r in REWARDS if (t, r) not in cells]
    claim = f"Reward1/Reward2 σ(ω̃) {lo:.3f}-{hi:.3f} rad/s in the paper, far above the rhythm reward's"
    if missing:
        verdicts.append(Verdict("not tested", f"{who}, {claim}: not tested: no rows for {', '.join(missing)}", setup))
    else:
        sig = {(t, r): _mean(cells[(t, r)], "omega_std") for t in T1_TRACKS for r in REWARDS[1:]}
        inside = sum(lo * (1 - ABLATION_OMEGA_REL_TOL) <= v <= hi * (1 + ABLATION_OMEGA_REL_TOL) for v in sig.values())
        larger = sum(v >= ABLATION_OMEGA_FACTOR * _mean(cells[(t, "rhythm")], "omega_std") for (t, _), v in sig.items())
        k = len(sig)
        level = "reproduced" if inside == k else "close" if larger == k else "not reproduced"
        verdicts.append(Verdict(level, f"{who}, {claim}: ours {min(sig.values()):.3f}-{max(sig.values()):.3f} rad/s, "
                                       f"{inside} of {k} inside the paper's span ±{100 * ABLATION_OMEGA_REL_TOL:.0f} %, "
                                       f"{larger} of {k} at least {ABLATION_OMEGA_FACTOR:g}× the rhythm reward's on the "
                                       f"same track (reproduced: all {k} inside; close: all {k} at least "
                                       f"{ABLATION_OMEGA_FACTOR:g}×)", setup))
    return verdicts


def _arm_setup_for(arm: str, cells, note: str):
    """setup_for of table1_claims for one arm of tables/table1_arms.csv."""

    def setup_for(rewards, tracks):
        seeds = [s for t in tracks for r in rewards for s in (cells.get((t, r)) or {}).get("seed", [])]
        data = TABLE1_DATA if len(tracks) > 1 else f"{tracks[0]} stand-in (test)"
        return Setup(model=f"arm {arm}{note}, {'/'.join(rewards)} modulator{'s' if len(rewards) > 1 else ''}",
                     data=data, seeds=f"{seeds_text(seeds) or 'no seeds'}, mean over seeds")

    return setup_for


def _shipped_table1_body(t1, get, where: Path) -> list[str]:
    """The shipped modulators' Table I (one seed each, `none` beside)."""
    body = ["Δt_max (s) and σ(ω̃) (rad/s), ours / paper; `none` is δω = 0 (frequency matched, phase "
            "left where the gait started), not in the paper.", ""]
    rows = []
    for track, bpm in PAPER["table1_bpm"].items():
        row = [f"{track} ({bpm})"]
        for reward in (*REWARDS, "none"):
            r = get.get((track, reward))
            if r is None:
                raise MissingInputError(f"{where} has no row {track}/{reward}")
            paper = PAPER["table1"].get((track, reward))
            if paper:
                row += [f"{r['dt_max_s']:.3f} / {paper[0]:.2f}", f"{r['omega_std']:.3f} / {paper[1]:.3f}"]
            else:
                row += [f"{r['dt_max_s']:.3f}", f"{r['omega_std']:.3f}"]
        rows.append(row)
    headers = ["music (BPM)"] + [f"{r} {m}" for r in (*REWARDS, "none") for m in ("Δt_max", "σ(ω̃)")]
    body += md_table(headers, rows)
    floor = ", ".join(f"{get[(t, 'none')]['omega_std']:.3f}" for t in PAPER["table1_bpm"])
    body += ["", f"σ(ω̃) includes the music's own tempo changes: with δω = 0 (`none`) the oscillators run at "
                 f"the music's local tempo, and σ(ω̃) is {floor} rad/s on {' / '.join(PAPER['table1_bpm'])} "
                 "(the stand-ins' slow tempo drift), a floor for any modulator that stays on the beats."]
    body += ["", "Also measured: mean |Δt| and beat F-measure (70 ms) per track and reward:", ""]
    body += md_table(["track", "reward", "dt_mean (s)", "beat F", "fell"],
                     [(r["track"], r["reward"], fmt(r["dt_mean_s"]), fmt(r["beat_f_measure"]), fmt(_bool(r["fell"])))
                      for r in t1.to_dict("records")])
    return body


def section_table1(inp: Inputs) -> list[Section]:
    """Table I under the paper's setup (the paper arm of tables/table1_arms.csv: its verdicts) and
    the ours arm (our improvement, its own section and verdicts)."""
    import pandas as pd

    t1 = _table1(inp)
    get = {(r["track"], r["reward"]): r for r in t1.to_dict("records")}
    arms_path = inp.path(f"tables/{ARMS_FILE}", required=False)  # optional: the arms' seeds
    arms = pd.read_csv(arms_path) if arms_path is not None else None
    if arms is not None:
        wanted = {"arm", "reward", "seed", "track", "fell", *T1_METRICS}
        if not wanted <= set(arms.columns):
            raise MissingInputError(f"{arms_path} lacks columns {sorted(wanted - set(arms.columns))}")
    by_arm = {a: ([] if arms is None else arms[arms["arm"] == a].to_dict("records")) for a in ("paper", "ours")}

    # The paper's setup.
    paper_cells = table1_cells(by_arm["paper"])
    if paper_cells:
        body = [f"The paper arm (`mw_lib.training.high_level.arm_configs('paper')`: the paper's setup, nothing "
                f"added), mean ± std over seeds, from `tables/{ARMS_FILE}`:", ""]
        body += table1_seed_table(paper_cells)
        verdicts = table1_claims(paper_cells, "paper arm", _arm_setup_for("paper", paper_cells, ""))
    else:
        why = f"`tables/{ARMS_FILE}` is absent" if arms is None else f"`tables/{ARMS_FILE}` has no `paper` rows"
        body = [f"**Not tested under the paper's setup**: {why}. The paper arm "
                "(`mw_lib.training.high_level.arm_configs('paper')`: plain MLP, δω as it comes, no rate cost, no "
                "footfall calibration, no relative phases) has no results to read, so none of Table I's claims is "
                "decided here; the ours arm (next section) is our improvement, not the paper's setup."]
        setup = Setup(model=f"arm paper: no rows ({why.strip('`').replace('`', '')})", data=TABLE1_DATA)
        verdicts = [Verdict("not tested", f"rhythm reward's Δt_max and σ(ω̃) on {', '.join(T1_TRACKS)}: not tested "
                                          "under the paper's setup", setup),
                    Verdict("not tested", "ranking (the rhythm reward has the lowest σ(ω̃) and the best Δt_max on "
                                          "every track): not tested under the paper's setup", setup),
                    Verdict("not tested", "Reward1/Reward2 σ(ω̃) 0.7-3.8 rad/s: not tested under the paper's setup",
                            setup)]
    paper_section = Section("table1", "Table I: rhythm synchronization on three tracks × three rewards, the "
                                      "paper's setup", (
        "Δt_max 0.06 / 0.01 / 0.03 s and σ(ω̃) 0.045 / 0.040 / 0.043 rad/s with the rhythm reward on "
        "mLO1 / mJS4 / mJB1; Reward1 and Reward2 align too but with much larger σ(ω̃) (0.7-3.8 rad/s): the "
        "rhythm reward has the best Δt_max and the lowest σ(ω̃) on every track. Ours runs on synthesized "
        "stand-ins at the paper's tempos (AIST++ audio is not redistributable)."), body, [], verdicts)

    # The ours arm: our improvement.
    who = "ours arm (our improvement)"
    ours_cells = table1_cells(by_arm["ours"])
    if ours_cells:
        body = [f"The ours arm (`arm_configs('ours')`), mean ± std over seeds, from `tables/{ARMS_FILE}`:", ""]
        body += table1_seed_table(ours_cells)
        verdicts = table1_claims(ours_cells, who, _arm_setup_for("ours", ours_cells, " (our improvement)"))
        body += ["", "The shipped modulators (one seed each; Fig. 1, 3, 8, 9 and the real-time loop use them):", ""]
    else:
        def shipped_setup(rewards, tracks):
            model, seeds = modulator_label(inp, rewards)
            data = TABLE1_DATA if len(tracks) > 1 else f"{tracks[0]} stand-in (test)"
            return Setup(model=model + " (our improvement)", data=data, seeds=seeds)

        why = f"`tables/{ARMS_FILE}` is absent" if arms is None else f"`tables/{ARMS_FILE}` has no `ours` rows"
        body = [f"{why}: the shipped modulators (one seed each) decide this section's verdicts.", ""]
        verdicts = table1_claims(table1_cells(t1.to_dict("records")), who, shipped_setup)
    body += _shipped_table1_body(t1, get, inp.root / "tables/table1_rhythm_sync.csv")
    ours_section = Section("table1_ours", "Table I, ours arm: the same claims with this project's additions "
                                          "(our improvement, not the paper's setup)", (
        "Table I's claims (previous section), tested on the ours arm: the paper's rewards with this "
        "project's additions (`mw_lib.training.high_level.ARM_DIFFERENCES`: the relative-phase layer, the "
        "footfall calibration, a δω rate cost and bound, the cycle-mean filter). Not the paper's setup."),
        body, [("phase error and ω̃ on mJS4, every modulator", inp.figure("rhythm_phase_error_mJS4.png"))],
        verdicts)
    return [paper_section, ours_section]


def section_fig8(inp: Inputs) -> Section:
    t1 = _table1(inp)
    fig = inp.figure("fig8_beat_alignment.png")
    model, seeds = modulator_label(inp)
    verdicts, rows = [], []
    for track in ("mLO1", "mJS4"):
        r = t1[(t1.track == track) & (t1.reward == "rhythm")]
        if r.empty:
            raise MissingInputError(f"{inp.root / 'tables/table1_rhythm_sync.csv'} has no row {track}/rhythm")
        r = r.iloc[0]
        f = float(r["beat_f_measure"])
        rows.append((track, fmt(f), fmt(r["dt_mean_s"]), fmt(r["dt_max_s"])))
        level = "reproduced" if f >= FIG8_F_REPRODUCED else "close" if f >= FIG8_F_CLOSE else "not reproduced"
        verdicts.append(Verdict(level, f"{track}: beat F-measure {f:.3f} at ±70 ms (reproduced ≥ {FIG8_F_REPRODUCED}, "
                                       f"close ≥ {FIG8_F_CLOSE})",
                                Setup(model=model, data=f"{track} stand-in (test), one walk", seeds=seeds)))
    return Section("fig8", "Fig. 8: beat alignment on mLO1 and mJS4", (
        "4-s segments: the kinematic beats (peak G_RF per cycle) fall on the music beats: \"a strong "
        "correlation between the robot's action and the music\" (no number beyond Table I)."),
        md_table(["track", "beat F (70 ms)", "dt_mean (s)", "dt_max (s)"], rows),
        [("our Fig. 8 (rhythm reward)", fig)], verdicts)

