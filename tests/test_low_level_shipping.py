"""Shipping a low-level run: the chosen checkpoint (or the final policy) with a sidecar that
records the selection that chose it."""

import json

import pandas as pd
import pytest

from mw_lib.training import low_level as ll


@pytest.fixture
def run_dir(tmp_path):
    run = tmp_path / "run"
    (run / "tensorboard").mkdir(parents=True)
    (run / "checkpoints" / "step_000000200").mkdir(parents=True)
    for folder in (run, run / "checkpoints" / "step_000000200"):
        (folder / "policy.zip").write_bytes(b"zip of " + folder.name.encode())
        (folder / "vecnormalize.pkl").write_bytes(b"norm")
    pd.DataFrame({"time/total_timesteps": [100, 200, 300, 400],
                  "time/time_elapsed": [10.0, 20.0, 30.0, 40.0]}).to_csv(
        run / "tensorboard" / "progress.csv", index=False)
    (run / "policy.json").write_text(json.dumps({
        "seed": 2, "env_steps": 400, "wall_time_s": 40.0, "command": "python -m mw_lib train-low --seed 2",
        "final_metrics": {"x": 1}, "training_evaluations": [{"env_steps": 200}, {"env_steps": 400}]}))
    return run


def selection(run, first):
    rows = [{"folder": str(run), "env_steps": 400, "score": 0.5},
            {"folder": str(run / "checkpoints" / "step_000000200"), "env_steps": 200, "score": 0.9}]
    rows = rows if first == "final" else rows[::-1]
    return [{**r, "max_abs_deviation_hz": r["score"], "falls": 0, "speed_error_sum_mps": 0.0} for r in rows]


def test_a_periodic_checkpoint_ships_with_its_steps_wall_time_and_selection(run_dir, tmp_path):
    sel = selection(run_dir, "checkpoint")
    dest = ll.ship_checkpoint(run_dir, run_dir / "checkpoints" / "step_000000200", tmp_path / "out", sel)
    side = json.loads((dest / "policy.json").read_text())
    assert side["env_steps"] == 200 and side["wall_time_s"] == 20.0 and side["env_steps_per_s"] == 10.0
    assert side["selected_checkpoint"] == "step_000000200"
    assert [c["score"] for c in side["selection"]["candidates"]] == [0.9, 0.5]
    assert side["training_evaluations"] == [{"env_steps": 200}]
    assert (dest / "policy.zip").read_bytes() == b"zip of step_000000200"
    assert len(pd.read_csv(dest / "progress.csv")) == 2


def test_the_final_policy_ships_whole_and_still_records_its_selection(run_dir, tmp_path):
    sel = selection(run_dir, "final")
    dest = ll.ship_checkpoint(run_dir, run_dir, tmp_path / "out", sel)
    side = json.loads((dest / "policy.json").read_text())
    assert side["selected_checkpoint"] == ll.FINAL_POLICY
    assert side["env_steps"] == 400 and side["wall_time_s"] == 40.0
    assert [c["folder"] for c in side["selection"]["candidates"]] == [str(run_dir), sel[1]["folder"]]
    assert side["selection"]["validation_freqs_hz"] == list(ll.VALIDATION_FREQS_HZ)
    assert side["command"].endswith("# then ship the final policy")
    assert (dest / "policy.zip").read_bytes() == b"zip of run"


def test_the_sidecar_records_the_frequencies_that_chose_the_checkpoint(run_dir, tmp_path):
    sel = selection(run_dir, "checkpoint")
    freqs = ll.VALIDATION_FREQS_SLOW_BAND_HZ
    dest = ll.ship_checkpoint(run_dir, run_dir / "checkpoints" / "step_000000200", tmp_path / "out",
                              sel, validation_freqs_hz=freqs)
    side = json.loads((dest / "policy.json").read_text())
    assert side["selection"]["validation_freqs_hz"] == [1.25, 1.4, 1.6, 1.75, 2.25, 2.75, 3.25, 3.75]
    # No test frequency (1.5, 2.0, ..., 4.0 Hz) is a validation frequency.
    from mw_lib.paper import TEST_FREQS_HZ

    assert not set(freqs) & set(TEST_FREQS_HZ) and set(ll.VALIDATION_FREQS_HZ) < set(freqs)


def test_a_recipe_changes_the_task_in_its_frequency_draws_and_stroke_limit_alone():
    assert ll.LowLevelRecipe().task_config() == ll.TaskConfig()
    task = ll.LowLevelRecipe(freq_sampling="log", prior_max_stroke_m=0.32).task_config()
    assert (task.freq_sampling, task.prior_max_stroke_m) == ("log", 0.32)
    assert ll.dataclasses.replace(task, freq_sampling="uniform", prior_max_stroke_m=0.24) == ll.TaskConfig()


def test_the_plain_slow_gait_recipe_differs_from_the_prior_one_in_the_action_space_alone():
    plain, prior = ll.PLAIN_SLOW_GAIT_RECIPE, ll.SLOW_GAIT_RECIPE
    task = plain.task_config()
    assert (task.trajectory_prior, task.action_scale) == (False, (0.2, 0.5, 0.5))
    assert ll.dataclasses.replace(task, trajectory_prior=True, action_scale=(0.15, 0.4, 0.4),
                                  prior_max_stroke_m=0.32) == prior.task_config()
    same = ("total_steps", "seed", "n_envs", "n_steps", "freq_sampling", "validation_freqs_hz")
    assert all(getattr(plain, f) == getattr(prior, f) for f in same)


def test_recipe_records_round_trip_and_old_records_mean_the_defaults():
    rec = ll.config_to_dict(ll.PLAIN_SLOW_GAIT_RECIPE)
    assert ll.recipe_from_dict(rec) == ll.PLAIN_SLOW_GAIT_RECIPE
    old = {k: v for k, v in ll.config_to_dict(ll.SLOW_GAIT_RECIPE).items()
           if k not in ("trajectory_prior", "action_scale")}
    assert ll.recipe_from_dict(old) == ll.SLOW_GAIT_RECIPE
    with pytest.raises(ValueError, match="unknown fields"):
        ll.recipe_from_dict({**rec, "bogus": 1})


def test_shipping_a_run_of_another_recipe_is_refused(run_dir, tmp_path):
    side = json.loads((run_dir / "policy.json").read_text())
    side.update({"ppo_config": {"seed": 2, "total_steps": 400, "n_envs": 2, "n_steps": 100},
                 "task_config": ll.config_to_dict(ll.TaskConfig())})
    (run_dir / "policy.json").write_text(json.dumps(side))
    recipe = ll.LowLevelRecipe(total_steps=400, seed=2, n_envs=2, n_steps=100, freq_sampling="log")
    with pytest.raises(ValueError, match="task differs"):
        ll.ship_run(run_dir, tmp_path / "out", recipe)
    with pytest.raises(ValueError, match=r"\(2, 400, 2, 100\)"):
        ll.ship_run(run_dir, tmp_path / "out", ll.LowLevelRecipe(total_steps=800, seed=2, n_envs=2, n_steps=100))
    assert not (tmp_path / "out").exists()


def test_the_rough_slow_gait_recipe_trains_in_the_rough_randomization_from_the_first_step():
    """`LowLevelRecipe.randomization_from` replaces the task's randomization by that folder's (the
    rough sim fine-tune's slopes, bumps and wide ranges) and nothing else."""
    from mw_lib.training.grf import randomization_of

    rough, base = ll.ROUGH_SLOW_GAIT_RECIPE, ll.SLOW_GAIT_RECIPE
    task = rough.task_config()
    dr = randomization_of(ll.REPO_ROOT / "results/checkpoints/low_level_sim_rough")
    assert task.randomization == dr and dr.rough_height_range_m == (0.0, 0.05) and dr.slope_range_deg == (0.0, 8.0)
    assert ll.dataclasses.replace(task, randomization=ll.TaskConfig().randomization) == base.task_config()
    assert ll.dataclasses.replace(rough, seed=base.seed, randomization_from=None) == base
    assert ll.recipe_from_dict(ll.config_to_dict(rough)) == rough
