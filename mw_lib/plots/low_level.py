"""Figures of the low-level experiments (paper Fig. 5, 6, 7) and of its training."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from mw_lib.evaluation import metrics as analysis


def learning_curves(progress, axes=None):
    """Plots episode return, forward-velocity tracking and r_Phase against environment steps."""
    from matplotlib.ticker import MaxNLocator

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(13, 3.2))
    steps = progress["time/total_timesteps"] / 1e6
    axes[0].plot(steps, progress["rollout/ep_rew_mean"])
    axes[0].set(title="episode return", ylabel="return (sum of step rewards)")
    axes[1].plot(steps, progress["reward/tracking_lin_vel"], label="velocity tracking")
    axes[1].set(title="velocity tracking term", ylabel="reward per 10-ms step")
    phase = progress["reward/stance_grf"] + progress["reward/swing_grf"]
    axes[2].plot(steps, phase)
    axes[2].set(title=r"$r_{Phase}$ (stance + swing terms)", ylabel=r"$r_{Phase}$ per 10-ms step")
    for ax in axes:
        ax.set_xlabel("env steps (millions)")
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.grid(alpha=0.3)
    return axes


def seed_learning_curves(curves, ax=None, label=None, color="tab:blue"):
    """Mean episode return over seeds against environment steps, the band spanning the seeds'
    lowest and highest (`seed_spread.learning_curves`: seed, env_steps, ep_rew_mean); each
    seed's curve is resampled onto one step grid (its log's steps differ by a rollout)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.4))
    hi = min(g["env_steps"].max() for _, g in curves.groupby("seed"))
    grid = np.linspace(0, hi, 200)
    ys = np.stack([np.interp(grid, g["env_steps"], g["ep_rew_mean"])
                   for _, g in curves.groupby("seed")])
    n = ys.shape[0]
    ax.fill_between(grid / 1e6, ys.min(axis=0), ys.max(axis=0), color=color, alpha=0.25, lw=0)
    seeds = sorted(curves["seed"].unique())
    ax.plot(grid / 1e6, ys.mean(axis=0), color=color,
            label=f"{label or 'recipe'}: mean of {n} seeds (band: min-max)" if n > 1 else
            f"{label or 'recipe'}: seed {seeds[0]} only (no spread to show)")
    ax.set(xlabel="env steps (millions)", ylabel="episode return (sum of step rewards)",
           title="low-level training over seeds")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return ax


def grf_with_touchdowns(grf_rf, dt, n_samples=2500, ax=None, freq_hz=None):
    """Fig. 6(a): normalized G_RF over `n_samples` samples with touchdowns as red dashed lines."""
    if ax is None:
        _, ax = plt.subplots(figsize=(10, 3))
    g = np.asarray(grf_rf)[:n_samples]
    ax.plot(np.arange(len(g)), g, lw=1.0, label="$G_{RF}$")
    for i in analysis.touchdown_indices(g, min_unloaded_samples=int(round(analysis.MIN_UNLOADED_S / dt))):
        ax.axvline(i, color="r", ls="--", lw=0.8)
    title = "normalized GRF of the RF leg" + (f" at {freq_hz} Hz" if freq_hz else "")
    ax.set(xlabel=f"time step ({1 / dt:.0f} Hz)", ylabel="$G_{RF}$", title=title + " (red: touchdowns)")
    return ax


def frequency_deviation(rows, ax=None, target_hz=0.05):
    """Fig. 6(b): mean and standard deviation of (per-cycle f - command) per commanded f."""
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    f = [r["freq_hz_cmd"] for r in rows]
    mean = np.array([r["deviation_mean_hz"] for r in rows])
    std = np.sqrt([r["deviation_var"] for r in rows])
    ax.errorbar(f, mean, yerr=std, fmt="o", capsize=4)
    ax.axhspan(-target_hz, target_hz, color="g", alpha=0.15, label=f"|mean| < {target_hz} Hz (paper)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="commanded f (Hz)", ylabel="frequency deviation (Hz)", title="stepping-frequency deviation")
    ax.legend(loc="best", fontsize=8)
    return ax


def base_height_trace(height, dt, ax=None, freq_hz=None):
    """Fig. 7(a): base height over time."""
    if ax is None:
        _, ax = plt.subplots(figsize=(10, 3))
    h = np.asarray(height)
    ax.plot(np.arange(len(h)) * dt, h)
    ax.set(xlabel="time (s)", ylabel="base height (m)",
           title="base height" + (f" at {freq_hz} Hz" if freq_hz else ""))
    return ax


def base_height_range(rows, ax=None):
    """Fig. 7(b): base-height range (max - min) against commanded f."""
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    f = [r["freq_hz_cmd"] for r in rows]
    ax.bar(f, [100 * r["base_height_range_m"] for r in rows], width=0.3)
    ax.set(xlabel="commanded f (Hz)", ylabel="base-height range (cm)", title="base-height range vs f")
    return ax


def film_strip(frames, axes=None, title=None):
    """Fig. 5: a row of frames."""
    if axes is None:
        fig, axes = plt.subplots(1, len(frames), figsize=(2.6 * len(frames), 2.2))
    for ax, frame in zip(np.atleast_1d(axes), frames):
        ax.imshow(frame)
        ax.axis("off")
    if title:
        np.atleast_1d(axes)[0].set_title(title, loc="left", fontsize=10)
    return axes


def robustness(episodes, target_hz=0.03, axes=None, top=0.3):
    """Randomized worlds: |mean frequency deviation| of every episode against its commanded f, one
    panel per randomization set, one colour per policy. Episodes that walked with a deviation
    over `top` are triangles on the top line; falls are crosses in a strip above it (at the
    commanded f); the goal's median bound is a band."""
    from mw_lib.plots.common import legend_outside

    sets = list(dict.fromkeys(episodes["randomization"]))
    policies = list(dict.fromkeys(episodes["policy"]))
    if axes is None:
        _, axes = plt.subplots(1, len(sets), figsize=(3.6 * len(sets) + 1.5, 4.0), sharey=True, squeeze=False)
        axes = axes[0]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fall_y, line_y = 1.16 * top, 1.06 * top
    for ax, name in zip(axes, sets):
        for k, label in enumerate(policies):
            ep = episodes[(episodes["randomization"] == name) & (episodes["policy"] == label)]
            stood, fell = ep[~ep["fell"]], ep[ep["fell"]]
            dev = stood["deviation_mean_hz"].abs()
            colour = colours[k % len(colours)]
            ax.scatter(stood["freq_hz_cmd"][dev <= top], dev[dev <= top], s=10, color=colour, alpha=0.7,
                       label=f"{label}: walked")
            ax.scatter(stood["freq_hz_cmd"][dev > top], np.full(int((dev > top).sum()), top), marker="^", s=22,
                       color=colour, alpha=0.8, label=f"{label}: walked, off scale")
            ax.scatter(fell["freq_hz_cmd"], np.full(len(fell), fall_y), marker="x", s=40, color=colour,
                       label=f"{label}: fell")
        ax.axhspan(0, target_hz, color="g", alpha=0.12, label=f"|deviation| < {target_hz} Hz")
        ax.axhline(line_y, color="0.5", lw=0.8)
        counts = [f"{label} {int(episodes[(episodes['randomization'] == name) & (episodes['policy'] == label)]['fell'].sum())}"
                  for label in policies]
        # Two policies per title line, so that a panel's title stays inside its width.
        falls = "\n".join(", ".join(counts[i:i + 2]) for i in range(0, len(counts), 2))
        ax.set_title(f"{name}: falls in {len(ep)} episodes\n{falls}", fontsize=9)
        ax.set(xlabel="commanded f (Hz)", ylim=(0, 1.24 * top), xlim=(1.4, 4.1))
        ax.set_yticks([0, 0.1, 0.2, top, fall_y], ["0", "0.1", "0.2", f"{top:g}", "fell"])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("|mean deviation| (Hz)")
    legend_outside(axes[-1])
    return axes
