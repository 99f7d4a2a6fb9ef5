"""Plots of the rhythm experiments (notebooks 06 and 07): Fig. 8, phase errors, learning curves."""

from __future__ import annotations

import numpy as np

from mw_lib import analysis

# Colours: music beats green and kinematic beats blue, as in the paper's Fig. 8.
MUSIC_COLOR = "tab:green"
KINEMATIC_COLOR = "tab:blue"
REWARD_COLORS = {"rhythm": "tab:blue", "reward1": "tab:orange", "reward2": "tab:red",
                 "none": "0.5"}


def beat_alignment(grf_rf, dt, music_beats, start_s, seconds=4.0, ax=None, title=None):
    """Paper Fig. 8: G_RF over a `seconds` segment, its kinematic beats (the maximum of each cycle,
    blue dotted) and the music beats (green dotted)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 2.6))
    t = np.arange(len(grf_rf)) * dt
    sel = (t >= start_s) & (t <= start_s + seconds)
    ax.plot(t[sel], grf_rf[sel], color="0.35", lw=1.0, label=r"$G_{RF}$")
    kin = analysis.kinematic_beats(grf_rf, dt)
    music = np.asarray(music_beats)
    for i, b in enumerate(kin[(kin >= start_s) & (kin <= start_s + seconds)]):
        ax.axvline(b, color=KINEMATIC_COLOR, ls=":", lw=1.8, label="kinematic beat" if i == 0 else None)
    for i, b in enumerate(music[(music >= start_s) & (music <= start_s + seconds)]):
        ax.axvline(b, color=MUSIC_COLOR, ls=":", lw=1.8, label="music beat" if i == 0 else None)
    ax.set_xlim(start_s, start_s + seconds)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normalized GRF")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    return ax


def phase_error(t, phi_rf, theta, ax=None, label=None, color=None):
    """The RF oscillator's phase minus the music phase, wrapped to [-pi, pi), over time."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 2.6))
    err = np.mod(np.asarray(phi_rf) - np.asarray(theta) + np.pi, 2 * np.pi) - np.pi
    ax.plot(t, err, lw=1.0, label=label, color=color)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_ylim(-np.pi, np.pi)
    ax.set_yticks([-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi],
                  [r"$-\pi$", r"$-\pi/2$", "0", r"$\pi/2$", r"$\pi$"])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\phi_{RF} - \theta$")
    return ax


def omega_trace(t, omega_tilde, omega_m=None, ax=None, label=None, color=None):
    """omega_tilde (rad/s) at 20 Hz, with omega_m dashed."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 2.6))
    ax.step(t, omega_tilde, where="post", lw=1.0, label=label, color=color)
    if omega_m is not None:
        ax.plot(t, omega_m, color="k", ls="--", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\tilde\omega$ (rad/s)")
    return ax


def learning_curves(progress_by_reward: dict, axes=None):
    """Per reward: its own training reward per step, and r_Rhythm (logged under every reward), over
    high-level environment steps."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(14, 3.3))
    for reward, progress in progress_by_reward.items():
        x = progress["time/total_timesteps"]
        color = REWARD_COLORS.get(reward)
        own = f"reward/{reward}"
        if own in progress:
            axes[0].plot(x, progress[own], label=reward, color=color)
        if "reward/rhythm" in progress:
            axes[1].plot(x, progress["reward/rhythm"], label=reward, color=color)
        if "rollout/ep_len_mean" in progress:
            axes[2].plot(x, progress["rollout/ep_len_mean"], label=reward, color=color)
    axes[0].set_title("own training reward per 50-ms step")
    axes[1].set_title(r"$r_{Rhythm}$ per step (logged for every reward)")
    axes[2].set_title("episode length (steps; 200 = no fall)")
    for ax in axes:
        ax.set_xlabel("high-level env steps")
        ax.legend(fontsize=8)
    return axes
