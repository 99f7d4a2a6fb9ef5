"""Conventions every stage shares, defined once (docs/conventions.md): the music phase at a beat,
the leg bound to the music, the names of the high-level rewards."""

import numpy as np

# Music phase theta at every (folded) beat, and the RF oscillator phase its kinematic beat is
# meant to reach (rad; the paper's phase rings, Fig. 3).
BEAT_PHASE = 1.5 * np.pi
# Index of the oscillator and leg bound to the music: RF, first in the paper's leg order
# (RF, LF, RH, LH).
MUSIC_LEG = 0
# The high-level rewards: r_Rhythm (the paper's), Reward1 (eq. 9), Reward2 (eq. 10).
REWARDS = ("rhythm", "reward1", "reward2")
