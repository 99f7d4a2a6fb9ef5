"""Small helpers shared by the plotting modules: wrapped phases without streaks, legends off the data.

- `break_wraps(t, y)`: a wrapped phase trace with a NaN inserted wherever it jumps by more than pi,
  so that matplotlib draws no line across the axes at each wrap.
- `legend_outside(ax)`: the axes' legend to the right of its data area.
- `PI_TICKS`, `pi_ticks(ax, ...)`: tick positions and mathtext labels in multiples of pi / 2.
"""

from __future__ import annotations

import numpy as np

# Tick labels of the phase ring in multiples of pi / 2 (mathtext), from -pi to 2 pi.
PI_TICKS = {-1.0: r"$-\pi$", -0.5: r"$-\pi/2$", 0.0: r"$0$", 0.5: r"$\pi/2$", 1.0: r"$\pi$",
            1.25: r"$5\pi/4$", 1.5: r"$3\pi/2$", 1.75: r"$7\pi/4$", 2.0: r"$2\pi$"}


def break_wraps(t, y, jump: float = np.pi):
    """Returns (t, y) with a break inserted between consecutive samples whose |y step| > jump.

    The break is a NaN in y at the midpoint time, so every sample is kept and a phase wrapped to
    [-pi, pi) (or [0, 2 pi)) draws no vertical line where it wraps. NaN samples of y stay NaN.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or y.ndim != 1:
        raise ValueError(f"t and y must be 1-d and of one length, got {t.shape} and {y.shape}")
    idx = np.flatnonzero(np.abs(np.diff(y)) > jump) + 1
    return np.insert(t, idx, 0.5 * (t[idx - 1] + t[idx])), np.insert(y, idx, np.nan)


def pi_ticks(ax, multiples, axis: str = "y"):
    """Sets ticks at `multiples` of pi with the mathtext labels of PI_TICKS."""
    pos = [m * np.pi for m in multiples]
    labels = [PI_TICKS[float(m)] for m in multiples]
    (ax.set_yticks if axis == "y" else ax.set_xticks)(pos, labels)


def legend_outside(ax, fontsize: float = 8, **kw):
    """Puts the legend of `ax` to the right of its data area (top aligned); returns the legend."""
    kw.setdefault("loc", "upper left")
    kw.setdefault("bbox_to_anchor", (1.01, 1.0))
    kw.setdefault("borderaxespad", 0.0)
    return ax.legend(fontsize=fontsize, **kw)
