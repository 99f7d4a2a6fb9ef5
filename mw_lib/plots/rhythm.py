"""Plots of the rhythm experiments (notebooks 06 and 07): Fig. 8, phase errors, learning curves."""

from __future__ import annotations

import numpy as np

from mw_lib.evaluation import metrics as analysis
from mw_lib.plots.common import break_wraps, legend_outside, pi_ticks

# Colours: music beats green and kinematic beats blue, as in the paper's Fig. 8.
MUSIC_COLOR = "tab:green"
KINEMATIC_COLOR = "tab:blue"
REWARD_COLORS = {"rhythm": "tab:blue", "reward1": "tab:orange", "reward2": "tab:red",
                 "none": "0.5"}
# Fig. 8: heights of the two beat rows above the G_RF trace (G_RF is at most 1).
KINEMATIC_LANE_Y = 1.17
MUSIC_LANE_Y = 1.34


def beat_alignment(grf_rf, dt, music_beats, start_s, seconds=4.0, ax=None, title=None):
    """Paper Fig. 8: G_RF over a `seconds` segment with the music beats and its kinematic beats.

    Coincident beats stay visible: each kind has its own row above the trace (music green ticks,
    kinematic blue triangles), the music beats also run as thin green lines through the trace and
    the kinematic beats are marked as blue dots on the G_RF peaks they are.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(9, 2.8), layout="constrained")
    grf_rf = np.asarray(grf_rf)
    t = np.arange(len(grf_rf)) * dt
    end_s = start_s + seconds
    sel = (t >= start_s) & (t <= end_s)
    ax.plot(t[sel], grf_rf[sel], color="0.35", lw=1.0, label=r"$G_{RF}$")
    kin = analysis.kinematic_beats(grf_rf, dt)
    kin = kin[(kin >= start_s) & (kin <= end_s)]
    music = np.asarray(music_beats)
    music = music[(music >= start_s) & (music <= end_s)]
    ax.vlines(music, 0, MUSIC_LANE_Y, color=MUSIC_COLOR, lw=0.9, alpha=0.7, zorder=1)
    ax.plot(music, np.full(music.size, MUSIC_LANE_Y), "|", color=MUSIC_COLOR, ms=14, mew=2.2,
            label="music beat")
    peaks = grf_rf[np.clip(np.round(kin / dt).astype(int), 0, len(grf_rf) - 1)]
    ax.plot(kin, peaks, "o", color=KINEMATIC_COLOR, ms=4.5, mfc="none", mew=1.4, zorder=4)
    ax.plot(kin, np.full(kin.size, KINEMATIC_LANE_Y), "v", color=KINEMATIC_COLOR, ms=6,
            label=r"kinematic beat (peak of $G_{RF}$)")
    ax.set_xlim(start_s, end_s)
    ax.set_ylim(0, 1.45)
    ax.set_yticks([0, 0.5, 1.0, KINEMATIC_LANE_Y, MUSIC_LANE_Y],
                  ["0", "0.5", "1", "kinematic", "music"])
    for label in ax.get_yticklabels()[3:]:
        label.set_fontsize(7)
    ax.axhline(1.07, color="0.8", lw=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$G_{RF}$ (body weights)")
    if title:
        ax.set_title(title)
    legend_outside(ax)
    return ax


def phase_error(t, phi_rf, theta, ax=None, label=None, color=None):
    """The RF oscillator's phase minus the music phase, wrapped to [-pi, pi), over time; the line
    is broken where the error wraps (no streak across the axes)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 2.6), layout="constrained")
    err = np.mod(np.asarray(phi_rf) - np.asarray(theta) + np.pi, 2 * np.pi) - np.pi
    ax.plot(*break_wraps(t, err), lw=1.0, label=label, color=color)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_ylim(-np.pi, np.pi)
    pi_ticks(ax, [-1.0, -0.5, 0.0, 0.5, 1.0])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\phi_{RF} - \theta$ (rad)")
    return ax


def omega_trace(t, omega_tilde, omega_m=None, ax=None, label=None, color=None):
    """omega_tilde (rad/s) at 20 Hz, with omega_m dashed."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 2.6), layout="constrained")
    ax.step(t, omega_tilde, where="post", lw=1.0, label=label, color=color)
    if omega_m is not None:
        ax.plot(t, omega_m, color="k", ls="--", lw=0.8, label=r"$\omega_m$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\tilde\omega$ (rad/s)")
    return ax


def learning_curves(progress_by_reward: dict, axes=None):
    """Per reward: its own training reward per step, r_Rhythm (logged under every reward) and the
    episode length, over high-level environment steps (in millions); one legend, right of the
    last panel."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(14, 3.4), layout="constrained")
    for reward, progress in progress_by_reward.items():
        x = np.asarray(progress["time/total_timesteps"]) / 1e6
        color = REWARD_COLORS.get(reward)
        own = f"reward/{reward}"
        if own in progress:
            axes[0].plot(x, progress[own], label=reward, color=color)
        if "reward/rhythm" in progress:
            axes[1].plot(x, progress["reward/rhythm"], label=reward, color=color)
        if "rollout/ep_len_mean" in progress:
            axes[2].plot(x, progress["rollout/ep_len_mean"], label=reward, color=color)
    axes[0].set_title("own training reward")
    axes[0].set_ylabel("reward per 50-ms step")
    axes[1].set_title(r"$r_{Rhythm}$ (logged for every reward)")
    axes[1].set_ylabel(r"$r_{Rhythm}$ per 50-ms step")
    axes[2].set_title("episode length (200 = no fall)")
    axes[2].set_ylabel("episode length (50-ms steps)")
    for ax in axes:
        ax.set_xlabel("high-level env steps (millions)")
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.grid(alpha=0.3)
    legend_outside(axes[-1])
    return axes
