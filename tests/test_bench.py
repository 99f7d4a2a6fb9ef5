"""The throughput benchmark measures what it says: its physics limit is the task's own physics."""

import numpy as np
from mujoco import rollout

from mw_lib.commands import bench
from mw_lib.tasks import phase_tracking
from mw_lib.tasks.phase_tracking import N_SUBSTEPS, BatchedPhaseTracking


def test_recorded_rollout_calls_replay_to_the_tasks_own_states():
    env = BatchedPhaseTracking(4, seed=3, n_threads=1)
    env.reset()
    recorder = bench._RecordingRollout(rollout)
    phase_tracking.rollout = recorder
    try:
        finals = []
        for _ in range(3):
            env.step(np.zeros((4, 12)))
            finals.append(env.state.copy())
    finally:
        phase_tracking.rollout = rollout
    assert len(recorder.calls) == 3
    states, sensors = (np.zeros_like(a) for a in env._rollout_out)
    for (state0, controls), final in zip(recorder.calls, finals):
        assert controls.shape == (4, N_SUBSTEPS, env.models[0].nu)
        rollout.rollout(env.models, env._datas, state0, controls, nstep=N_SUBSTEPS,
                        skip_checks=True, state=states, sensordata=sensors)
        np.testing.assert_array_equal(states[:, -1], final)


def test_rate_counts_calls_and_items():
    calls = []
    rate = bench._rate(lambda: calls.append(1), float("inf"), per_call=10, n_calls=5)
    assert len(calls) == 6  # one warm-up call, then exactly n_calls timed ones
    assert rate > 0
