"""`python -m mw_lib bench`: physics, environment and training throughput on this machine.

Reports (steps per second):
- `physics_steps_per_s_full`, `physics_steps_per_s_feet_only`: bare `mj_step` of the standing model;
- `stand_env_control_steps_per_s`: the minimal dm_control stand environment at 100 Hz control;
- `task_physics_limit_env_steps_per_s`: the phase-tracking model's physics alone: the task's own
  `mujoco.rollout` calls (5 physics steps per control step, the same robots, states, controls and
  threads) replayed without the task around them, expressed in control steps;
- `task_env_steps_per_s`: the batched phase-tracking task (oscillators, observations, rewards,
  resets) under the untrained PPO policy's action noise (zero-mean residuals, std 0.37);
- `ppo_collect_env_steps_per_s`: SB3 PPO collecting rollouts (task + policy inference), the
  training path's environment side;
- `ppo_env_steps_per_s`: SB3 PPO learning on the vectorized task (rollouts and updates);
and the ratios of the last three to the physics limit.
"""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np

from mw_lib.go1 import constants as c
from mw_lib.go1.model import build_model

NAME = "bench"
HELP = "measure physics, environment and PPO steps per second"


def add_arguments(parser):
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement (s)")
    parser.add_argument("--n-envs", type=int, default=32, help="robots in the batched task")
    parser.add_argument("--threads", type=int, default=2, help="rollout threads")
    parser.add_argument("--ppo-steps", type=int, default=32768, help="env steps of the PPO probe")


def _rate(fn, seconds: float, per_call: int, n_calls: int | None = None) -> float:
    """Calls `fn` once to warm up, then for `seconds` (or exactly `n_calls` times); per_call * calls / s."""
    fn()  # warm-up
    n, start = 0, time.perf_counter()
    while (n < n_calls) if n_calls is not None else (time.perf_counter() - start < seconds):
        fn()
        n += 1
    return n * per_call / (time.perf_counter() - start)


def physics_rate(feet_only: bool, seconds: float) -> float:
    model = mujoco.MjModel.from_xml_string(build_model(feet_only=feet_only).to_xml_string())
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.ctrl[:] = c.DEFAULT_JOINT_POSE
    return _rate(lambda: mujoco.mj_step(model, data, 100), seconds, 100)


def stand_env_rate(seconds: float) -> float:
    from mw_lib.tasks.stand import stand

    env = stand(random=0, time_limit=1e9)
    env.reset()
    action = np.zeros(c.N_JOINTS)
    return _rate(lambda: env.step(action), seconds, 1)


# Standard deviation of the actions that drive the task measurement: the untrained PPO policy's
# (PPOConfig.log_std_init = -1.0), so the robots walk on the foot-trajectory prior and fall as
# rarely as early in training (uniform random residuals topple most robots within a second and
# make resets, not stepping, the measured work).
_PROBE_ACTION_STD = float(np.exp(-1.0))


class _RecordingRollout:
    """Stands in for `mujoco.rollout` inside the task: records every call's inputs, then runs it."""

    def __init__(self, real):
        self.real, self.calls = real, []

    def rollout(self, models, datas, initial_state, control, **kwargs):
        self.calls.append((initial_state.copy(), control.copy()))
        return self.real.rollout(models, datas, initial_state, control, **kwargs)


def task_rates(n_envs: int, threads: int, seconds: float) -> dict:
    """Returns the batched task's rate and the rate of its physics alone, both in env steps/s.

    The physics limit replays the very rollout calls that the task made while it was measured
    (the same models, states, controls, substeps and threads) with no task logic around them.
    """
    from mujoco import rollout

    from mw_lib.tasks import phase_tracking
    from mw_lib.tasks.phase_tracking import N_SUBSTEPS, BatchedPhaseTracking

    env = BatchedPhaseTracking(n_envs, seed=0, n_threads=threads)
    env.reset()
    rng = np.random.default_rng(0)

    def task_step():
        action = np.clip(rng.normal(0.0, _PROBE_ACTION_STD, (n_envs, 12)), -1, 1)
        _, _, term, trunc = env.step(action)
        done = np.flatnonzero(term | trunc)
        if len(done):
            env.reset(done)

    for _ in range(50):  # start walking
        task_step()
    recorder = _RecordingRollout(rollout)
    phase_tracking.rollout = recorder
    try:
        task = _rate(task_step, seconds, n_envs)
    finally:
        phase_tracking.rollout = rollout
    states, sensors = env._rollout_out
    calls = iter(recorder.calls)

    def physics_step():
        state0, controls = next(calls)
        rollout.rollout(env.models, env._datas, state0, controls, nstep=N_SUBSTEPS,
                        persistent_pool=threads > 1, skip_checks=True, state=states, sensordata=sensors)

    limit = _rate(physics_step, float("inf"), n_envs, n_calls=len(recorder.calls) - 1)
    return {"task_env_steps_per_s": task, "task_physics_limit_env_steps_per_s": limit}


def ppo_rates(n_envs: int, threads: int, steps: int) -> dict:
    import tempfile

    from mw_lib.training.low_level import PPOConfig, train_low_level

    # The default rollout size (n_envs * n_steps = 8192) at every robot count, so that only the
    # robots per SB3 step change between measurements.
    rollout_size = PPOConfig.n_envs * PPOConfig.n_steps
    cfg = PPOConfig(total_steps=steps, n_envs=n_envs, n_steps=max(1, rollout_size // n_envs),
                    n_threads=threads, progress_bar=False, eval_every=10**12, checkpoint_every=10**12)
    with tempfile.TemporaryDirectory() as tmp:
        sidecar = train_low_level(cfg, out_dir=tmp, final_eval=False, quiet=True)
    return {"ppo_env_steps_per_s": sidecar["env_steps_per_s"],
            "ppo_collect_env_steps_per_s": sidecar["collect_env_steps_per_s"]}


def run(args) -> dict:
    out = {
        "physics_steps_per_s_full": physics_rate(False, args.seconds),
        "physics_steps_per_s_feet_only": physics_rate(True, args.seconds),
        "stand_env_control_steps_per_s": stand_env_rate(args.seconds),
    }
    out.update(task_rates(args.n_envs, args.threads, args.seconds))
    out.update(ppo_rates(args.n_envs, args.threads, args.ppo_steps))
    limit = out["task_physics_limit_env_steps_per_s"]
    out["task_to_physics_ratio"] = out["task_env_steps_per_s"] / limit
    out["ppo_collect_to_physics_ratio"] = out["ppo_collect_env_steps_per_s"] / limit
    out["ppo_to_physics_ratio"] = out["ppo_env_steps_per_s"] / limit
    out.update({"n_envs": args.n_envs, "threads": args.threads,
                "load_average_1min": round(os.getloadavg()[0], 2),
                "command": f"python -m mw_lib bench --json --seconds {args.seconds:g} "
                           f"--ppo-steps {args.ppo_steps} --n-envs {args.n_envs} --threads {args.threads}"})
    return out
