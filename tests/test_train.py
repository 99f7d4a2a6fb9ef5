"""Training: a short PPO run learns (r_Phase rises), and checkpoints load back the same policy."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from mw_lib.policies.export import export_torchscript, load_torchscript
from mw_lib.policies.low_level import LowLevelPolicy
from mw_lib.tasks.phase_tracking import NO_RANDOMIZATION, TaskConfig
from mw_lib.training.low_level import PPOConfig, train_low_level

# Plain joint targets, walking commands only, 2-s episodes: standing on four feet is penalized by
# the swing half of r_Phase, and lifting the swing legs is the first thing PPO learns.
LEARN_TASK = dataclasses.replace(TaskConfig(), randomization=NO_RANDOMIZATION, stand_probability=0.0,
                                 trajectory_prior=False, action_scale=(0.2, 0.5, 0.5),
                                 episode_seconds=2.0)
LEARN_PPO = PPOConfig(total_steps=32768, n_envs=16, n_steps=256, batch_size=1024, n_threads=1,
                      torch_threads=1, progress_bar=False, eval_every=10**9, checkpoint_every=16384,
                      seed=0, learning_rate=1e-3, learning_rate_final=1e-3)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("learn")
    sidecar = train_low_level(LEARN_PPO, LEARN_TASK, out, final_eval=False, quiet=True)
    return out, sidecar


@pytest.mark.slow
def test_short_ppo_run_raises_the_phase_reward(short_run):
    out, _ = short_run
    log = pd.read_csv(out / "tensorboard" / "progress.csv")
    phase = (log["reward/stance_grf"] + log["reward/swing_grf"]).to_numpy()
    assert len(phase) == 8
    assert phase[-2:].mean() > phase[:2].mean() + 0.002


@pytest.mark.slow
def test_sidecar_and_checkpoints(short_run):
    out, sidecar = short_run
    assert sidecar["env_steps"] == 32768 and sidecar["env_steps_per_s"] > 0
    assert sidecar["task_config"]["trajectory_prior"] is False
    assert (out / "checkpoints" / "step_000016384" / "policy.zip").exists()
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))


@pytest.mark.slow
def test_saved_policy_and_torchscript_give_the_same_actions(short_run, tmp_path):
    out, sidecar = short_run
    import json

    (out / "policy.json").write_text(json.dumps(sidecar, default=float))
    policy = LowLevelPolicy.load(out)
    assert policy.task_config == LEARN_TASK
    obs = np.random.default_rng(0).normal(size=(7, 53))
    act = load_torchscript(export_torchscript(policy, tmp_path / "policy.ts"))
    np.testing.assert_allclose(act(obs), policy(obs), atol=1e-5)
