"""Guards on the shipped low-level policy (results/checkpoints/low_level_sim/) and its command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mw_lib.errors import CheckpointError
from mw_lib.evaluation.frequency_tracking import evaluate_frequency_tracking
from mw_lib.policies.export import load_torchscript
from mw_lib.policies.registry import low_level_dir, load_low_level

TRACK_FREQUENCY_KEYS = {"freq_hz_cmd", "freq_hz_measured", "deviation_mean_hz", "deviation_var",
                        "speed_mps", "base_height_mean_m", "base_height_range_m", "fell"}


@pytest.fixture(scope="module")
def policy():
    return load_low_level("sim")


def test_sidecar_records_how_the_policy_was_made(policy):
    side = policy.sidecar
    for key in ("ppo_config", "task_config", "seed", "git_commit", "env_steps", "wall_time_s",
                "env_steps_per_s", "final_metrics", "command"):
        assert key in side, key
    assert side["wall_time_s"] <= 2 * 3600  # the 2-hour budget on this 2-core machine


def test_fast_path_run_keeps_the_rollout_size_of_the_shipped_run(policy):
    from mw_lib.policies.registry import LOW_LEVEL_FAST_PATH_DIR

    fast = json.loads((LOW_LEVEL_FAST_PATH_DIR / "policy.json").read_text())
    cfg, shipped = fast["ppo_config"], policy.sidecar["ppo_config"]
    assert (cfg["n_envs"], cfg["n_steps"]) == (128, 64)
    assert cfg["n_envs"] * cfg["n_steps"] == shipped["n_envs"] * shipped["n_steps"]
    assert {k: v for k, v in cfg.items() if k not in ("n_envs", "n_steps", "total_steps")} == \
        {k: v for k, v in shipped.items() if k not in ("n_envs", "n_steps", "total_steps")}
    assert fast["selection"]["candidates"] and not any(r["fell"] for r in fast["final_metrics"]["per_freq"])


@pytest.mark.slow
def test_shipped_policy_steps_at_2_and_3_hz(policy):
    result = evaluate_frequency_tracking(policy, [2.0, 3.0], seconds=10.0, warmup_s=3.0,
                                         with_traces=False)
    for row in result["per_freq"]:
        assert not row["fell"], row
        assert abs(row["freq_hz_measured"] - row["freq_hz_cmd"]) < 0.1, row


def test_torchscript_export_matches_the_policy(policy):
    path = low_level_dir("sim") / "policy_torchscript.pt"
    obs = np.random.default_rng(3).normal(size=(16, 53))
    np.testing.assert_allclose(load_torchscript(path)(obs), policy(obs), atol=1e-5)


def test_track_frequency_prints_every_key():
    out = subprocess.run([sys.executable, "-m", "mw_lib", "track-frequency", "--freq-hz", "2.5",
                          "--seconds", "5", "--json"], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert TRACK_FREQUENCY_KEYS <= set(result)
    assert result["freq_hz_cmd"] == 2.5


def test_track_frequency_rejects_bad_input_with_a_message():
    out = subprocess.run([sys.executable, "-m", "mw_lib", "track-frequency", "--freq-hz", "6",
                          "--json"], capture_output=True, text=True)
    assert out.returncode == 3 and "outside the trained range" in out.stderr
    assert out.stdout == ""


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(CheckpointError, match="no low-level policy"):
        load_low_level("sim", folder=tmp_path)


@pytest.fixture(scope="module")
def predicted_policy():
    return load_low_level("predicted")


@pytest.mark.slow
def test_shipped_predicted_policy_steps_at_3_hz_on_predicted_g_alone(predicted_policy):
    """The deployment setting (rho = 1: the oscillators read the GRF estimator only); a smoke guard
    like the sim policy's above."""
    assert predicted_policy.task_config.grf_source == "predicted"
    row = evaluate_frequency_tracking(predicted_policy, [3.0], seconds=10.0, warmup_s=3.0,
                                      with_traces=False)["per_freq"][0]
    assert not row["fell"], row
    assert abs(row["deviation_mean_hz"]) < 0.1, row  # a smoke guard (10 s); the 0.05-Hz bound is notebook 05's


@pytest.mark.slow
def test_shipped_predicted_policy_tracks_1_5_hz(predicted_policy):
    """The slow gait on predicted G (the earlier fine-tune stepped at about 2.1 Hz here; the
    predicted recipe's seed 3, shipped since, does not); a smoke guard, 10 s."""
    row = evaluate_frequency_tracking(predicted_policy, [1.5], seconds=10.0, warmup_s=3.0,
                                      with_traces=False)["per_freq"][0]
    assert not row["fell"], row
    assert abs(row["deviation_mean_hz"]) < 0.1, row


def test_rough_ground_policy_trained_on_bumps_and_chosen_on_validation():
    """low_level_sim_rough: the robust policy fine-tuned with rough ground (training draws), its
    selection made on the validation seed with the rough set among the scored ones."""
    from mw_lib import RESULTS_DIR
    from mw_lib.evaluation.robustness import ROUGH_MAX_M

    side = json.loads((RESULTS_DIR / "checkpoints" / "low_level_sim_rough" / "policy.json").read_text())
    rand = side["task_config"]["randomization"]
    assert rand["enabled"] and rand["rough_height_range_m"][1] >= ROUGH_MAX_M
    assert rand["slope_range_deg"] == [0.0, 8.0] and rand["gravity_reading"] == "mixed"
    assert side["init_from"] == "results/checkpoints/low_level_sim_robust"
    sel = side["shipped_selection"]
    assert "validation" in sel["data"] and sel["table"].endswith("low_level_selection_sim_rough.md")
    chosen = [r for r in sel["candidates"] if r["candidate"] == sel["chosen"]]
    assert len(chosen) == 1 and "rough_falls" in chosen[0]
    # The rule picked the fewest falls over every scored set.
    assert chosen[0]["falls_total"] == min(r["falls_total"] for r in sel["candidates"])


@pytest.mark.parametrize("seed", [2, 3])
def test_seed_spread_runs_repeat_the_fast_path_recipe_but_the_seed(seed):
    """low_level_sim_128x64_s{2,3}: the 128 x 64 recipe of low_level_sim_128x64 with another seed
    (the same PPO and task configs; randomization fields added since default to off), trained
    from a clean commit, the checkpoint chosen on the validation frequencies and recorded."""
    from mw_lib.policies.registry import LOW_LEVEL_FAST_PATH_DIR
    from mw_lib.training.low_level import VALIDATION_FREQS_HZ

    ref = json.loads((LOW_LEVEL_FAST_PATH_DIR / "policy.json").read_text())
    side = json.loads((LOW_LEVEL_FAST_PATH_DIR.with_name(f"{LOW_LEVEL_FAST_PATH_DIR.name}_s{seed}")
                       / "policy.json").read_text())
    assert side["seed"] == side["ppo_config"]["seed"] == seed
    assert {**ref["ppo_config"], "seed": seed} == side["ppo_config"]
    off = {"rough_height_range_m": [0.0, 0.0], "gravity_reading": "true", "slope_range_deg": [0.0, 0.0]}
    ref_task = {**ref["task_config"], "randomization": {**off, **ref["task_config"]["randomization"]}}
    assert ref_task == side["task_config"]
    assert len(side["git_commit"]) == 40 and side["recipe"]["seed"] == seed
    cands = side["selection"]["candidates"]
    assert side["selection"]["validation_freqs_hz"] == list(VALIDATION_FREQS_HZ)
    assert cands[0]["score"] == min(c["score"] for c in cands) and len(cands) == 5
    assert len(side["final_metrics"]["per_freq"]) == 6


@pytest.mark.parametrize("seed", [2, 3])
def test_plain_seed_runs_repeat_the_ablation_recipe_but_the_seed(seed):
    """low_level_plain_s{2,3}: the plain ablation's recipe with another seed (threads aside, which
    change where the arithmetic runs, not what is computed), its final policy shipped as seed 1's."""
    from mw_lib.policies.registry import LOW_LEVEL_PLAIN_DIR

    ref = json.loads((LOW_LEVEL_PLAIN_DIR / "policy.json").read_text())
    side = json.loads((LOW_LEVEL_PLAIN_DIR.with_name(f"{LOW_LEVEL_PLAIN_DIR.name}_s{seed}")
                       / "policy.json").read_text())
    threads = ("seed", "n_threads", "torch_threads")
    assert side["seed"] == side["ppo_config"]["seed"] == seed
    assert {k: v for k, v in side["ppo_config"].items() if k not in threads} == \
        {k: v for k, v in ref["ppo_config"].items() if k not in threads}
    ref_task = {**ref["task_config"], "randomization": {"rough_height_range_m": [0.0, 0.0],
                                                         **ref["task_config"]["randomization"]}}
    assert ref_task == side["task_config"] and not side["task_config"]["trajectory_prior"]
    assert side["env_steps"] == ref["env_steps"] and len(side["git_commit"]) == 40
    assert "final policy" in side["shipped_selection"] and len(side["final_metrics"]["per_freq"]) == 6


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_slow_gait_seeds_are_the_recipe_with_their_seed_chosen_at_the_slow_band(seed):
    """low_level_sim_slow_gait[_sS]: runs of low_level.SLOW_GAIT_RECIPE (log-uniform f draws, a
    0.32-m prior stroke, 128 x 64, 8 M steps) from clean commits, each checkpoint scored at the
    slow-band validation frequencies and the best shipped, its test metrics measured once after."""
    import dataclasses

    from mw_lib.policies.low_level import task_config_from_dict
    from mw_lib.policies.registry import LOW_LEVEL_SLOW_GAIT_DIR
    from mw_lib.training import low_level as ll

    folder = seed_spread_folder(LOW_LEVEL_SLOW_GAIT_DIR, seed)
    side = json.loads((folder / "policy.json").read_text())
    recipe = dataclasses.replace(ll.SLOW_GAIT_RECIPE, seed=seed)
    assert ll.recipe_from_dict(side["recipe"]) == recipe
    assert task_config_from_dict(side["task_config"]) == recipe.task_config()
    ppo = side["ppo_config"]
    assert (ppo["seed"], ppo["total_steps"], ppo["n_envs"], ppo["n_steps"]) == (seed, 8_000_000, 128, 64)
    assert len(side["git_commit"]) == 40
    sel = side["selection"]
    assert sel["validation_freqs_hz"] == list(ll.VALIDATION_FREQS_SLOW_BAND_HZ)
    from mw_lib.paper import TEST_FREQS_HZ

    assert not set(sel["validation_freqs_hz"]) & set(TEST_FREQS_HZ)
    cands = sel["candidates"]
    assert cands[0]["score"] == min(c["score"] for c in cands) and len(cands) == 5
    chosen = side["selected_checkpoint"]
    assert chosen == ll.FINAL_POLICY or cands[0]["env_steps"] == side["env_steps"]
    assert len(side["final_metrics"]["per_freq"]) == 6


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_plain_slow_gait_seeds_are_the_plain_recipe_at_the_prior_recipes_budget(seed):
    """low_level_plain_slow_gait[_sS]: low_level.PLAIN_SLOW_GAIT_RECIPE with seed S (no gait
    prior, the plain variant's action scale; otherwise the slow-gait recipe's budget, draws and
    selection), from a clean commit, chosen at the slow-band validation frequencies."""
    import dataclasses

    from mw_lib.evaluation.seed_spread import seed_folders
    from mw_lib.policies.low_level import task_config_from_dict
    from mw_lib.policies.registry import LOW_LEVEL_PLAIN_SLOW_GAIT_DIR
    from mw_lib.training import low_level as ll

    if seed != 2 and seed not in seed_folders(LOW_LEVEL_PLAIN_SLOW_GAIT_DIR, seeds=(seed,)):
        pytest.skip(f"seed {seed} of the plain slow-gait recipe is not shipped")
    side = json.loads((seed_spread_folder(LOW_LEVEL_PLAIN_SLOW_GAIT_DIR, seed) / "policy.json").read_text())
    recipe = dataclasses.replace(ll.PLAIN_SLOW_GAIT_RECIPE, seed=seed)
    assert ll.recipe_from_dict(side["recipe"]) == recipe
    task = task_config_from_dict(side["task_config"])
    assert task == recipe.task_config() and not task.trajectory_prior
    ppo = side["ppo_config"]
    assert (ppo["seed"], ppo["total_steps"], ppo["n_envs"], ppo["n_steps"]) == (seed, 8_000_000, 128, 64)
    assert side["selection"]["validation_freqs_hz"] == list(ll.VALIDATION_FREQS_SLOW_BAND_HZ)
    best = min(side["selection"]["candidates"], key=lambda c: c["score"])
    assert side["selection"]["candidates"][0] == best  # the best validation score was shipped
    assert len(side["git_commit"]) == 40 and len(side["final_metrics"]["per_freq"]) == 6


def seed_spread_folder(base, seed):
    from mw_lib.evaluation.seed_spread import seed_folders

    folders = seed_folders(base, seeds=(seed,))
    assert seed in folders, f"seed {seed} of {base.name} is not shipped"
    return folders[seed]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_predicted_slow_gait_seeds_are_the_recipe_fine_tuned_from_the_same_sim_seed(seed):
    """low_level_predicted_slow_gait[_sS]: PREDICTED_SLOW_GAIT_RECIPE with seed S, the estimator
    curriculum run from the slow-gait sim policy of seed S, rho reaching 1, the estimator shipped."""
    import dataclasses

    from mw_lib.evaluation.seed_spread import seed_folders
    from mw_lib.policies.registry import LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR
    from mw_lib.training.grf import PREDICTED_SLOW_GAIT_RECIPE, PredictedRecipe
    from mw_lib.training.low_level import config_to_dict

    folder = seed_folders(LOW_LEVEL_PREDICTED_SLOW_GAIT_DIR)[seed]
    side = json.loads((folder / "policy.json").read_text())
    recipe = PredictedRecipe(**side["recipe"])
    assert recipe == dataclasses.replace(PREDICTED_SLOW_GAIT_RECIPE, seed=seed)
    machine = {k: side["ppo_config"][k] for k in ("n_threads", "torch_threads", "progress_bar")}
    assert side["ppo_config"] == config_to_dict(recipe.ppo_config(**machine))
    assert side["seed"] == seed and side["env_steps"] >= recipe.total_steps
    init = recipe.init_dir()
    assert Path(side["fine_tuned_from"]["folder"]).name == init.name
    init_side = json.loads((init / "policy.json").read_text())
    assert side["task_config"] == {**init_side["task_config"], "grf_source": "predicted"}
    assert side["rho_iterations"] == recipe.rho_iterations
    assert side["curriculum"][-1]["rho"] == 1.0  # the last iterations train on G_pred alone
    assert (folder / "grf_estimator.pt").exists() and side["git_commit"] and "dirty" not in side["git_commit"]


def test_the_from_scratch_rough_chain_is_its_two_recipes_from_clean_commits():
    """Issue 18's one-seed screen: low_level_sim_rough_slow_gait_s3 is low_level.ROUGH_SLOW_GAIT_RECIPE
    (the slow-gait recipe in the rough randomization from step 0; a checkpoint chosen at the
    slow-band validation frequencies), and low_level_predicted_from_scratch_rough_s3 is
    grf.PREDICTED_FROM_SCRATCH_ROUGH_RECIPE on it (rho = 1, the shipped policy's estimator held)."""
    from mw_lib import REPO_ROOT
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.policies.low_level import task_config_from_dict
    from mw_lib.training import grf
    from mw_lib.training import low_level as ll

    sim = REPO_ROOT / "results/checkpoints/low_level_sim_rough_slow_gait_s3"
    side = json.loads((sim / "policy.json").read_text())
    assert ll.recipe_from_dict(side["recipe"]) == ll.ROUGH_SLOW_GAIT_RECIPE
    task = task_config_from_dict(side["task_config"])
    assert task == ll.ROUGH_SLOW_GAIT_RECIPE.task_config() and task.randomization.rough_height_range_m == (0.0, 0.05)
    assert side["selection"]["validation_freqs_hz"] == list(ll.VALIDATION_FREQS_SLOW_BAND_HZ)
    assert len(side["git_commit"]) == 40 and side["init_from"] is None
    pred = REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_rough_s3"
    pside = json.loads((pred / "policy.json").read_text())
    assert grf.recipe_of(pside) == grf.PREDICTED_FROM_SCRATCH_ROUGH_RECIPE
    assert Path(pside["fine_tuned_from"]["folder"]).name == sim.name
    assert pside["estimator_frozen"] and pside["rho_fixed"] == 1.0
    assert pside["task_config"]["randomization"] == side["task_config"]["randomization"]
    held, start = GrfEstimator.load(pred), GrfEstimator.load(grf.PREDICTED_FROM_SCRATCH_ROUGH_RECIPE.estimator_dir())
    for a, b in zip(held.net.state_dict().values(), start.net.state_dict().values()):
        assert (a == b).all()


def test_the_from_scratch_chain_with_its_own_estimator_is_its_two_recipes_from_clean_commits():
    """Issue 18's second one-seed screen of the from-scratch chain: low_level_predicted_from_scratch_own_s3
    is grf.PREDICTED_FROM_SCRATCH_OWN_RECIPE (the curriculum on low_level_sim_rough_slow_gait_s3 in
    the flat slow-gait randomization) and low_level_predicted_from_scratch_own_rough_s3 is
    grf.PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE on it (rho = 1, stage A's own estimator held)."""
    from mw_lib import REPO_ROOT
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.training import grf

    own = REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_own_s3"
    side = json.loads((own / "policy.json").read_text())
    assert grf.recipe_of(side) == grf.PREDICTED_FROM_SCRATCH_OWN_RECIPE
    assert Path(side["fine_tuned_from"]["folder"]).name == "low_level_sim_rough_slow_gait_s3"
    init = json.loads((REPO_ROOT / "results/checkpoints/low_level_sim_rough_slow_gait_s3/policy.json").read_text())
    flat = json.loads((REPO_ROOT / "results/checkpoints/low_level_sim_slow_gait_s3/policy.json").read_text())
    assert side["task_config"] == {**init["task_config"], "grf_source": "predicted",
                                   "randomization": flat["task_config"]["randomization"]}
    assert side["rho_iterations"] == 250 and side["curriculum"][-1]["rho"] == 1.0
    assert len(side["git_commit"]) == 40
    rough = REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_own_rough_s3"
    rside = json.loads((rough / "policy.json").read_text())
    assert grf.recipe_of(rside) == grf.PREDICTED_FROM_SCRATCH_OWN_ROUGH_RECIPE
    assert Path(rside["fine_tuned_from"]["folder"]).name == own.name
    assert Path(rside["estimator_from"]).name == own.name
    assert rside["estimator_frozen"] and rside["rho_fixed"] == 1.0 and len(rside["git_commit"]) == 40
    sim_rough = json.loads((REPO_ROOT / "results/checkpoints/low_level_sim_rough/policy.json").read_text())
    assert rside["task_config"]["randomization"] == sim_rough["task_config"]["randomization"]
    held, start = GrfEstimator.load(rough), GrfEstimator.load(own)
    for a, b in zip(held.net.state_dict().values(), start.net.state_dict().values()):
        assert (a == b).all()


@pytest.mark.parametrize("seed", [4])
def test_the_own_estimator_chain_seeds_are_their_recipes_from_the_declaring_commit(seed):
    """Issue 18's four-seed follow-up of the from-scratch chain with its own estimator (seeds 5
    and 6 were not trained: the declared early stop closed it after seed 4's 26 falls):
    low_level_predicted_from_scratch_own_sS is grf.PREDICTED_FROM_SCRATCH_OWN_SEEDS_RECIPE (fine-tune
    seed S from low_level_sim_rough_slow_gait_s3, in the flat slow-gait randomization) and
    low_level_predicted_from_scratch_own_rough_sS is grf.PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEEDS_RECIPE
    on it (rho = 1, its own stage-A estimator held), both trained in a clean worktree at 781dd47."""
    from mw_lib import REPO_ROOT
    from mw_lib.policies.grf_estimator import GrfEstimator
    from mw_lib.training import grf

    own = REPO_ROOT / f"results/checkpoints/low_level_predicted_from_scratch_own_s{seed}"
    side = json.loads((own / "policy.json").read_text())
    assert grf.recipe_of(side) == getattr(grf, f"PREDICTED_FROM_SCRATCH_OWN_SEED{seed}_RECIPE")
    assert side["seed"] == seed and side["env_steps"] >= 3_000_000
    assert Path(side["fine_tuned_from"]["folder"]).name == "low_level_sim_rough_slow_gait_s3"
    seed3 = json.loads((REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_own_s3/policy.json").read_text())
    assert side["task_config"] == seed3["task_config"]
    assert side["rho_iterations"] == 250 and side["curriculum"][-1]["rho"] == 1.0
    assert side["git_commit"].startswith("781dd47") and len(side["git_commit"]) == 40
    rough = REPO_ROOT / f"results/checkpoints/low_level_predicted_from_scratch_own_rough_s{seed}"
    rside = json.loads((rough / "policy.json").read_text())
    assert grf.recipe_of(rside) == getattr(grf, f"PREDICTED_FROM_SCRATCH_OWN_ROUGH_SEED{seed}_RECIPE")
    assert rside["seed"] == seed and rside["env_steps"] >= 2_000_000
    assert Path(rside["fine_tuned_from"]["folder"]).name == own.name == Path(rside["estimator_from"]).name
    assert rside["estimator_frozen"] and rside["rho_fixed"] == 1.0
    assert rside["git_commit"].startswith("781dd47") and len(rside["git_commit"]) == 40
    rseed3 = json.loads((REPO_ROOT / "results/checkpoints/low_level_predicted_from_scratch_own_rough_s3/policy.json").read_text())
    assert rside["task_config"] == rseed3["task_config"]
    held, start = GrfEstimator.load(rough), GrfEstimator.load(own)
    for a, b in zip(held.net.state_dict().values(), start.net.state_dict().values()):
        assert (a == b).all()
