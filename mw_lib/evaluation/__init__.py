"""Evaluation: frequency tracking of the low level (`frequency_tracking`), the gait and rhythm
metrics (`metrics`) and settling into a trot from standing (`settling`).

This package has the name the frequency-tracking module had before the reorganization, so the
names that module defined stay importable from here (`from mw_lib.evaluation import
evaluate_frequency_tracking`); they load `frequency_tracking` on first use, so importing
`mw_lib.evaluation.metrics` stays light.
"""

from __future__ import annotations

import importlib

# The public names of the old module mw_lib/evaluation.py, now in frequency_tracking.
_FREQUENCY_TRACKING_NAMES = ("PAPER_FREQS_HZ", "PAPER_VX_MPS", "rollout_low_level",
                             "frequency_tracking_metrics", "evaluate_frequency_tracking",
                             "film_strip_frames")

__all__ = list(_FREQUENCY_TRACKING_NAMES)


def __getattr__(name: str):
    if name in _FREQUENCY_TRACKING_NAMES:
        module = importlib.import_module("mw_lib.evaluation.frequency_tracking")
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_FREQUENCY_TRACKING_NAMES))
