"""Two ways the shipped metrical-level choosers (`meter.py`) could have been changed, measured on
validation data only (the split and the test-like dance tunes, `beatdata.validation_examples`):

- offline, a **margin** (the free decode's level keeps the beat unless another level scores at
  least `margin` higher) and a **tempo prior** (every candidate's score loses
  `weight * log2(bpm / centre)^2`, a log-normal preference for tempi near `centre`, as librosa's
  tempo estimator has): `rescore` on the offline candidate sets of each validation example;
- online, the **weights**: the offline chooser's weights, or the sum of both choosers' linear
  scores, in place of the online chooser's own (the forward filter with the level check run
  over every validation example).

Written as `results/tables/beat_meter_ablation.{csv,md}` by `tools/meter_ablation.py`. Nothing
here is shipped: the table records what was tried beside the shipped choosers (its first row of
each part), so that a later change is judged against it.
"""

from __future__ import annotations

import numpy as np

MARGINS = (0.0, 0.5, 1.0, 2.0)
PRIOR_WEIGHTS = (0.0, 0.5, 1.0, 2.0)
PRIOR_CENTRES_BPM = (100.0, 120.0)


def rescore(chooser, cands: list[dict], margin: float = 0.0, prior_weight: float = 0.0,
            prior_centre_bpm: float = 120.0) -> int:
    """Index of the candidate the chooser picks with a margin for the free decode (ratio 1) and
    a log-normal tempo prior (weight per squared octave from prior_centre_bpm)."""
    s = np.asarray(chooser.scores(cands), float).copy()
    bpm = np.array([c["bpm"] for c in cands], float)
    s -= prior_weight * np.log2(bpm / prior_centre_bpm) ** 2
    for i, c in enumerate(cands):
        if c["ratio"] == 1.0:
            s[i] += margin
    return int(np.argmax(s))


def offline_grid(chooser, candidate_sets: list, examples: list, margins=MARGINS,
                 weights=PRIOR_WEIGHTS, centres=PRIOR_CENTRES_BPM) -> list[dict]:
    """One row per (margin, prior weight, centre): the validation F of the level each rule picks
    (`candidate_sets[i]`: example i's offline candidates, each with its F 'f')."""
    from mw_lib.music.beatdata import set_balanced_mean, set_means

    rows = []
    for m in margins:
        for w in weights:
            for c in (centres if w > 0 else centres[-1:]):
                f = np.array([cands[rescore(chooser, cands, m, w, c)]["f"] if cands else 0.0
                              for cands in candidate_sets])
                rows.append({"part": "offline", "change": f"margin {m:g}, prior {w:g}/oct^2 at {c:g} BPM",
                             "margin": m, "prior_weight": w, "prior_centre_bpm": c,
                             "validation_f": set_balanced_mean(f, examples),
                             **{f"validation_f_{k.replace(' ', '_')}": v
                                for k, v in set_means(f, examples).items()}})
    return rows


def linear_chooser(weights: np.ndarray):
    """A `meter.MeterChooser` scoring raw features by `weights` (no standardization)."""
    from mw_lib.music.meter import MeterChooser

    n = len(weights)
    return MeterChooser(np.asarray(weights, float), np.zeros(n), np.ones(n), 0.0)


def raw_weights(chooser) -> np.ndarray:
    """The chooser's weights on raw features (its score up to a constant, which no choice sees)."""
    return chooser.weights / chooser.std
