"""mw_lib: a dm_control-based Go1 task library reproducing "Music-Driven Legged Robots".

Subpackages and modules:
  go1         the Go1 MJCF model, its constants and the `Physics` accessors
  oscillator  the four GRF-feedback phase oscillators (paper eq. 5-7)
  rewards     reward terms (r_Phase, r_Rhythm, Reward1, Reward2, locomotion terms)
  music       offline and online music analysis, synthesis and data sets
  tasks       dm_control tasks (standing, phase tracking, phase modulation)
  runner      headless notebook runner (papermill)
"""

import os
from pathlib import Path

# Headless rendering by default (EGL); a user who has a display may set MUJOCO_GL themselves.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

# Repository root (the folder holding mw_lib/, notebooks/, results/ ...).
REPO_ROOT = Path(__file__).resolve().parent.parent
RESULTS_DIR = REPO_ROOT / "results"
DATA_DIR = REPO_ROOT / "data"
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
