"""The reproduction report: every paper figure and table beside ours, with a verdict decided by code.

`build_report(inputs_root, own_root, out_path)` reads the files the notebooks wrote under
`inputs_root` (results/: tables/, metrics/, figures/) and notebook 09's own figures and metrics
under `own_root` (results/ in a full run, a scratch folder in a smoke run), and writes one
Markdown page. Every number in it is read from those files; the only numbers typed in here are
the paper's claims (`PAPER`, each with where the paper states it) and the thresholds that turn a
comparison into a verdict (below, each with its reason).

**Verdicts.** Each claim of the paper gets a `Verdict(level, reason, setup)`. The levels:

- `reproduced`: a claim of the paper, a number it gives or a behaviour it states, was tested on
  ours and holds by the stated criterion;
- `close`: it holds by the looser criterion given beside it;
- `not reproduced`: it was tested and holds by neither;
- `not tested`: the claim was not tested under the setup it is about (Table I's claims when the
  paper arm, `mw_lib.training.high_level.arm_configs('paper')`, has no results in
  `tables/table1_arms.csv`); the reason says what is missing;
- `illustration`: a diagram or figure with no claim to test (Fig. 2, 3, 4): the reason says what
  ours shows, and nothing is claimed reproduced.

A section's verdict is the worst of its claims' verdicts, in the order reproduced < close < not
tested < not reproduced; illustrations do not count unless a section has nothing else (then it is
an illustration), so an illustration never masks a failure.

**Setups.** Every verdict names its deciding setup (`Setup`: the arm or model, the data, the
seeds), shown beside it; a verdict whose setup names no data is refused (ValueError). The models
and seeds are read from the shipped sidecars (`checkpoints/*/policy.json`) and the tables.

**Table I's two arms.** `tables/table1_arms.csv` (columns arm, reward, seed, track, dt_max_s,
dt_mean_s, beat_f_measure, omega_std, fell) holds seeds of both arms: `paper` (the paper's setup,
nothing added) and `ours` (this project's additions). The Table I section's verdicts come from the
paper arm's means over seeds; the ours arm gets its own section, labelled as our improvement
(from that file, or from the shipped modulators of `tables/table1_rhythm_sync.csv` without it).

**Missing inputs.** Every input a section reads is required: a missing file raises
`MissingInputError` naming it, so a report can never carry a stale or invented number. A few
inputs are optional, because their absence is a documented state rather than a failure:
`tables/table1_arms.csv` (the two arms' seeds; without it Table I is `not tested` under the paper's
setup), `tables/rhythm_seeds.csv` (notebook 07 writes it only when extra training seeds are
shipped), `tables/frequency_tracking_plain.csv` (the plain-PPO low-level ablation, written by
notebook 04 only when that checkpoint is shipped), `tables/modulator_selection.csv` and
`tables/table1_start_phases.csv`; the report then says so in their place or leaves that table out.
`build_report(..., allow_missing=True)` instead replaces a section whose inputs are missing with a
visible "not available: <file> missing" line (for drafts; the notebook's default is False).

**Regenerating** the committed page: `python -m mw_lib report --committed` (the same call as
notebook 09: `build_report(RESULTS_DIR, RESULTS_DIR, RESULTS_DIR / "REPORT.md")`);
tests/test_report.py checks that it reproduces the committed page apart from its "Generated" line.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import subprocess
from pathlib import Path

import numpy as np

from mw_lib.errors import MwError

# ---------------------------------------------------------------------------------------------
# The paper's claims (the only numbers typed in), with where the paper states them.
# ---------------------------------------------------------------------------------------------

from mw_lib.paper import PAPER  # noqa: E402 (the paper's numbers, typed in once there)
from mw_lib.conventions import REWARDS  # noqa: E402
VERDICTS = ("reproduced", "close", "not tested", "not reproduced", "illustration")
# Severity order of worst(); illustrations stand outside it.
SEVERITY = ("reproduced", "close", "not tested", "not reproduced")
MARKS = {"reproduced": "✅", "close": "🟡", "not tested": "⚪", "not reproduced": "❌", "illustration": "🖼️"}

# ---------------------------------------------------------------------------------------------
# Thresholds that turn comparisons into verdicts.
# ---------------------------------------------------------------------------------------------

# Fig. 6 "close": the paper's bounds missed at one frequency at most, or every |mean| under twice
# the paper's bound.
FREQ_CLOSE_FACTOR = 2.0
# Fig. 7: the base-height range must fall with f: Spearman correlation of range against f at most
# this (reproduced); any negative correlation is "close".
BASE_HEIGHT_RHO = -0.9
# Fig. 5 / Fig. 1: two gaits are "distinct" when their strides (Fig. 5) or step frequencies
# (Fig. 1) differ by at least this factor.
DISTINCT_GAIT_RATIO = 1.5
# Table I, dt_max: ours within this of the paper's value is reproduced (two frames of the paper's
# 100-fps music grid, on which its own dt are quantized).
DT_MAX_TOL_S = 0.02
# ... within this absolute bound is close (the paper: "all three rewards achieved strong beat
# synchronization with low time difference"; a tenth of a second is a sixteenth note at 150 BPM).
DT_MAX_CLOSE_S = 0.1
# Table I, sigma(omega_tilde): ours within this of the paper's (rad/s) is reproduced ...
OMEGA_STD_TOL = 0.02
# ... under this is close (still 7x below the smallest sigma of the paper's ablation rewards).
OMEGA_STD_CLOSE = 0.1
# Table I ranking: the rhythm reward's dt_max may exceed another reward's by this much and still
# count as "best" (one frame of the 100-fps grid).
RANK_DT_TOL_S = 0.01
# Table I, the ablation rewards' sigma(omega_tilde) (0.707-3.832 rad/s in the paper): ours inside that
# span widened by this share is reproduced (the paper's own values spread over a factor 5) ...
ABLATION_OMEGA_REL_TOL = 0.1
# ... at least this many times the rhythm reward's on the same track is close (the qualitative
# claim, "greater frequency adjustments"; the paper's ratios are 16-96).
ABLATION_OMEGA_FACTOR = 2.0
# Fig. 8: beat F-measure (mir_eval, 70 ms) of the rhythm controller on mLO1 and mJS4.
FIG8_F_REPRODUCED = 0.9
FIG8_F_CLOSE = 0.7
# Fig. 9: share of beats whose lamp flash (+-50 ms) meets an RF kinematic beat.
FIG9_SHARE_REPRODUCED = 0.9
FIG9_SHARE_CLOSE = 0.5
# Real time: the loop keeps up when the real-time factor is at least this and at most this share
# of ticks miss their deadline.
REAL_TIME_FACTOR_MIN = 0.99
DEADLINE_MISS_SHARE_MAX = 0.01
# Fig. 2: beat tracking on the stand-ins (known beats): mir_eval F-measure of our offline tracker.
BEAT_F_REPRODUCED = 0.95
BEAT_F_CLOSE = 0.8
# Fig. 4: the stand-mode oscillators converge to 3 pi / 2 within this (rad); the feedback-free
# oscillator (G = 0.25) runs at sqrt(f^2 - (sigma G / 2 pi)^2) within this (Hz).
STAND_ERROR_RAD = 1e-3
CONSTANT_G_FREQ_TOL_HZ = 0.01


class MissingInputError(MwError, FileNotFoundError):
    """An input file of the report that does not exist (the message names it)."""


# Words that name no data: a setup whose data is one of these is refused.
NO_DATA = ("", "-", "none", "n/a", "na", "?", "unknown", "tbd")


@dataclasses.dataclass(frozen=True)
class Setup:
    """The setup that decided a verdict: which model (arm, checkpoint), which data, which seeds."""

    data: str
    """the data the numbers come from (tracks, frequencies, split): required"""
    model: str = ""
    """the arm or model (checkpoint) that produced them"""
    seeds: str = ""
    """the training seeds (and how they are combined)"""

    def __post_init__(self):
        for name in ("data", "model", "seeds"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"setup {name} must be a string, got {getattr(self, name)!r}")
        if self.data.strip().lower() in NO_DATA:
            raise ValueError(f"a verdict's setup must name its data, got data={self.data!r}")

    @classmethod
    def of(cls, setup) -> "Setup":
        """A Setup from a Setup or a dict with keys data and arm or model, seeds."""
        if isinstance(setup, Setup):
            return setup
        if isinstance(setup, dict):
            unknown = set(setup) - {"arm", "model", "data", "seeds"}
            if unknown:
                raise ValueError(f"setup keys must be arm/model, data, seeds; got {sorted(unknown)}")
            if "data" not in setup:
                raise ValueError(f"a verdict's setup must name its data, got {setup!r}")
            model = "; ".join(str(setup[k]) for k in ("arm", "model") if setup.get(k))
            return cls(data=str(setup["data"]), model=model, seeds=str(setup.get("seeds") or ""))
        raise ValueError(f"a verdict's setup must be a Setup or a dict naming its data, got {setup!r}")

    def text(self) -> str:
        return "; ".join(x for x in (self.model, self.data, self.seeds) if x)


@dataclasses.dataclass
class Verdict:
    level: str
    """one of VERDICTS"""
    reason: str
    """one line: the numbers and the criterion that decided it (for an illustration: what it shows)"""
    setup: Setup
    """the deciding setup (a Setup, or a dict with keys arm/model, data, seeds): required, with data"""

    def __post_init__(self):
        if self.level not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.level!r}")
        self.setup = Setup.of(self.setup)

    def markdown(self) -> str:
        return f"{MARKS[self.level]} **{self.level}**: {self.reason} · *setup:* {self.setup.text()}"


def worst(verdicts) -> str:
    """The worst level among verdicts (reproduced < close < not tested < not reproduced).
    Illustrations count only when there is nothing else: a section of illustrations only is an
    illustration, and an illustration never masks a failure."""
    levels = [v.level for v in verdicts]
    if not levels:
        raise ValueError("worst() of no verdicts")
    tested = [lvl for lvl in levels if lvl != "illustration"]
    return max(tested, key=SEVERITY.index) if tested else "illustration"


@dataclasses.dataclass
class Section:
    key: str
    """short id (used in the summary)"""
    title: str
    paper: str
    """what the paper claims (Markdown)"""
    body: list
    """Markdown lines of ours: tables, notes"""
    figures: list
    """[(caption, Path)] figures to link"""
    verdicts: list
    """[Verdict]; empty for the sections beyond the paper"""

    @property
    def level(self) -> str | None:
        return worst(self.verdicts) if self.verdicts else None


class Inputs:
    """Reads the report's input files, raising MissingInputError with the path when one is missing,
    and remembers every file it read."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.used: list[Path] = []

    def path(self, rel: str, required: bool = True) -> Path | None:
        p = self.root / rel
        if not p.is_file():
            if required:
                raise MissingInputError(f"{p} missing")
            return None
        if p not in self.used:
            self.used.append(p)
        return p

    def csv(self, name: str, required: bool = True):
        import pandas as pd

        p = self.path(f"tables/{name}", required)
        return None if p is None else pd.read_csv(p)

    def metrics(self, name: str) -> dict:
        return json.loads(self.path(f"metrics/{name}.json").read_text())

    def figure(self, name: str) -> Path:
        return self.path(f"figures/{name}")

    def sidecar(self, checkpoint: str, required: bool = True) -> dict | None:
        """The sidecar (policy.json) of a shipped checkpoint under checkpoints/."""
        p = self.path(f"checkpoints/{checkpoint}/policy.json", required)
        return None if p is None else json.loads(p.read_text())


# ---------------------------------------------------------------------------------------------
# Setups: what decided each verdict, read from the sidecars and tables.
# ---------------------------------------------------------------------------------------------

TABLE1_DATA = "Table I stand-ins mLO1, mJS4, mJB1 (test)"
ARMS_FILE = "table1_arms.csv"


def seeds_text(seeds) -> str:
    """'seed 2', 'seeds 1-3', 'seeds 1, 3'."""
    seeds = sorted({int(x) for x in seeds})
    if not seeds:
        return ""
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def _sidecar_seed(sc: dict):
    return sc.get("seed", (sc.get("ppo_config") or {}).get("seed"))


def modulator_arm(sc: dict) -> str:
    """The arm of a high-level sidecar: recorded since the arms exist; before, every modulator
    carried this project's additions (relative phases, footfall calibration): ours."""
    arm = sc.get("arm") or (sc.get("ppo_config") or {}).get("arm")
    if arm:
        return str(arm)
    cfg, mod = sc.get("ppo_config") or {}, sc.get("modulation_config") or {}
    added = (cfg.get("relative_phase_features") or cfg.get("calibrate_footfall")
             or mod.get("delta_omega_rate_cost") or mod.get("kinematic_phase_hz"))
    return "ours" if added else "paper"


def low_level_label(inp: Inputs, source: str) -> tuple[str, str]:
    """('low level <source>-G `low_level_<source>`', 'training seed N') from the shipped sidecar."""
    name = f"low_level_{source}"
    sc = inp.sidecar(name)
    grf = sc.get("grf_source") or (sc.get("task_config") or {}).get("grf_source", source)
    init = (sc.get("fine_tuned_from") or {}).get("folder") or sc.get("init_from")
    made = f" (fine-tuned from `{Path(str(init)).name}`)" if init else ""
    return f"low level {grf}-G `{name}`{made}", f"training {seeds_text([_sidecar_seed(sc)])}"


def modulator_label(inp: Inputs, rewards=("rhythm",)) -> tuple[str, str]:
    """('arm ours, shipped rhythm modulator `high_level_rhythm` + low level `low_level_sim`',
    'training seed 2') from the shipped sidecars."""
    scs = {r: inp.sidecar(f"high_level_{r}") for r in rewards}
    arms = sorted({modulator_arm(sc) for sc in scs.values()})
    lows = sorted({Path(str((sc.get("low_level") or {}).get("folder", "?"))).name for sc in scs.values()})
    names = ", ".join(f"`high_level_{r}`" for r in rewards)
    plural = "s" if len(rewards) > 1 else ""
    model = (f"arm {'/'.join(arms)}, shipped {'/'.join(rewards)} modulator{plural} {names} + low level "
             f"{', '.join(f'`{x}`' for x in lows)}")
    seeds = {r: _sidecar_seed(sc) for r, sc in scs.items()}
    if len(set(seeds.values())) == 1:
        seed = f"training {seeds_text(seeds.values())}" + (" of each" if len(rewards) > 1 else "")
    else:
        seed = "training " + ", ".join(f"{r} {seeds_text([s])}" for r, s in seeds.items())
    return model, seed


# ---------------------------------------------------------------------------------------------
# Formatting.
# ---------------------------------------------------------------------------------------------

def fmt(x, nd: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not np.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def _cell(v) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def md_table(headers, rows) -> list[str]:
    """Markdown table lines; '|' inside a cell is escaped."""
    lines = ["| " + " | ".join(_cell(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return lines


def _bool(v) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes")
    return bool(v)


# ---------------------------------------------------------------------------------------------
# The sections on the paper's figures and tables.
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# Beyond the paper.
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# The page.
# ---------------------------------------------------------------------------------------------

# Sections in report order: (key, builder, reads from 'inputs' or 'own').
SECTIONS = (
    ("fig1", None, "own"), ("fig2", section_fig2, "inputs"), ("fig3", None, "own"),
    ("fig4", section_fig4, "inputs"), ("fig5", section_fig5, "inputs"), ("fig6", section_fig6, "inputs"),
    ("fig7", section_fig7, "inputs"), ("grf", section_grf, "inputs"), ("table1", section_table1, "inputs"),
    ("fig8", section_fig8, "inputs"), ("realtime", section_realtime, "inputs"), ("fig9", None, "own"),
)


# Sections a builder makes besides its own key, placed right after it.
EXTRA_SECTIONS = {"table1": ("table1_ours",)}


def _rel(path: Path, start: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), Path(start).resolve())).as_posix()


def _git_commit(root: Path) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def collect_sections(inputs_root: Path, own_root: Path, allow_missing: bool = False):
    """Builds every section; returns (sections, missing, inputs, own). A missing input raises
    MissingInputError unless allow_missing, which records it and leaves the section out."""
    inp, own = Inputs(inputs_root), Inputs(own_root)
    built, missing = {}, []
    try:
        for s in section_own_figures(own, inp):
            built[s.key] = s
    except MissingInputError as err:
        if not allow_missing:
            raise
        for key in ("fig1", "fig3", "fig9"):
            missing.append((key, str(err)))
    for key, builder, _ in SECTIONS:
        if builder is None:
            continue
        try:
            made = builder(inp)
            for s in (made if isinstance(made, list) else [made]):
                built[s.key] = s
        except MissingInputError as err:
            if not allow_missing:
                raise
            missing.append((key, str(err)))
    try:
        built["beyond"] = section_beyond(inp)
    except MissingInputError as err:
        if not allow_missing:
            raise
        missing.append(("beyond", str(err)))
    order = [x for k, _, _ in SECTIONS for x in (k, *EXTRA_SECTIONS.get(k, ()))] + ["beyond"]
    return [built[k] for k in order if k in built], missing, inp, own


GENERATED_PREFIX = "Generated by `notebooks/09_report.ipynb` (`mw_lib.report.build_report`) at "


def render_markdown(sections, missing, out_path: Path, inp: Inputs, own: Inputs, smoke: bool = False) -> str:
    """The page, its links relative to out_path's folder. Only its "Generated" line (GENERATED_PREFIX)
    carries the generation time and the git commit."""
    out_dir = Path(out_path).parent
    from mw_lib import REPO_ROOT

    lines = ["# Reproduction report: \"Music-Driven Legged Robots: Synchronized Walking to Rhythmic Beats\"", "",
             f"{GENERATED_PREFIX}{datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, git "
             f"`{_git_commit(REPO_ROOT)}`{' — SMOKE run (fewer rendered frames)' if smoke else ''}.", "",
             "Every number below is read from the files the notebooks wrote (listed at the end); the paper's "
             "claims and the verdict thresholds are the constants of `mw_lib/report.py`; each verdict names the "
             "setup (model, data, seeds) that decided it. Everything here is simulation (MuJoCo, our own Go1 "
             "model and training); the paper's Fig. 1, 5 and 9 and section IV-C are hardware. Verdicts: "
             "**reproduced** / **close** / **not reproduced** (a claim of the paper tested by a stated criterion), "
             "**not tested** (the claim was not tested under the setup it is about), **illustration** (a diagram "
             "or figure with no claim to test).",
             "", "## Summary", ""]
    rows = []
    for s in sections:
        if not s.verdicts:
            continue
        deciding = [v for v in s.verdicts if v.level == s.level]
        setups = list(dict.fromkeys(v.setup.text() for v in deciding))
        rows.append((s.title.split(":")[0], s.level, "; ".join(v.reason for v in deciding), " / ".join(setups)))
    for key, err in missing:
        rows.append((key, "not available", f"not available: {err}", "-"))
    lines += md_table(["paper item", "verdict", "deciding claim", "deciding setup"], rows)
    counts = {lvl: sum(r[1] == lvl for r in rows) for lvl in (*VERDICTS, "not available")}
    lines += ["", ", ".join(f"{n} {lvl}" for lvl, n in counts.items() if n) + ".", ""]
    for s in sections:
        lines += [f"## {s.title}", "", f"**Paper.** {s.paper}", "", "**Ours.**", ""] + s.body + [""]
        for caption, path in s.figures:
            lines += [f"![{caption}]({_rel(path, out_dir)})", f"*{caption}* (`{_rel(path, out_dir)}`)", ""]
        for v in s.verdicts:
            lines += [f"- {v.markdown()}"]
        lines += [""]
    for key, err in missing:
        lines += [f"## {key}", "", f"**not available: {err}** (built with allow_missing=True)", ""]
    lines += ["## Inputs", "", "Every file this report read:", ""]
    lines += [f"- `{_rel(p, out_dir)}`" for p in [*inp.used, *own.used]]
    return "\n".join(lines) + "\n"


def build_report(inputs_root: Path, own_root: Path, out_path: Path, allow_missing: bool = False,
                 smoke: bool = False, links_from: Path | None = None) -> dict:
    """Writes the report to out_path; returns {'path', 'verdicts' {key: level}, 'claims', 'missing',
    'inputs'}.

    inputs_root: where notebooks 01-08 wrote (results/); own_root: where notebook 09 wrote its
    figures and metrics. Raises MissingInputError naming the first missing input (unless
    allow_missing). Nothing is written when it raises. links_from: the folder the page's links and
    input paths are relative to (default: out_path's folder), so the committed page can be rebuilt
    elsewhere for comparison. The committed page: `python -m mw_lib report --committed`, i.e.
    build_report(RESULTS_DIR, RESULTS_DIR, RESULTS_DIR / "REPORT.md").
    """
    sections, missing, inp, own = collect_sections(inputs_root, own_root, allow_missing)
    out_path = Path(out_path)
    page = Path(links_from) / out_path.name if links_from is not None else out_path
    text = render_markdown(sections, missing, page, inp, own, smoke)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(text)
    return {"path": out_path, "verdicts": {s.key: s.level for s in sections if s.verdicts},
            "claims": {s.key: [dataclasses.asdict(v) for v in s.verdicts] for s in sections},
            "missing": missing, "inputs": [str(p) for p in [*inp.used, *own.used]]}
