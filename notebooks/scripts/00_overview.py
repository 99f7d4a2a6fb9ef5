# %% [markdown]
# # 00 Overview: the map of the repository and the pipeline
#
# This repository reproduces *Music-Driven Legged Robots: Synchronized Walking to Rhythmic Beats*
# (Hou, Zhang, Wei, Dong, Yi, Zhai, Zhang) in simulation: a Unitree **Go1** quadruped, simulated in
# MuJoCo through `dm_control`, walks so that its right-front (RF) foot strikes the ground on the beats
# of a piece of music.
#
# The controller is hierarchical:
#
# * four **phase oscillators** (one per leg) with ground-reaction-force feedback (paper eq. 5-7) turn a
#   stepping frequency into leg phases, integrated at 1000 Hz;
# * a **low-level phase tracker** `pi_l` (PPO, 100 Hz) outputs joint targets that make the legs follow
#   those phases, at any commanded velocity and frequency (1-4 Hz);
# * a **high-level phase modulator** `pi_h` (PPO, 20 Hz, low level frozen) adds `delta_omega` to the
#   music's tempo so that the RF oscillator's phase lines up with the music's beat phase;
# * a **GRF estimator** predicts the foot forces from proprioception, for robots without force sensors;
# * a **music tracker** turns audio into tempo, beats and beat phase, offline or causally in real time.
#
# This notebook only reads the repository: it lists what is here, which notebooks and results exist,
# and the versions of the key packages. It writes nothing.

# %% [markdown]
# Parameters (papermill injects its own after this cell; the overview behaves the same in smoke mode).

# %% tags=["parameters"]
SMOKE = False

# %% [markdown]
# ## The pipeline: numbered notebooks, run in order
#
# `make reproduce` executes them all headless into `results/executed/` on the shipped checkpoints;
# `make smoke` runs them with `SMOKE=True` (small, fast) into a scratch folder; `make test` runs the
# smoke versions as part of the test suite. Each notebook also runs on its own from the shipped files.
#
# | notebook | what it does | what it produces (paper counterpart) |
# |---|---|---|
# | `00_overview` | this map | nothing |
# | `01_music_features` | offline and online (causal) music analysis at 100 fps: onset envelope, beats, smoothed beat train, beat phase, tempo; beat tracking against ground truth on the shipped stand-in music | music-features figure (Fig. 2); beat-tracking F-measure, CMLt, AMLt |
# | `02_oscillator` | the GRF-feedback oscillator on its own: phase rate over the ring, swing and stance halves, initial phases by load | oscillator-loop figure (Fig. 4) |
# | `03_train_low_level` | trains the low-level phase tracker with PPO (r_Phase, randomized velocity and frequency commands) | low-level checkpoint in `results/checkpoints/`, learning curves |
# | `04_frequency_tracking` | follows f in {1.5, ..., 4.0} Hz at v = 0.8 m/s; touchdowns, per-cycle frequency, base height, gait film strips | Fig. 5, 6, 7; frequency deviation mean and variance per f |
# | `05_grf_estimator` | trains and evaluates the GRF estimator; frequency tracking with sim, predicted and constant G | estimator checkpoint, MSE, comparison table (section III-C) |
# | `06_train_high_level` | trains the phase modulator with the rhythm reward and the two ablation rewards (Reward1, Reward2) | three high-level checkpoints, learning curves |
# | `07_rhythm_sync` | dances to the three tracks (stand-ins at 89.6, 120.0, 181.8 BPM) with each reward: dt_max, omega_std; beat-alignment plots; rendered frames | Table I, Fig. 8, Fig. 1 and 3 (simulation counterparts) |
# | `08_realtime` | the controller against the wall clock with streamed audio: timing at 1000/100/20 Hz, latency compensation, median tempo filter; beat lights | real-time timings (section IV-C), Fig. 9 (simulation counterpart) |
# | `09_report` | every paper figure and number beside ours, generated from the results | the reproduction report |
#
# The notebooks actually present, with the title of each and whether an executed copy exists:

# %%
from pathlib import Path

import mw_lib
from mw_lib import NOTEBOOKS_DIR, REPO_ROOT, RESULTS_DIR
from mw_lib.runner import EXECUTED_DIR, list_notebooks


def title_of(path):
    """Returns the first markdown heading of a notebook."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("#"):
                    return line.lstrip("# ").strip()
    return "(no title)"


for path in list_notebooks(NOTEBOOKS_DIR):
    executed = "executed" if (EXECUTED_DIR / path.name).exists() else "not executed yet"
    print(f"{path.name:32s} {executed:17s} {title_of(path)}")

# %% [markdown]
# ## The library `mw_lib`
#
# | module | contents |
# |---|---|
# | `mw_lib/go1/` | the Go1 MJCF built in code (`constants.py` holds every number), PD control, sensors, the `Physics` accessors in the paper's leg order |
# | `mw_lib/tasks/` | dm_control tasks: standing, low-level phase tracking, high-level phase modulation |
# | `mw_lib/oscillator.py` | the four GRF-feedback phase oscillators (paper eq. 5-7) |
# | `mw_lib/rewards.py` | reward terms: r_Phase, r_Rhythm, Reward1, Reward2, locomotion terms |
# | `mw_lib/music/` | audio loading, onset envelope, tempo, offline and online beat tracking, synthesized and rendered stand-in music |
# | `mw_lib/commands/`, `mw_lib/cli.py` | the command line: `python -m mw_lib model / bench / beats / track-frequency / dance` |
# | `mw_lib/runner.py` | this headless notebook runner (papermill) |
# | `mw_lib/errors.py` | the error types, each with a message that names the problem |
#
# Folders: `data/` (music manifests, stand-ins; AIST++ audio is user-supplied), `results/`
# (`checkpoints/`, `figures/`, `tables/`, `executed/`), `tests/`, `environment/` (pinned
# requirements, system packages, setup script).
#
# The modules present now:

# %%
import importlib
import pkgutil

for info in sorted(pkgutil.walk_packages(mw_lib.__path__, "mw_lib.", onerror=lambda name: None), key=lambda i: i.name):
    if info.name.startswith("mw_lib.commands.") or info.name == "mw_lib.__main__":
        continue
    try:
        module = importlib.import_module(info.name)
        doc = (module.__doc__ or "").strip().splitlines()
        status = doc[0] if doc else "(no docstring)"
    except Exception as err:  # a module under construction: report it, do not stop the map
        status = f"IMPORT ERROR {type(err).__name__}: {err}"
    print(f"{info.name:32s} {status}")

# %% [markdown]
# The command-line entry points (DESIGN.md section 7); each accepts `--json`:

# %%
from mw_lib.cli import build_parser

parser = build_parser()
subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
for choice in subparsers._choices_actions:
    print(f"python -m mw_lib {choice.dest:18s} {choice.help}")


# %% [markdown]
# ## Results present
#
# The shipped and generated files under `results/` (executed notebooks excluded):

# %%
def size_text(n_bytes):
    for unit in ("B", "KB", "MB", "GB"):
        if n_bytes < 1024 or unit == "GB":
            return f"{n_bytes:.0f} {unit}" if unit == "B" else f"{n_bytes:.1f} {unit}"
        n_bytes /= 1024


for folder in ("checkpoints", "figures", "tables"):
    files = sorted(p for p in (RESULTS_DIR / folder).rglob("*") if p.is_file())
    print(f"results/{folder}/: {len(files)} file(s)")
    for path in files:
        print(f"    {str(path.relative_to(RESULTS_DIR / folder)):50s} {size_text(path.stat().st_size)}")

# %% [markdown]
# ## Environment
#
# Versions of the key packages (pinned in `environment/requirements.txt`) and of the MuJoCo renderer in use:

# %%
import os
import platform
from importlib.metadata import PackageNotFoundError, version

print(f"python {platform.python_version()} on {platform.platform()}")
print(f"mw_lib {mw_lib.__version__} at {REPO_ROOT}")
for package in ("mujoco", "dm-control", "torch", "stable-baselines3", "gymnasium", "numpy",
                "scipy", "librosa", "mir_eval", "music21", "papermill"):
    try:
        print(f"{package:18s} {version(package)}")
    except PackageNotFoundError:
        print(f"{package:18s} NOT INSTALLED")
print(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '(unset)')}")

# %% [markdown]
# ## Conventions (from DESIGN.md)
#
# * Legs and oscillators are indexed 0..3 in the paper's order **RF, LF, RH, LH** (Unitree FR, FL, RR, RL);
#   oscillator 0 (RF) is bound to the music.
# * Phase phi in [0, 2 pi): swing phi in [0, pi), stance phi in [pi, 2 pi); the RF leg's peak ground force
#   (its kinematic beat) belongs at phi = 3 pi / 2. Music phase theta = 3 pi / 2 exactly at each beat.
# * Normalized GRF G_i = min(N_i / (g M), 1). Units SI; names carry non-obvious units (`freq_hz`, `tempo_bpm`).
# * Rates: physics >= 500 Hz, oscillators 1000 Hz, low level and GRF estimator 100 Hz, high level 20 Hz.

# %% [markdown]
# ## What this shows
#
# Counted from the same listings as above (the notebooks folder, the `mw_lib` package, the command
# line and `results/`); this notebook reads files only, it measures nothing about the robot.

# %%
listed_notebooks = list_notebooks(NOTEBOOKS_DIR)
n_executed = sum((EXECUTED_DIR / p.name).exists() for p in listed_notebooks)
listed_modules = [i.name for i in pkgutil.walk_packages(mw_lib.__path__, "mw_lib.", onerror=lambda name: None)
                  if not (i.name.startswith("mw_lib.commands.") or i.name == "mw_lib.__main__")]
import_errors = []
for name in listed_modules:
    try:
        importlib.import_module(name)
    except Exception:
        import_errors.append(name)
result_counts = {folder: sum(p.is_file() for p in (RESULTS_DIR / folder).rglob("*"))
                 for folder in ("checkpoints", "figures", "tables")}
print(f"- notebooks/: {len(listed_notebooks)} numbered notebooks, {n_executed} of them with an executed copy "
      f"in results/executed/.")
print(f"- mw_lib: {len(listed_modules)} modules listed (commands/ and __main__ left out), "
      f"{len(import_errors)} failed to import{': ' + ', '.join(import_errors) if import_errors else ''}.")
print(f"- command line: {len(subparsers._choices_actions)} subcommands of `python -m mw_lib`.")
print("- results/: " + ", ".join(f"{n} file(s) in {folder}/" for folder, n in result_counts.items()) + ".")
