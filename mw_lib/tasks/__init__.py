"""dm_control tasks of the Go1: standing, low-level phase tracking, high-level phase modulation.

`load(task_name, **kwargs)` returns a task as a dm_env environment, in the manner of
`dm_control.suite.load`; `TASKS` lists the names. Importing this package registers the gymnasium
ids `mw_lib/PhaseTracking-v0` and `mw_lib/PhaseModulation-v0` (`gymnasium.make(...)`).
"""

from __future__ import annotations

# Task name -> "module:function" returning a dm_env environment (imported on demand: the
# modulation task needs a trained low level).
TASKS = {
    "stand": "mw_lib.tasks.stand:stand",
    "phase_tracking": "mw_lib.tasks.phase_tracking:phase_tracking",
    "phase_modulation": "mw_lib.tasks.phase_modulation:phase_modulation_default",
}
GYM_IDS = {
    "mw_lib/PhaseTracking-v0": "mw_lib.tasks.vec_env:PhaseTrackingGymEnv",
    "mw_lib/PhaseModulation-v0": "mw_lib.tasks.phase_modulation:PhaseModulationGymEnv",
}


def load(task_name: str, **kwargs):
    """The named task as a dm_env environment (`TASKS`); kwargs go to its constructor."""
    import importlib

    from mw_lib.errors import MwError

    if task_name not in TASKS:
        raise MwError(f"unknown task {task_name!r}; one of {sorted(TASKS)}")
    module, func = TASKS[task_name].split(":")
    return getattr(importlib.import_module(module), func)(**kwargs)


def register_gym() -> None:
    """Registers the gymnasium ids (idempotent)."""
    import gymnasium as gym

    for env_id, entry in GYM_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry)


register_gym()
