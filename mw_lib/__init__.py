"""mw_lib: a dm_control-based Go1 task library reproducing "Music-Driven Legged Robots".

Subpackages and modules, in the order of the pipeline:
  go1         the Go1 MJCF model, its constants, the `Physics` accessors and the foot-trajectory prior
  oscillator  the four GRF-feedback phase oscillators (paper eq. 5-7)
  music       offline and online music analysis, synthesis and data sets
  tasks       dm_control tasks (standing, phase tracking, phase modulation) and their reward terms
  training    PPO of the low level, the GRF-estimator curriculum, the high level, seed selection
  policies    the trained policies, the GRF estimator, the modulator network, export, the shipped ones
  evaluation  frequency tracking, gait metrics, settling from standing
  rhythm      the high-level policy and the rhythm-synchronization experiments
  plots       the figures of every notebook and the state renderer
  realtime    the real-time controller, bridge and deployment
  report      the reproduction report (results/report.md)
  commands    the `python -m mw_lib` subcommands (cli builds their parser)
  runner      headless notebook runner (papermill)

The module paths of before the reorganization (`mw_lib.train`, `mw_lib.checkpoints`, ...) still
import, as the very same module objects: see `mw_lib._aliases`.
"""

import os
from pathlib import Path

from mw_lib import _aliases

# Headless rendering by default (EGL); a user who has a display may set MUJOCO_GL themselves.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

# Repository root (the folder holding mw_lib/, notebooks/, results/ ...).
REPO_ROOT = Path(__file__).resolve().parent.parent
RESULTS_DIR = REPO_ROOT / "results"
DATA_DIR = REPO_ROOT / "data"
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"

# Old module paths (mw_lib.train, mw_lib.policy, ...) -> their new modules.
_aliases.install()
