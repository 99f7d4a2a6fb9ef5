"""Figures of notebook 05: the GRF estimator, the three G sources, and gait settling."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from mw_lib.evaluation import metrics as analysis
from mw_lib.go1 import constants as c
from mw_lib.plots.common import legend_outside

# One colour per G source, used in every figure.
SOURCE_COLORS = {"sim": "tab:blue", "predicted": "tab:orange", "constant": "tab:green"}
SOURCE_LABELS = {"sim": "simulated G", "predicted": "predicted G (estimator)",
                 "constant": "constant G = 0.25"}


def prediction_trace(trace: dict, legs=(0, 1, 2, 3), axes=None):
    """Plots G_sim and G_pred against time for `legs` (a trace from `rollout_predictions`)."""
    if axes is None:
        fig, axes = plt.subplots(len(legs), 1, figsize=(9, 1.6 * len(legs) + 0.6), sharex=True,
                                 squeeze=False)
        axes = axes[:, 0]
    for ax, leg in zip(axes, legs):
        ax.plot(trace["t"], trace["g_sim"][:, leg], color="k", lw=1.4, label=r"$G_{sim}$ (simulator)")
        ax.plot(trace["t"], trace["g_pred"][:, leg], color=SOURCE_COLORS["predicted"], lw=1.2,
                ls="--", label=r"$G_{pred}$ (estimator)")
        ax.set_ylabel(f"$G_{{{c.LEG_NAMES[leg]}}}$ (body w.)")
        ax.set_ylim(-0.05, 1.05)
    legend_outside(axes[0])
    axes[-1].set_xlabel("time (s)")
    return axes


def grf_rf_by_source(traces_by_source: dict, freq_hz: float, n_samples: int = 2500,
                     warmup_s: float = 3.0, axes=None):
    """Fig. 6(a) per G source: G_RF over `n_samples` physics steps at `freq_hz`, touchdowns dashed."""
    sources = list(traces_by_source)
    if axes is None:
        fig, axes = plt.subplots(len(sources), 1, figsize=(9, 1.7 * len(sources) + 0.5),
                                 sharex=True, squeeze=False)
        axes = axes[:, 0]
    for ax, source in zip(axes, sources):
        tr = traces_by_source[source]
        i = int(np.argmin(np.abs(np.asarray(tr["freqs_hz"]) - freq_hz)))
        dt = tr["dt"]
        start = int(round(warmup_s / dt))
        g = tr["grf"][i, start:start + n_samples, 0]
        t = np.arange(len(g)) * dt
        ax.plot(t, g, color=SOURCE_COLORS[source], lw=1.0)
        for td in analysis.touchdown_times(g, dt):
            ax.axvline(td, color="r", ls="--", lw=0.7)
        ax.set_ylabel(r"$G_{RF}$ (body w.)")
        ax.set_title(f"{SOURCE_LABELS[source]} · f = {tr['freqs_hz'][i]:.1f} Hz", fontsize=9)
    axes[-1].set_xlabel(f"time after the {warmup_s:.0f}-s warm-up (s)")
    return axes


def deviation_by_source(rows_by_source: dict, ax=None, target_hz: float = 0.05):
    """Fig. 6(b) per G source: mean frequency deviation +- its standard deviation against f."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 3.5))
    sources = list(rows_by_source)
    width = 0.12
    for k, source in enumerate(sources):
        rows = rows_by_source[source]
        f = np.array([r["freq_hz_cmd"] for r in rows])
        mean = np.array([r["deviation_mean_hz"] for r in rows])
        std = np.sqrt(np.array([r["deviation_var"] for r in rows]))
        fell = np.array([r["fell"] for r in rows])
        x = f + (k - (len(sources) - 1) / 2) * width
        ax.errorbar(x, mean, yerr=std, fmt="o", color=SOURCE_COLORS[source], capsize=3,
                    label=SOURCE_LABELS[source])
        if fell.any():
            ax.plot(x[fell], mean[fell], "x", color="k", ms=9)
    worst = max(abs(r["deviation_mean_hz"]) for rows in rows_by_source.values() for r in rows)
    return _deviation_axes(ax, worst, target_hz, "frequency deviation (Hz)")


def _deviation_axes(ax, worst_hz: float, target_hz: float, ylabel: str):
    """The paper's band, the zero line, labels and the legend of a deviation-against-f plot; a
    symmetric-log axis when a policy loses the frequency (worst |deviation| > 0.5 Hz), so that
    the others stay readable."""
    ax.axhspan(-target_hz, target_hz, color="0.9", zorder=0, label=f"paper: |mean| < {target_hz} Hz")
    if worst_hz > 0.5:
        ax.set_yscale("symlog", linthresh=0.1)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("commanded stepping frequency $f$ (Hz)")
    ax.set_ylabel(ylabel)
    legend_outside(ax)
    return ax


def settling(results: list, ax_curve=None, ax_bar=None):
    """Median trot error after the walk command, and settle times, for each (source, initial)."""
    if ax_curve is None or ax_bar is None:
        _, (ax_curve, ax_bar) = plt.subplots(1, 2, figsize=(12, 3.8), layout="constrained",
                                             gridspec_kw={"width_ratios": [1.6, 1]})
    labels, positions = [], []
    for k, res in enumerate(results):
        t = np.arange(res["error"].shape[1]) * res["dt"]
        color = SOURCE_COLORS[res["grf_source"]]
        ls = "-" if res["initial"] == "M" else ":"
        med = np.median(res["error"], axis=0)
        lo, hi = np.percentile(res["error"], [25, 75], axis=0)
        name = f"{res['grf_source']}, {'M-based' if res['initial'] == 'M' else 'no intervention'}"
        ax_curve.plot(t, med, color=color, ls=ls, lw=1.3, label=name)
        ax_curve.fill_between(t, lo, hi, color=color, alpha=0.12)
        s = res["settle_s"]
        never = ~np.isfinite(s)
        y = np.where(never, res["seconds"], s)
        jitter = np.random.default_rng(k).uniform(-0.15, 0.15, len(y))
        ax_bar.scatter(y, k + jitter, s=10, color=color, marker="o" if res["initial"] == "M" else "s",
                       alpha=0.7)
        if never.any():
            ax_bar.scatter(y[never], k + jitter[never], s=30, color="k", marker="x")
        labels.append(name)
        positions.append(k)
    tol = results[0]["tolerance_rad"]
    ax_curve.axhline(tol, color="k", lw=0.7, ls="--", label=f"tolerance {np.degrees(tol):.0f} deg")
    ax_curve.set_xlabel("time after the walk command (s)")
    ax_curve.set_ylabel("trot error of the timing phases (rad)")
    ax_curve.set_ylim(0, np.pi)
    ax_curve.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                    borderaxespad=0.0)
    ax_bar.set_yticks(positions, labels, fontsize=8)
    ax_bar.set_xlabel(f"settle time (s; x: none within {results[0]['seconds']:.0f} s)")
    return ax_curve, ax_bar


def deviation_by_seed(rows, sources=("sim", "predicted"), ax=None, target_hz: float = 0.05):
    """Mean frequency deviation against f for every (G source, seed) of `rows` (columns
    grf_source, seed, freq_hz_cmd, deviation_mean_hz, fell): one colour per source, one marker
    per seed, falls marked x; a symmetric-log axis when a seed loses the frequency."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.6))
    markers = ("o", "s", "^", "D", "v")
    seeds = sorted(rows["seed"].unique())
    for k, source in enumerate(sources):
        for j, seed in enumerate(seeds):
            sel = rows[(rows.grf_source == source) & (rows.seed == seed)].sort_values("freq_hz_cmd")
            if sel.empty:
                continue
            x = sel["freq_hz_cmd"].to_numpy() + (k * len(seeds) + j - (len(sources) * len(seeds) - 1) / 2) * 0.04
            y = sel["deviation_mean_hz"].to_numpy()
            ax.plot(x, y, marker=markers[j % len(markers)], ls=":" if source == "sim" else "-", lw=0.8,
                    color=SOURCE_COLORS[source], label=f"{SOURCE_LABELS[source]}, seed {seed}")
            fell = sel["fell"].astype(bool).to_numpy()
            if fell.any():
                ax.plot(x[fell], y[fell], "x", color="k", ms=9)
    return _deviation_axes(ax, float(rows["deviation_mean_hz"].abs().max()), target_hz,
                           "mean frequency deviation (Hz)")
