"""The GRF estimator, the 'predicted' G source and its rho curriculum (paper section III-C)."""

import dataclasses

import numpy as np
import pytest

from mw_lib import oscillator as osc
from mw_lib.errors import CheckpointError, ObservationError
from mw_lib.go1 import constants as c
from mw_lib.policies.grf_estimator import (FRAME_SIZE, EstimatorConfig, GrfEstimator, InputHistory,
                                           collect_dataset, input_frame, lead_target)
from mw_lib.tasks.phase_tracking import (NO_RANDOMIZATION, BatchedPhaseTracking, PhaseTrackingCore,
                                         TaskConfig)

SMALL = EstimatorConfig(history_steps=2, hidden=(16, 16), epochs=2, batch_size=64)
QUIET = TaskConfig(randomization=NO_RANDOMIZATION)


class ZeroPolicy:
    """Stands still on the trajectory prior: actions 0, with the task config a policy carries."""

    def __init__(self, task_config=QUIET):
        self.task_config = task_config

    def __call__(self, obs):
        return np.zeros((len(obs), c.N_JOINTS))


class FixedEstimator:
    """A stand-in estimator that returns a fixed G_pred and counts its calls."""

    history_steps = 1
    contact_threshold_n = 1.0

    def __init__(self, g_pred):
        self.g_pred = np.asarray(g_pred, dtype=float)
        self.calls = 0

    def new_history(self, n):
        return InputHistory(n, 1)

    def __call__(self, inputs):
        self.calls += 1
        return np.broadcast_to(self.g_pred, (len(inputs), c.N_LEGS)).copy()


@pytest.fixture(scope="module")
def env():
    task = BatchedPhaseTracking(2, QUIET, seed=0)
    task.reset()
    return task


def test_estimator_input_and_output_shapes_and_range():
    est = GrfEstimator(SMALL)
    assert est.input_size == 2 * FRAME_SIZE == 56
    x = np.random.default_rng(0).normal(0, 50.0, (7, est.input_size))  # far outside any data
    g = est(x)
    assert g.shape == (7, 4)
    assert np.all((g >= 0) & (g <= 1))
    with pytest.raises(ObservationError, match="56"):
        est(np.zeros((7, 28)))


def test_inputs_read_from_sensordata_through_the_layout(env):
    frame = input_frame(env.layout, env.sensordata)
    assert frame.shape == (2, FRAME_SIZE)
    np.testing.assert_allclose(frame[:, :12], env.layout.joint_angles(env.sensordata) - c.HOME_JOINT_POSE)
    np.testing.assert_allclose(frame[:, 12:24], env.layout.joint_velocities(env.sensordata))
    assert np.all(frame[:, 24:] == 1.0)  # standing: every foot switch closed
    history = InputHistory(2, 3)
    first = history.push(env.layout, env.sensordata, fresh=np.array([True, True]))
    np.testing.assert_allclose(first.reshape(2, 3, FRAME_SIZE), np.repeat(frame[:, None], 3, axis=1))
    later = env.sensordata.copy()
    later[:, env.layout.touch] = 0.0  # both robots in the air
    x = history.push(env.layout, later, fresh=np.array([False, True])).reshape(2, 3, FRAME_SIZE)
    assert np.all(x[:, 0, 24:] == 0.0)  # newest first
    assert np.all(x[0, 1, 24:] == 1.0) and np.all(x[1, 1, 24:] == 0.0)  # robot 1 restarted


def test_numpy_forward_matches_torch_and_fit_learns():
    import torch

    rng = np.random.default_rng(1)
    est = GrfEstimator(dataclasses.replace(SMALL, batch_size=100, learning_rate=3e-3))
    x = rng.normal(size=(1000, est.input_size))
    y = 1 / (1 + np.exp(-(x[:, :4] - x[:, 4:8])))  # a learnable target in (0, 1)
    stats = est.fit(x, y, epochs=10)
    assert stats["mse_after"] < 0.5 * stats["mse_before"]
    with torch.no_grad():
        z = torch.as_tensor(((x - est.in_mean) / est.in_std).astype(np.float32))
        reference = torch.sigmoid(est.net(z)).numpy()
    np.testing.assert_allclose(est(x), reference, atol=1e-5)


def test_save_and_load_round_trip(tmp_path):
    est = GrfEstimator(SMALL)
    x = np.random.default_rng(2).normal(size=(300, est.input_size))
    est.fit(x, np.full((300, 4), 0.3), epochs=1)
    est.save(tmp_path)
    back = GrfEstimator.load(tmp_path)
    assert back.config == SMALL
    np.testing.assert_array_equal(back(x), est(x))
    with pytest.raises(CheckpointError, match="lacks"):
        GrfEstimator.load(tmp_path / "nowhere")


def test_rho_schedule_is_iteration_over_n():
    n = 8
    assert [osc.rho_schedule(k, n) for k in range(n + 2)] == [k / n for k in range(n + 1)] + [1.0]
    assert osc.rho_schedule(0, 0) == 0.0


def test_predicted_source_mixes_g_in_the_oscillator_step():
    """Hand-made case: G = min(0.75 G_sim + 0.25 G_pred, 1), integrated in two 1-ms Euler steps."""
    from mujoco import MjModel

    from mw_lib.go1.model import build_model
    from mw_lib.go1.physics import Go1Layout

    model = MjModel.from_xml_string(build_model().to_xml_string())
    layout = Go1Layout.from_model(model)
    core = PhaseTrackingCore(1, TaskConfig(grf_source="predicted"), layout, np.random.default_rng(0))
    g_sim = np.array([0.4, 0.6, 1.0, 0.2])
    g_pred = np.array([0.8, 0.1, 0.9, 0.0])
    sensordata = np.zeros((1, model.nsensordata))
    sensordata[0, layout.touch] = g_sim * c.GRAVITY * layout.total_mass
    sensordata[0, layout.touch[2]] *= 1.5  # saturates: G_sim = min(1.5, 1) = 1
    estimator = FixedEstimator(g_pred)
    core.set_grf_estimator(estimator, rho=0.25)
    core.set_commands(np.array([0]), 0.8, 2.0)
    core.phi[:] = [0.3, 2.0, 4.0, 5.5]
    core.predict_grf(sensordata)
    np.testing.assert_allclose(core.grf_target[0], g_sim)
    expected_g = np.minimum(0.75 * g_sim + 0.25 * g_pred, 1.0)  # [0.5, 0.475, 0.975, 0.15]
    phi = core.phi[0].copy()
    omega, sigma = 2 * np.pi * 2.0, 2 * np.pi
    for _ in range(2):
        phi = phi + 1e-3 * (omega - sigma * expected_g * np.cos(phi))
    returned = core.advance_oscillators(sensordata, 0.002)
    np.testing.assert_allclose(core.grf[0], expected_g)
    np.testing.assert_allclose(returned[0], g_sim)  # the sim G is still what is returned
    np.testing.assert_allclose(core.phi[0], np.mod(phi, 2 * np.pi), atol=1e-12)
    core.rho = 1.0
    core.advance_oscillators(sensordata, 0.002)
    np.testing.assert_allclose(core.grf[0], g_pred)


def test_prediction_is_made_once_per_control_step_and_held():
    task = BatchedPhaseTracking(2, dataclasses.replace(QUIET, grf_source="predicted"), seed=0)
    estimator = FixedEstimator([0.25, 0.5, 0.75, 1.0])
    task.core.set_grf_estimator(estimator, rho=1.0)
    task.reset()
    task.set_commands(0.8, 2.0)
    for _ in range(3):
        task.step(np.zeros((2, c.N_JOINTS)))
    assert estimator.calls == 3  # 3 control steps, 15 physics steps
    np.testing.assert_allclose(task.core.grf, [[0.25, 0.5, 0.75, 1.0]] * 2)
    sim = BatchedPhaseTracking(1, QUIET, seed=0)
    with pytest.raises(ValueError, match="grf_source"):
        TaskConfig(grf_source="estimated")
    sim.core.predict_grf(sim.sensordata)  # no-op for the other sources
    assert sim.core.grf_inputs is None


def test_collect_dataset_pairs_inputs_with_sim_g():
    data = collect_dataset(ZeroPolicy(), n_envs=2, seconds=0.1, history_steps=3)
    assert data["inputs"].shape == (20, 3 * FRAME_SIZE)
    assert data["targets"].shape == (20, 4)
    assert np.all((data["targets"] >= 0) & (data["targets"] <= 1))
    assert set(np.unique(data["inputs"][:, 24:28])) <= {0.0, 1.0}


def test_curriculum_sends_weights_to_the_core_that_steps_the_physics():
    """A 3-iteration PPO run: rho = 0, 1/3, 2/3 and the core's estimator equals the trainer's."""
    from stable_baselines3 import PPO

    from mw_lib.tasks.vec_env import PhaseTrackingVecEnv
    from mw_lib.training.grf import GrfCurriculumCallback

    vec_env = PhaseTrackingVecEnv(2, dataclasses.replace(QUIET, grf_source="predicted"), seed=0,
                                  n_threads=1)
    model = PPO("MlpPolicy", vec_env, n_steps=16, batch_size=32, n_epochs=1, device="cpu", seed=0,
                policy_kwargs=dict(net_arch=[16]))
    trainer = GrfEstimator(SMALL)
    callback = GrfCurriculumCallback(trainer, vec_env.task, n_iterations=3)
    model.learn(total_timesteps=3 * 32, callback=callback)
    assert [row["rho"] for row in callback.history] == [0.0, 1 / 3, 2 / 3]
    assert [row["samples"] for row in callback.history] == [32, 32, 32]
    core = vec_env.task.core
    assert core.rho == 1.0 and core.grf_estimator is not trainer  # its own copy, as a worker's
    for key, value in trainer.state().items():
        np.testing.assert_array_equal(core.grf_estimator.state()[key], value)
    assert not np.allclose(trainer.in_std, 1.0)  # the normalization was fitted and sent too
    vec_env.task.step(np.zeros((2, c.N_JOINTS)))  # the next physics step uses the sent weights
    np.testing.assert_allclose(core.g_pred, trainer(core.grf_inputs))
    np.testing.assert_allclose(core.grf, osc.mixed_grf(vec_env.task.last_grf_sim, core.g_pred, 1.0))


def test_evaluation_runs_the_predicted_source_with_the_policys_estimator(tmp_path):
    from mw_lib.evaluation.frequency_tracking import rollout_low_level
    from mw_lib.policies.registry import attach_grf_estimator

    policy = ZeroPolicy()
    with pytest.raises(CheckpointError, match="lacks its GRF estimator"):
        attach_grf_estimator(policy, tmp_path, required=True)
    attach_grf_estimator(policy, tmp_path)
    with pytest.raises(CheckpointError, match="estimator"):
        rollout_low_level(policy, [2.0], seconds=0.05, grf_source="predicted")
    GrfEstimator(SMALL).save(tmp_path)
    attach_grf_estimator(policy, tmp_path, required=True)
    assert policy.grf_estimator.config == SMALL
    traces = rollout_low_level(policy, [2.0], seconds=0.05, grf_source="predicted")
    assert traces["grf"].shape == (1, 25, 4)


@pytest.mark.notebook
@pytest.mark.slow
def test_notebook_05_records_its_metrics(smoke_notebook):
    from mw_lib.runner import load_metrics

    m = load_metrics("05_grf_estimator", smoke_notebook("05_grf_estimator.ipynb"))
    assert m["smoke"] is True
    assert 0.0 <= m["estimator_heldout_mse"] < 0.25
    # Feedback-free oscillators that start in phase (standing) stay in phase: never a trot.
    assert m["settle_constant_stand_settled_share"] == 0.0


@pytest.mark.slow
def test_feedback_diagnosis_runs_one_policy_on_both_g_sources_and_scores_the_estimate():
    """The shipped predicted policy at 2.5 Hz: one row per G source fed to the oscillators, the
    estimator's error only in the G_pred run, and the estimate close to G_sim there."""
    from mw_lib.evaluation.grf_sources import DIAGNOSIS_COLUMNS, feedback_diagnosis
    from mw_lib.policies.registry import load_low_level

    table = feedback_diagnosis({"p": load_low_level("predicted")}, [2.5], seconds=5.0, warmup_s=2.0)
    assert list(table.columns) == list(DIAGNOSIS_COLUMNS)
    assert list(table["oscillators_fed"]) == ["G_pred", "G_sim"]
    pred, sim = table.iloc[0], table.iloc[1]
    assert np.isnan(sim["mse_estimator"]) and pred["mse_estimator"] < 0.01
    assert abs(pred["stance_g_pred_mean"] - pred["stance_g_sim_mean"]) < 0.05
    assert 0.0 <= pred["swing_g_pred_mean"] < 0.1
    assert not table["fell"].any() and (table["deviation_mean_hz"].abs() < 0.2).all()


def test_lead_target_interpolates_between_the_reading_and_the_physics_steps_after_it():
    """Hand-computed: G rises by 0.1 per 2-ms physics step from 0 at the reading."""
    g0 = np.zeros((1, 4))
    subs = np.arange(1, 6, dtype=float)[None, :, None] * 0.1 * np.ones((1, 5, 4))
    np.testing.assert_allclose(lead_target(g0, subs, 0.0), g0)
    np.testing.assert_allclose(lead_target(g0, subs, 0.005), 0.25)  # 2.5 physics steps ahead
    np.testing.assert_allclose(lead_target(g0, subs, 0.01), 0.5)  # the next reading
    with pytest.raises(ValueError, match="past the 5 physics steps"):
        lead_target(g0, subs, 0.012)
    with pytest.raises(ValueError, match="target_lead_s"):
        EstimatorConfig(target_lead_s=0.02)


def test_collect_dataset_lead_targets_come_from_the_physics_steps_that_follow_the_reading():
    now = collect_dataset(ZeroPolicy(), n_envs=2, seconds=0.1, history_steps=3)
    np.testing.assert_array_equal(now["targets"], now["targets_now"])
    ahead = collect_dataset(ZeroPolicy(), n_envs=2, seconds=0.1, history_steps=3, target_lead_s=0.01)
    np.testing.assert_array_equal(ahead["targets_now"], now["targets_now"])  # same seed, same run
    # A lead of one control step is the next reading's G (no robot resets in 0.1 s).
    np.testing.assert_allclose(ahead["targets"][:-2], ahead["targets_now"][2:])
    assert not np.allclose(ahead["targets"], ahead["targets_now"])


def test_curriculum_fits_the_estimator_on_its_lead_target():
    """With a lead of one control step, the callback's targets are the next step's G_sim."""
    from mw_lib.training.grf import GrfCurriculumCallback

    task = BatchedPhaseTracking(2, dataclasses.replace(QUIET, grf_source="predicted"), seed=0)
    task.reset()
    task.set_commands(0.8, 2.0)
    callback = GrfCurriculumCallback(GrfEstimator(dataclasses.replace(SMALL, target_lead_s=0.01)), task, 3)
    callback.send_weights()
    targets_now = []
    for _ in range(4):
        task.step(np.zeros((2, c.N_JOINTS)))
        callback._on_step()
        targets_now.append(task.core.grf_target.copy())
    for k in range(3):
        np.testing.assert_allclose(callback._targets[k], targets_now[k + 1])


def test_refit_writes_the_policy_with_a_lead_estimator_and_keeps_the_curriculum_one(tmp_path):
    """A tiny refit of the shipped predicted policy: same policy files, new estimator, a record
    that `recipe_of` reads back."""
    import filecmp
    import json

    from mw_lib.policies.registry import load_low_level, low_level_dir
    from mw_lib.training.grf import EstimatorRefit, PredictedRecipe, config_to_dict, recipe_of, refit_into

    refit = EstimatorRefit(lead_s=0.005, n_envs=2, seconds=0.2, epochs=1, seed=3)
    shipped = low_level_dir("predicted")
    dest = tmp_path / "refit"
    side = refit_into(shipped, dest, refit)
    for name in ("policy.zip", "vecnormalize.pkl"):
        assert filecmp.cmp(shipped / name, dest / name, shallow=False)
    assert filecmp.cmp(shipped / "grf_estimator.pt",
                       dest / "curriculum_estimator" / "grf_estimator.pt", shallow=False)
    policy = load_low_level("predicted", folder=dest)
    assert policy.grf_estimator.config.target_lead_s == 0.005
    assert side["estimator_refit"]["samples"] == 2 * 20
    assert json.loads((dest / "policy.json").read_text())["estimator_refit"]["refit"] == config_to_dict(refit)
    recipe = PredictedRecipe(estimator_refit=refit)
    assert recipe_of({"recipe": config_to_dict(recipe)}) == recipe


def test_ship_run_refuses_a_run_whose_estimator_lead_or_refit_differ_from_the_recipe(tmp_path):
    """The shipped seed-3 fine-tune as a finished run: it ships under its own recipe, not under
    the lead recipe; once refit, only under a recipe with that refit, keeping the curriculum's."""
    import shutil

    from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR
    from mw_lib.training.grf import (PREDICTED_LEAD_RECIPE, PREDICTED_SLOW_GAIT_RECIPE, EstimatorRefit,
                                     refit_into, ship_run)

    run = tmp_path / "run"
    shutil.copytree(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR.with_name(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR.name + "_s3"), run)
    (run / "tensorboard").mkdir()
    shutil.move(run / "progress.csv", run / "tensorboard" / "progress.csv")
    recipe = dataclasses.replace(PREDICTED_SLOW_GAIT_RECIPE, seed=3)
    assert ship_run(run, tmp_path / "a", recipe)["recipe"]["estimator_target_lead_s"] == 0.0
    with pytest.raises(ValueError, match="estimator config"):
        ship_run(run, tmp_path / "b", dataclasses.replace(PREDICTED_LEAD_RECIPE, seed=3))
    with pytest.raises(ValueError, match="task randomization"):
        ship_run(run, tmp_path / "e", dataclasses.replace(
            recipe, randomization_from="results/checkpoints/low_level_sim_rough"))
    refit = EstimatorRefit(n_envs=2, seconds=0.2, epochs=1)
    refit_into(run, run, refit)
    with pytest.raises(ValueError, match="estimator refit"):
        ship_run(run, tmp_path / "c", recipe)
    side = ship_run(run, tmp_path / "d", dataclasses.replace(recipe, estimator_refit=refit))
    assert side["curriculum_estimator_config"]["epochs"] == 4  # the curriculum's, not the refit's 1
    assert side["estimator_config"]["target_lead_s"] == refit.lead_s
    assert (tmp_path / "d" / "curriculum_estimator" / "grf_estimator.pt").exists()


def test_fine_tune_trains_in_the_randomization_of_the_folder_it_is_given(tmp_path):
    """`randomization_from` replaces the initial policy's task randomization (the rough sim
    recipe's slopes and bumps here), and the sidecar and its command
    say so; the recipe's randomization is read from the same folder."""
    from mw_lib import REPO_ROOT
    from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR
    from mw_lib.training.grf import (FINE_TUNE_PPO, PREDICTED_LEAD_ROUGH_RECIPE, fine_tune,
                                     randomization_of)

    rough = REPO_ROOT / "results/checkpoints/low_level_sim_rough"
    want = randomization_of(rough)
    init = LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR.with_name("low_level_sim_slow_gait_s3")
    assert randomization_of(init) != want and want.rough and want.slope_range_deg[1] > 0
    assert PREDICTED_LEAD_ROUGH_RECIPE.randomization() == want
    ppo = dataclasses.replace(FINE_TUNE_PPO, n_envs=2, n_steps=8, batch_size=16, total_steps=16,
                              progress_bar=False, checkpoint_every=10**9)
    side = fine_tune("constant", init, tmp_path / "run", ppo, final_eval=False, quiet=True,
                     randomization_from=rough)
    assert side["task_config"]["randomization"]["rough_height_range_m"] == list(want.rough_height_range_m)
    assert side["task_config"]["randomization"]["slope_range_deg"] == list(want.slope_range_deg)
    assert side["randomization_from"] == "results/checkpoints/low_level_sim_rough"
    assert "--randomization-from results/checkpoints/low_level_sim_rough" in side["command"]
    with pytest.raises(CheckpointError, match="no policy sidecar"):
        randomization_of(tmp_path / "nowhere")


def test_a_fine_tune_after_the_curriculum_starts_from_the_trained_estimator_and_holds_rho_at_1(tmp_path):
    """`estimator_from`: rho is 1 on every rollout, the estimator is the initial policy's (its
    config, and a first-rollout error far below an untrained one's), and the sidecar and its
    command say so; ship_run takes the run under its `PredictedRobustRecipe` only."""
    import json

    from mw_lib.training.grf import (PredictedRobustRecipe, recipe_of, ship_run, train_robust_recipe)

    recipe = PredictedRobustRecipe(total_steps=32, n_envs=2, n_steps=8)
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    init_est = json.loads((recipe.init_dir() / "grf_estimator.json").read_text())["config"]
    assert [(h["rho"], h["rho_next"]) for h in side["curriculum"]] == [(1.0, 1.0), (1.0, 1.0)]
    assert side["rho_fixed"] == 1.0 and side["rho_iterations"] is None
    assert side["estimator_config"] == init_est and init_est["target_lead_s"] == 0.005
    assert side["curriculum"][0]["mse_before"] < 0.02  # an untrained estimator starts near 0.08
    assert side["estimator_from"] == recipe.init_folder
    assert f"--estimator-from {recipe.init_folder}" in side["command"]
    assert "--estimator-target-lead-s" not in side["command"]  # the flags the run did not use
    assert side["task_config"]["randomization"]["slope_range_deg"] == [0.0, 8.0]
    shipped = ship_run(tmp_path / "run", tmp_path / "shipped", recipe)
    assert shipped["recipe_class"] == "PredictedRobustRecipe"
    assert recipe_of(json.loads((tmp_path / "shipped" / "policy.json").read_text())) == recipe
    with pytest.raises(ValueError, match="task randomization"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(
            recipe, randomization_from="results/checkpoints/low_level_sim_rough"))
    with pytest.raises(ValueError, match="PPO config"):
        ship_run(tmp_path / "run", tmp_path / "y", dataclasses.replace(recipe, seed=4))
    with pytest.raises(ValueError, match="PPO config"):  # the gentler recipe's learning rates
        ship_run(tmp_path / "run", tmp_path / "z", dataclasses.replace(recipe, learning_rate=3e-5))


def test_a_fine_tune_from_an_estimator_refuses_what_it_cannot_do(tmp_path):
    from mw_lib.training.grf import FINE_TUNE_PPO, PREDICTED_ROBUST_RECIPE, fine_tune

    init = PREDICTED_ROBUST_RECIPE.init_dir()
    with pytest.raises(ValueError, match="needs source 'predicted'"):
        fine_tune("constant", init, tmp_path / "a", FINE_TUNE_PPO, estimator_from=init)
    with pytest.raises(ValueError, match="rho_iterations must be None"):
        fine_tune("predicted", init, tmp_path / "b", FINE_TUNE_PPO, estimator_from=init, rho_iterations=5)
    with pytest.raises(CheckpointError, match="lacks grf_estimator"):
        fine_tune("predicted", init, tmp_path / "c", FINE_TUNE_PPO, estimator_from=tmp_path)
    with pytest.raises(ValueError, match="freeze_estimator needs estimator_from"):
        fine_tune("predicted", init, tmp_path / "d", FINE_TUNE_PPO, freeze_estimator=True)


def test_a_frozen_estimator_keeps_its_weights_and_still_logs_its_error(tmp_path):
    """`freeze_estimator`: after the fine-tune the estimator is byte-for-byte the initial one, each
    rollout's MSE is recorded (before = after), and the sidecar, command and ship_run say so."""
    import json

    from mw_lib.training.grf import (PREDICTED_ROUGH_FROZEN_SLOW_GAIT_RECIPE, PredictedRobustRecipe,
                                     recipe_of, ship_run, train_robust_recipe)

    assert PREDICTED_ROUGH_FROZEN_SLOW_GAIT_RECIPE.freeze_estimator
    recipe = PredictedRobustRecipe(total_steps=32, n_envs=2, n_steps=8, freeze_estimator=True)
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    before = GrfEstimator.load(recipe.init_dir()).state()
    after = GrfEstimator.load(tmp_path / "run").state()
    assert before.keys() == after.keys()
    for key in before:
        np.testing.assert_array_equal(after[key], before[key])
    assert side["estimator_frozen"] is True and "--freeze-estimator" in side["command"]
    rows = side["curriculum"]
    assert len(rows) == 2 and all(r["mse_before"] == r["mse_after"] > 0 for r in rows)
    assert all(r["train_loss_last_epoch"] is None for r in rows)
    shipped = ship_run(tmp_path / "run", tmp_path / "shipped", recipe)
    assert recipe_of(shipped) == recipe
    with pytest.raises(ValueError, match="estimator freezing"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(recipe, freeze_estimator=False))


def test_a_fall_penalty_fine_tune_records_its_penalty_and_ships_only_under_its_recipe(tmp_path):
    """`PredictedRobustRecipe.fall_penalty` reaches the task the fine-tune trains in: the sidecar's
    task config and command carry it, and ship_run refuses the run under a recipe without it."""
    from mw_lib.training.grf import PredictedRobustRecipe, recipe_of, ship_run, train_robust_recipe

    recipe = PredictedRobustRecipe(total_steps=32, n_envs=2, n_steps=8, freeze_estimator=True,
                                   fall_penalty=-10.0)
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    assert side["task_config"]["fall_penalty"] == -10.0
    assert "--fall-penalty -10" in side["command"]
    assert recipe_of(ship_run(tmp_path / "run", tmp_path / "shipped", recipe)) == recipe
    with pytest.raises(ValueError, match="fall penalty"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(recipe, fall_penalty=0.0))


def test_a_high_swing_fine_tune_walks_with_its_prior_and_ships_only_under_its_recipe(tmp_path):
    """`PredictedRobustRecipe.prior_swing_height_m` reaches the task the fine-tune trains in and the
    policy it ships (loaded again, it walks with that prior), the command carries it, and ship_run
    refuses the run under a recipe without it."""
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.training.grf import PredictedRobustRecipe, recipe_of, ship_run, train_robust_recipe

    recipe = PredictedRobustRecipe(total_steps=32, n_envs=2, n_steps=8, freeze_estimator=True,
                                   prior_swing_height_m=(0.10, 0.07))
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    assert tuple(side["task_config"]["prior_swing_height_m"]) == (0.10, 0.07)
    assert "--prior-swing-height 0.1 0.07" in side["command"]
    shipped = ship_run(tmp_path / "run", tmp_path / "shipped", recipe)
    assert recipe_of(shipped) == recipe
    assert LowLevelPolicy.load(tmp_path / "shipped").task_config.prior_swing_height_m == (0.10, 0.07)
    with pytest.raises(ValueError, match="prior swing height"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(recipe, prior_swing_height_m=None))


def test_a_swing_contact_fine_tune_pays_the_cost_and_ships_only_under_its_recipe(tmp_path):
    """`PredictedRobustRecipe.swing_contact` reaches the reward the fine-tune trains with: the
    sidecar's reward config and command carry it, the run logs the term (a cost, < 0), and ship_run
    refuses the run under a recipe without it."""
    import csv

    from mw_lib.training.grf import PredictedRobustRecipe, recipe_of, ship_run, train_robust_recipe

    recipe = PredictedRobustRecipe(total_steps=32, n_envs=2, n_steps=8, freeze_estimator=True,
                                   swing_contact=-0.5)
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    assert side["task_config"]["reward"]["swing_contact"] == -0.5
    assert "--swing-contact -0.5" in side["command"]
    rows = list(csv.DictReader(open(tmp_path / "run" / "tensorboard" / "progress.csv")))
    assert all(float(r["reward/swing_contact"]) <= 0 for r in rows)
    assert recipe_of(ship_run(tmp_path / "run", tmp_path / "shipped", recipe)) == recipe
    with pytest.raises(ValueError, match="swing-contact cost"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(recipe, swing_contact=0.0))


def test_a_rough_range_fine_tune_trains_on_that_ground_and_ships_only_under_its_recipe(tmp_path):
    """`PredictedRobustRecipe.rough_height_range_m` replaces the rough range of the randomization
    it is taken from (the rest unchanged), the sidecar's task config and command carry it, and
    ship_run refuses the run under a recipe without it."""
    from mw_lib.training.grf import (PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, recipe_of, ship_run,
                                     train_robust_recipe)

    base = dataclasses.replace(PREDICTED_ROUGH_FROZEN_FULL_SLOW_GAIT_RECIPE, total_steps=32, n_envs=2,
                               n_steps=8)
    recipe = dataclasses.replace(base, rough_height_range_m=(0.02, 0.06))
    assert recipe.randomization() == dataclasses.replace(base.randomization(),
                                                         rough_height_range_m=(0.02, 0.06))
    assert base.randomization().rough_height_range_m == (0.0, 0.05)
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    assert tuple(side["task_config"]["randomization"]["rough_height_range_m"]) == (0.02, 0.06)
    assert "--rough-height-range 0.02 0.06" in side["command"]
    assert recipe_of(ship_run(tmp_path / "run", tmp_path / "shipped", recipe)) == recipe
    with pytest.raises(ValueError, match="task randomization"):
        ship_run(tmp_path / "run", tmp_path / "x", base)


def test_estimator_errors_score_every_estimator_on_the_same_rollouts():
    """Two copies of one estimator score the same; an estimator that always says 0 scores the
    mean of G^2 over the same samples, which is larger; other inputs are refused by name."""
    from mw_lib.errors import MwError
    from mw_lib.evaluation import robustness as rb
    from mw_lib.policies.low_level import LowLevelPolicy
    from mw_lib.policies.registry import attach_grf_estimator
    from mw_lib.training.grf import PREDICTED_ROBUST_RECIPE

    folder = PREDICTED_ROBUST_RECIPE.init_dir()
    policy = LowLevelPolicy.load(folder)
    attach_grf_estimator(policy, folder, required=True)
    est = policy.grf_estimator

    class Zero:
        config = est.config

        def __call__(self, x):
            return np.zeros((len(x), c.N_LEGS))

    res = rb.estimator_errors(policy, {"a": est, "b": GrfEstimator.load(folder), "zero": Zero()},
                              rb.ROUGH, n_episodes=2, seconds=1.5, skip_s=0.5)
    assert res["a"] == pytest.approx(res["b"], rel=1e-9) and 0 < res["a"] < res["zero"]
    assert res["falls"] == 0
    other = GrfEstimator(dataclasses.replace(est.config, history_steps=2))
    with pytest.raises(MwError, match="reads other inputs"):
        rb.estimator_errors(policy, {"other": other}, rb.ROUGH, n_episodes=1, seconds=1.0)


def test_a_sim_policy_fine_tune_starts_from_another_folders_estimator_and_ships_only_under_its_recipe(tmp_path):
    """`PredictedRobustRecipe.estimator_from` (the from-scratch rough chain's stage 2): the initial
    policy is a sim one without an estimator, the estimator comes from the named folder, is held
    frozen, and ship_run refuses the run under a recipe that names another estimator."""
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.training.grf import (PREDICTED_FROM_SCRATCH_ROUGH_RECIPE, recipe_of, ship_run,
                                     train_robust_recipe)

    recipe = dataclasses.replace(PREDICTED_FROM_SCRATCH_ROUGH_RECIPE, total_steps=32, n_envs=2, n_steps=8,
                                 init_folder="results/checkpoints/low_level_sim_slow_gait_s3")
    assert recipe.estimator_dir().name == "low_level_predicted_slow_gait_s3"
    assert not (recipe.init_dir() / "grf_estimator.pt").exists()
    side = train_robust_recipe(recipe, tmp_path / "run", progress_bar=False, final_eval=False)
    assert side["estimator_from"].endswith("low_level_predicted_slow_gait_s3") and side["estimator_frozen"]
    assert side["rho_fixed"] == 1.0
    start, end = GrfEstimator.load(recipe.estimator_dir()), GrfEstimator.load(tmp_path / "run")
    for a, b in zip(start.net.state_dict().values(), end.net.state_dict().values()):
        assert (a == b).all()
    assert recipe_of(ship_run(tmp_path / "run", tmp_path / "shipped", recipe)) == recipe
    with pytest.raises(ValueError, match="initial estimator"):
        ship_run(tmp_path / "run", tmp_path / "x", dataclasses.replace(recipe, estimator_from=None))


def test_the_from_scratch_chain_with_its_own_estimator_is_declared_on_the_right_folders():
    """Issue 18's screen of the from-scratch chain with its own estimator: stage A is the standard
    predicted curriculum on the rough-from-scratch sim policy of seed 3, in the flat slow-gait sim
    policy's randomization (3 M steps); stage B is the from-scratch rough stage on stage A, holding
    stage A's own estimator frozen."""
    from mw_lib import REPO_ROOT
    from mw_lib.training import grf

    a, b = grf.PREDICTED_FROM_SCRATCH_OWN_RECIPE, grf.PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE
    assert isinstance(a, grf.PredictedRecipe) and a.seed == 3
    assert a.init_dir() == REPO_ROOT / "results/checkpoints/low_level_sim_rough_slow_gait_s3"
    assert a == dataclasses.replace(grf.PREDICTED_SLOW_GAIT_RECIPE, init_folder=a.init_folder, seed=3,
                                    total_steps=3_000_000, randomization_from=a.randomization_from)
    flat = grf.randomization_of(REPO_ROOT / "results/checkpoints/low_level_sim_slow_gait_s3")
    assert a.randomization() == flat and flat.slope_range_deg == (0.0, 0.0)
    assert flat.rough_height_range_m == (0.0, 0.0)
    assert flat != grf.randomization_of(a.init_dir())  # the init trained on rough ground
    assert isinstance(b, grf.PredictedRobustRecipe)
    assert b == dataclasses.replace(grf.PREDICTED_FROM_SCRATCH_ROUGH_RECIPE,
                                    init_folder="results/checkpoints/low_level_predicted_from_scratch_own_s3",
                                    estimator_from=None)
    assert b.estimator_dir() == b.init_dir() == REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_own_s3"
    assert b.freeze_estimator and b.seed == 3 and b.total_steps == 2_000_000
    assert b.randomization_from == "results/checkpoints/low_level_sim_rough"


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_the_own_estimator_chain_seeds_differ_from_seed_3_only_in_the_seed(seed):
    """Issue 18's four-seed follow-up of the from-scratch chain with its own estimator: seeds 4-6
    are fine-tune seeds of the same sim policy (low_level_sim_rough_slow_gait_s3, `init_seed` 3),
    each stage exactly seed 3's recipe but the seed; stage B starts from (and holds the estimator
    of) its own seed's stage A."""
    from mw_lib import REPO_ROOT
    from mw_lib.training import grf

    a = getattr(grf, f"PREDICTED_FROM_SCRATCH_OWN_SEED{seed}_RECIPE")
    b = getattr(grf, f"PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEED{seed}_RECIPE")
    a3, b3 = grf.PREDICTED_FROM_SCRATCH_OWN_RECIPE, grf.PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE
    assert a == dataclasses.replace(a3, seed=seed, init_seed=3) and a.total_steps == 3_000_000
    assert a.init_dir() == a3.init_dir() == REPO_ROOT / "results/checkpoints/low_level_sim_rough_slow_gait_s3"
    assert a.init_dir().is_dir() and a.randomization() == a3.randomization()
    assert a.ppo_config() == dataclasses.replace(a3.ppo_config(), seed=seed)
    stage_a = f"results/checkpoints/low_level_predicted_from_scratch_own_s{seed}"
    assert b == dataclasses.replace(b3, seed=seed, init_folder=stage_a)
    assert b.init_dir() == b.estimator_dir() == REPO_ROOT / stage_a
    assert b.ppo_config() == dataclasses.replace(b3.ppo_config(), seed=seed)
    # A recipe's sidecar round-trips, and one written before init_seed existed reads as None.
    assert grf.recipe_of({"recipe": grf.config_to_dict(a)}) == a
    old = {k: v for k, v in grf.config_to_dict(a3).items() if k != "init_seed"}
    assert grf.recipe_of({"recipe": old}) == a3 and a3.init_seed is None
