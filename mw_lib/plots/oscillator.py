"""Figures of the phase oscillators (notebook 02): the phase ring of paper Fig. 4 and phase portraits.

Each function draws into a new matplotlib figure and returns it; the notebook saves and shows it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection

from mw_lib import oscillator as osc
from mw_lib.plots.common import break_wraps, legend_outside, pi_ticks

# Leg names in the paper's order and one colour each.
LEG_NAMES = ("RF", "LF", "RH", "LH")
LEG_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:orange")
# Colours of the swing and stance halves of the ring.
SWING_COLOR = "tab:blue"
STANCE_COLOR = "tab:brown"


def _ring_axes(ax):
    ax.set_aspect("equal")
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5, 1.5)
    ax.axis("off")


def _mark_angle(ax, angle, label, radius=1.22, **kw):
    """A dot on the unit ring at `angle` and its label outside the ring (beside it left and right)."""
    ax.plot([np.cos(angle)], [np.sin(angle)], "o", color="k", ms=4)
    x, y = np.cos(angle), np.sin(angle)
    if abs(x) > 0.5:  # beside the ring: aligned away from it, so a long label cannot cross it
        ax.text(1.1 * x, 1.1 * y, label, ha="left" if x > 0 else "right", va="center", **kw)
    else:
        ax.text(radius * x, radius * y, label, ha="center", va="center", **kw)


def oscillator_loop_figure(freq_hz=2.0, grf_values=(0.0, 0.25, 0.5, 1.0), ring_grf=0.5):
    """Returns paper Fig. 4: (a) swing/stance halves of the ring, (b) where feedback speeds the
    phase up (landing) and slows it down (lift-off), (c) dphi/dt over the ring for several G.

    Walk-mode parameters (sigma = 2 pi, xi = 0) at `freq_hz`; (b) is drawn for G = `ring_grf`.
    """
    omega = 2 * np.pi * freq_hz
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), gridspec_kw={"width_ratios": [1, 1, 1.4]})
    a = np.linspace(0, 2 * np.pi, 400)

    ax = axes[0]
    _ring_axes(ax)
    ax.plot(np.cos(a[a < np.pi]), np.sin(a[a < np.pi]), color=SWING_COLOR, lw=6, label=r"swing $[0, \pi)$")
    ax.plot(np.cos(a[a >= np.pi]), np.sin(a[a >= np.pi]), color=STANCE_COLOR, lw=6,
            label=r"stance $[\pi, 2\pi)$")
    for angle, label in [(0, "$0$ / $2\\pi$\nlift-off"), (0.5 * np.pi, "$\\pi/2$\nmid swing"),
                         (np.pi, "$\\pi$\ntouchdown"), (1.5 * np.pi, "$3\\pi/2$\nkinematic beat")]:
        _mark_angle(ax, angle, label, fontsize=8)
    ax.annotate("", xy=(0.25, 0.55), xytext=(0.55, 0.25),
                arrowprops=dict(arrowstyle="->", color="k"))
    ax.text(0, 0, "phase runs\ncounter-clockwise", ha="center", va="center", fontsize=8)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.18), fontsize=8, ncol=2, frameon=False)
    ax.set_title("(a) swing and stance halves")

    ax = axes[1]
    _ring_axes(ax)
    feedback = -osc.WALK_SIGMA * ring_grf * np.cos(a)  # the G term of dphi/dt (rad/s)
    pts = np.stack([np.cos(a), np.sin(a)], axis=-1)
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    lim = np.abs(feedback).max()
    lc = LineCollection(segs, cmap="coolwarm", norm=plt.Normalize(-lim, lim), lw=7)
    lc.set_array(0.5 * (feedback[:-1] + feedback[1:]))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.02, label=r"$-\sigma\,G\,\cos\phi$ (rad/s)")
    ax.text(-0.5, 0, "accelerates\n(landing)\n$\\pi/2$ .. $3\\pi/2$", ha="center", va="center", fontsize=8,
            color="tab:red")
    ax.text(0.5, 0, "decelerates\n(lift-off)\n$3\\pi/2$ .. $\\pi/2$", ha="center", va="center", fontsize=8,
            color="tab:blue")
    for angle, label in [(0.5 * np.pi, r"$\pi/2$"), (1.5 * np.pi, r"$3\pi/2$")]:
        _mark_angle(ax, angle, label, fontsize=8)
    ax.set_title(f"(b) feedback term, $G$ = {ring_grf}")

    ax = axes[2]
    for g in grf_values:
        rate = osc.phase_rate(a[None], np.full((1, a.size), g), [omega], [osc.WALK_SIGMA],
                              [osc.WALK_XI])[0]
        ax.plot(a, rate / (2 * np.pi), label=f"$G$ = {g}")
    ax.axvspan(0, np.pi, color=SWING_COLOR, alpha=0.08)
    ax.axvspan(np.pi, 2 * np.pi, color=STANCE_COLOR, alpha=0.08)
    ax.axhline(freq_hz, color="k", lw=0.8, ls=":")
    pi_ticks(ax, [0.0, 0.5, 1.0, 1.5, 2.0], axis="x")
    ax.set_xlabel(r"phase $\phi$ (rad)")
    ax.set_ylabel(r"$\dot\phi / 2\pi$ (Hz)")
    ax.set_title(f"(c) phase rate over the ring, $f$ = {freq_hz} Hz\n(shaded: swing | stance)")
    legend_outside(ax)
    fig.tight_layout()
    return fig


def free_running_figure(freqs_hz, seconds, constant_g=osc.CONSTANT_G, physics_dt=0.002):
    """Returns phase portraits of single oscillators at several f: phi(t) with G = 0 and with the
    feedback-free constant G, and the (phi, dphi/dt) loops of the constant-G mode."""
    freqs_hz = np.asarray(freqs_hz, dtype=float)
    n = freqs_hz.size
    omega = 2 * np.pi * freqs_hz
    sigma, xi = np.full(n, osc.WALK_SIGMA), np.full(n, osc.WALK_XI)
    phi0 = np.zeros((n, 4))
    t, phi_free, _ = osc.rollout(phi0, omega, sigma, xi, seconds, grf=0.0, physics_dt=physics_dt)
    _, phi_const, g = osc.rollout(phi0, omega, sigma, xi, seconds, grf=constant_g,
                                  physics_dt=physics_dt)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    colors = plt.cm.viridis(np.linspace(0, 0.9, n))
    for k in range(n):
        axes[0].plot(*break_wraps(t, phi_free[:, k, 0]), color=colors[k], label=f"{freqs_hz[k]:g} Hz")
        axes[1].plot(*break_wraps(t, phi_const[:, k, 0]), color=colors[k], label=f"{freqs_hz[k]:g} Hz")
        rate = osc.phase_rate(phi_const[:, k, :1], g[:, k, :1], omega[k], sigma[k], xi[k])[:, 0]
        axes[2].plot(phi_const[:, k, 0], rate / (2 * np.pi), ".", ms=1.5, color=colors[k],
                     label=f"{freqs_hz[k]:g} Hz")
    axes[0].set_title(r"free running, $G$ = 0: $\phi = \omega t$")
    axes[1].set_title(f"feedback-free mode, $G$ = {constant_g}")
    for ax in axes[:2]:
        ax.set_xlabel("time (s)")
        ax.set_ylabel(r"phase $\phi$ (rad)")
        pi_ticks(ax, [0.0, 0.5, 1.0, 1.5, 2.0])
    axes[2].set_title(f"phase portrait, $G$ = {constant_g}")
    axes[2].set_xlabel(r"phase $\phi$ (rad)")
    axes[2].set_ylabel(r"$\dot\phi / 2\pi$ (Hz)")
    pi_ticks(axes[2], [0.0, 0.5, 1.0, 1.5, 2.0], axis="x")
    legend_outside(axes[2], title="f")
    fig.tight_layout()
    return fig


def stand_figure(t, phi, grf_range=(0.13, 1.0)):
    """Returns the stand mode converging to 3 pi / 2 (phases `phi` (n_t, n_runs) over `t`, G = 0.25)
    beside where it settles for other equal loads G (cos phi* = 1 / (4 G) - 1)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    ax = axes[0]
    for k in range(phi.shape[1]):
        ax.plot(*break_wraps(t, phi[:, k]), lw=1)
    ax.axhline(1.5 * np.pi, color="k", ls="--", lw=0.8, label=r"$3\pi/2$")
    pi_ticks(ax, [0.0, 0.5, 1.0, 1.5, 2.0])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"phase $\phi$ (rad)")
    ax.set_title(r"stand mode ($\omega$ = 1, $\sigma$ = 4, $\xi$ = 1), $G$ = 0.25 on every leg")
    legend_outside(ax)
    ax = axes[1]
    g = np.linspace(*grf_range, 200)
    phi_star = osc.stable_phase(g)
    ax.plot(g, phi_star)
    ax.axhline(1.5 * np.pi, color="k", ls="--", lw=0.8)
    ax.axvline(0.25, color="k", ls=":", lw=0.8)
    pi_ticks(ax, [1.0, 1.25, 1.5, 1.75, 2.0])
    ax.set_xlabel(r"normalized GRF $G$ of the leg (body weights)")
    ax.set_ylabel(r"stable phase $\phi^*$ (rad)")
    ax.set_title(r"where a loaded leg settles (none for $G$ < 1/8)")
    fig.tight_layout()
    return fig


def trot_figure(runs, cycles_shown=3.0, freq_hz=2.0):
    """Returns the walk mode under the toy contact model, one row per run.

    Args:
      runs: list of (title, t, phi (n_t, 4), G (n_t, 4)).
    Left: relative phases to RF (a trot is LF = RH = pi, LH = 0). Right: G of the four legs over the
    last `cycles_shown` cycles at `freq_hz`.
    """
    fig, axes = plt.subplots(len(runs), 2, figsize=(14, 3.4 * len(runs)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1]})
    for row, (title, t, phi, g) in enumerate(runs):
        # Shown in [-pi/2, 3pi/2) so that neither 0 nor pi sits on the wrap.
        rel = osc.wrap(osc.relative_phases(phi) + 0.5 * np.pi) - 0.5 * np.pi
        ax = axes[row, 0]
        for leg in range(1, 4):
            ax.plot(t, rel[:, leg], ".", ms=1, color=LEG_COLORS[leg], label=f"$\\phi_{{{LEG_NAMES[leg]}}} - \\phi_{{RF}}$")
        ax.axhline(np.pi, color="k", ls=":", lw=0.8)
        pi_ticks(ax, [-0.5, 0.0, 0.5, 1.0, 1.5])
        ax.set_ylim(-0.5 * np.pi - 0.1, 1.5 * np.pi + 0.1)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("phase relative to RF (rad)")
        ax.set_title(title)
        if row == 0:
            legend_outside(ax, markerscale=8)
        ax = axes[row, 1]
        keep = t >= t[-1] - cycles_shown / freq_hz
        for leg in range(4):
            ax.plot(t[keep], g[keep, leg], color=LEG_COLORS[leg], label=LEG_NAMES[leg])
        ax.set_xlabel("time (s)")
        ax.set_ylabel(r"$G$ (toy contact model, body weights)")
        ax.set_title(f"last {cycles_shown:g} cycles (diagonal partners overlap in a trot)")
        if row == 0:
            legend_outside(ax)
    fig.tight_layout()
    return fig
