"""Clocks of the real-time controller: the wall clock it deploys on and a simulated one for tests.

Both count seconds from `start()` (the moment the music starts playing), on a monotonic time
base. The controller's loop is `clock.sleep_until(deadline)` then work; a clock never goes back.

- `WallClock`: `time.monotonic()`; `sleep_until` sleeps (no busy wait: the machine is shared).
- `SimClock`: time advances only through `sleep_until` (and `advance`), never by computing, so a
  run is deterministic, takes no wall time to wait, and every rate holds exactly.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """What the controller needs of a clock (seconds since `start()`)."""

    simulated: bool
    """True when time advances only through `sleep_until` (no real waiting)"""

    def start(self) -> None:
        """Sets time zero to now."""

    def now(self) -> float:
        """Returns the seconds since `start()`."""

    def sleep_until(self, t: float) -> None:
        """Returns at time `t` or, if `t` has passed, at once."""


class WallClock:
    """The monotonic wall clock; `sleep_until` sleeps the thread."""

    simulated = False

    def __init__(self):
        self._t0 = time.monotonic()

    def start(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t: float) -> None:
        remaining = t - self.now()
        if remaining > 0:
            time.sleep(remaining)


class SimClock:
    """A simulated clock: `now()` moves only when the caller sleeps or advances it."""

    simulated = True

    def __init__(self):
        self._t = 0.0

    def start(self) -> None:
        self._t = 0.0

    def now(self) -> float:
        return self._t

    def sleep_until(self, t: float) -> None:
        self._t = max(self._t, float(t))

    def advance(self, seconds: float) -> None:
        """Moves time forward by `seconds` (>= 0): a stand-in for work that takes time."""
        if seconds < 0:
            raise ValueError(f"a clock cannot go back ({seconds} s)")
        self._t += float(seconds)


CLOCKS = {"wall": WallClock, "sim": SimClock}


def make_clock(clock) -> Clock:
    """Returns a clock for 'wall' or 'sim' (or the clock object itself)."""
    if isinstance(clock, str):
        if clock not in CLOCKS:
            raise ValueError(f"clock must be one of {sorted(CLOCKS)}, got {clock!r}")
        return CLOCKS[clock]()
    for name in ("start", "now", "sleep_until"):
        if not callable(getattr(clock, name, None)):
            raise ValueError(f"a clock needs a {name}() method; got {clock!r}")
    return clock
