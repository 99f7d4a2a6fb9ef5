"""Figures of notebook 08: component timing against budgets, latency compensation, median filter."""

from __future__ import annotations

import numpy as np

# Components shown in the timing figure, in the order of their rates, with labels ({rate}: the
# component's rate, for the tracker pushes: 100 Hz with 10-ms pieces, 50 Hz with whole blocks).
TIMING_COMPONENTS = (("oscillator", "oscillator sub-step (1 kHz)"),
                     ("grf_estimator", "GRF estimator (100 Hz)"),
                     ("low_level", "low-level policy (100 Hz)"),
                     ("env_step", "physics + oscillators (100 Hz)"),
                     ("audio", "tracker push ({rate:g} Hz)"),
                     ("high_level", "high level (20 Hz)"),
                     ("tick", "whole tick (100 Hz)"))


def component_label(label: str, stats: dict) -> str:
    """A TIMING_COMPONENTS label with the component's rate filled in."""
    return label.format(rate=stats.get("rate_hz", float("nan")))


def plot_timing(timing: dict, ax=None, title: str = ""):
    """Horizontal bars: median and p99 compute time per component, with its budget (log scale)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 3.6))
    rows = [(component_label(label, timing[name]), timing[name]) for name, label in TIMING_COMPONENTS
            if name in timing and timing[name].get("median_s") is not None]
    y = np.arange(len(rows))
    med = np.array([r["median_s"] for _, r in rows]) * 1e3
    p99 = np.array([r["p99_s"] for _, r in rows]) * 1e3
    budget = np.array([r["budget_s"] for _, r in rows]) * 1e3
    ax.barh(y + 0.2, p99, height=0.4, color="tab:orange", label="p99")
    ax.barh(y - 0.2, med, height=0.4, color="tab:blue", label="median")
    for yi, b in zip(y, budget):
        ax.plot([b, b], [yi - 0.45, yi + 0.45], color="k", lw=2)
    ax.plot([], [], color="k", lw=2, label="budget (1 / rate)")
    ax.set_yticks(y, [label for label, _ in rows])
    ax.set_xscale("log")
    ax.set_xlabel("compute time per call (ms)")
    ax.invert_yaxis()
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    ax.set_title(title or "compute time against budget")
    return ax


def plot_latency_sweep(df, axes=None):
    """dt_max and the music-phase error against added latency, with and without compensation.

    `df` columns: track, latency_ms, compensate, dt_max_s, music_phase_error_signed_s."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    styles = {True: dict(ls="-", marker="o"), False: dict(ls="--", marker="x")}
    for (track, comp), g in df.groupby(["track", "compensate"]):
        g = g.sort_values("latency_ms")
        label = f"{track}, {'compensated' if comp else 'not compensated'}"
        axes[0].plot(g["latency_ms"], 1e3 * g["music_phase_error_signed_s"], label=label, **styles[comp])
        axes[1].plot(g["latency_ms"], g["dt_max_s"], label=label, **styles[comp])
    lat = np.array(sorted(df["latency_ms"].unique()))
    axes[0].plot(lat, -lat, color="0.6", lw=1, label="-latency")
    axes[0].set_ylabel("mean phase error seen by the high level (ms)")
    axes[1].set_ylabel(r"$\Delta t_{max}$ (s)")
    for ax in axes:
        ax.set_xlabel("added capture/transport latency (ms)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    return axes


def plot_median_filter(runs: dict, bursts, true_bpm: float, axes=None):
    """Tempo estimates and the phase error over time, per median length (`runs[m]` holds
    'heard_s', 'tempo_bpm', 'query_now', 'phase_error_rad')."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for m, r in runs.items():
        label = "no median (1)" if m == 1 else f"median of {m}"
        axes[0].plot(r["heard_s"], r["tempo_bpm"], ".-", ms=3, lw=0.8, label=label)
        axes[1].plot(r["query_now"], np.abs(r["phase_error_rad"]), lw=0.8, label=label)
    for ax in axes:
        for t in bursts:
            ax.axvline(t, color="r", alpha=0.3, lw=3)
    axes[0].axhline(true_bpm, color="0.5", lw=1)
    axes[0].set_ylabel("tempo estimate (BPM)")
    axes[1].set_ylabel("|phase error| (rad)")
    axes[1].set_xlabel("time (s); red: noise bursts")
    axes[0].legend(fontsize=8)
    return axes
