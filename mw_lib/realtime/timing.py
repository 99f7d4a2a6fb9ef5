"""Compute-time statistics of the real-time controller, per component and against its budget.

Durations are measured with `time.perf_counter()` (the machine's real compute time, whatever
clock the controller runs on). A budget is the period of the component's rate: 1 ms for an
oscillator sub-step (1000 Hz), 10 ms for the low-level policy, the GRF estimator and a whole
control tick (100 Hz), 50 ms for the high level (20 Hz), a block's length for the audio.
"""

from __future__ import annotations

import os
import time

import numpy as np


class RateTimer:
    """Durations (s) of one component that runs at `rate_hz` with `budget_s` per call."""

    def __init__(self, name: str, rate_hz: float, budget_s: float | None = None):
        self.name = name
        self.rate_hz = float(rate_hz)
        self.budget_s = float(budget_s if budget_s is not None else 1.0 / rate_hz)
        self.durations: list[float] = []
        self.count = 0

    def add(self, seconds: float, count: int = 1) -> None:
        """Records one measured call of `seconds` standing for `count` calls of the component."""
        self.durations.append(float(seconds))
        self.count += int(count)

    def time(self, fn, *args, **kwargs):
        """Calls fn(*args, **kwargs), records its duration and returns its result."""
        tic = time.perf_counter()
        out = fn(*args, **kwargs)
        self.add(time.perf_counter() - tic)
        return out

    def summary(self) -> dict:
        """Returns rate, budget, count, median/p99/max seconds and the calls over budget."""
        d = np.asarray(self.durations, dtype=float)
        out = {"rate_hz": self.rate_hz, "budget_s": self.budget_s, "count": int(self.count),
               "measured": int(d.size)}
        if d.size:
            out.update(median_s=float(np.median(d)), p99_s=float(np.percentile(d, 99)),
                       max_s=float(d.max()), mean_s=float(d.mean()),
                       over_budget=int(np.sum(d > self.budget_s)),
                       budget_fraction_p99=float(np.percentile(d, 99) / self.budget_s))
        else:
            out.update(median_s=None, p99_s=None, max_s=None, mean_s=None, over_budget=0,
                       budget_fraction_p99=None)
        return out


def machine_load() -> dict:
    """Returns what else the machine was doing: CPU count and the 1/5/15-min load averages."""
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu_count": os.cpu_count(), "load_average_1_5_15": [round(x, 2) for x in load]}
