"""The experiment loops of notebooks 05 and 08 as mw_lib functions returning data frames
(mw_lib.evaluation.grf_sources, frequency_tracking_by_source, settling_by_source,
mw_lib.realtime.experiments), each on a tiny configuration: columns, row counts and order, values
in physically sensible ranges, and hand-checkable cases."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from mw_lib.evaluation import frequency_tracking as ft
from mw_lib.evaluation import grf_sources
from mw_lib.evaluation import settling as gs
from mw_lib.go1 import constants as c
from mw_lib.policies.registry import low_level_dir
from mw_lib.realtime import experiments as rt

LOW_LEVEL = low_level_dir("sim") / "policy.zip"
needs_low_level = pytest.mark.skipif(
    not LOW_LEVEL.exists(), reason=f"no shipped low-level policy ({LOW_LEVEL} missing; notebook 03)")


@pytest.fixture(scope="module")
def sim_policy():
    if not LOW_LEVEL.exists():
        pytest.skip(f"no shipped low-level policy ({LOW_LEVEL} missing)")
    from mw_lib.policies.registry import load_low_level

    return load_low_level("sim")


class ZeroPolicy:
    """Stands on the trajectory prior (actions 0), with the task config a policy carries."""

    def __init__(self):
        from mw_lib.tasks.phase_tracking import TaskConfig

        self.task_config = TaskConfig()

    def __call__(self, obs):
        return np.zeros((len(obs), c.N_JOINTS))


class FixedEstimator:
    """Predicts the same G for every foot and reading."""

    history_steps = 2

    def __init__(self, g):
        self.g = float(g)

    def __call__(self, inputs):
        return np.full((len(inputs), c.N_LEGS), self.g)


# --- notebook 05: the G sources ------------------------------------------------------------------

def test_policy_table_reads_the_sidecars():
    cfg = SimpleNamespace(grf_source="predicted")
    policies = {
        "sim": SimpleNamespace(task_config=SimpleNamespace(grf_source="sim"),
                               sidecar={"env_steps": 1000, "wall_time_s": 120.0, "env_steps_per_s": 50.0,
                                        "git_commit": "abc"}),
        "predicted": SimpleNamespace(task_config=cfg, sidecar={"fine_tuned_from": {"folder": "x/sim"}}),
    }
    table = grf_sources.policy_table(policies)
    assert list(table.columns) == list(grf_sources.POLICY_COLUMNS)
    assert list(table["policy"]) == ["sim", "predicted"]
    assert table.loc[0, "wall_time_min"] == 2.0 and table.loc[0, "fine_tuned_from"] == "-"
    assert np.isnan(table.loc[1, "wall_time_min"]) and table.loc[1, "fine_tuned_from"] == "x/sim"
    assert table.loc[1, "grf_source"] == "predicted"


def test_estimator_mse_of_a_hand_made_data_set():
    # Two samples, one foot in contact in each; G_sim 0.5 on the loaded foot, 0 elsewhere.
    x = np.zeros((2, 2 * 28))
    x[0, grf_sources.CONTACT_COLUMNS] = [1, 0, 0, 0]
    x[1, grf_sources.CONTACT_COLUMNS] = [0, 1, 0, 0]
    y = np.zeros((2, 4))
    y[0, 0] = y[1, 1] = 0.5
    row = grf_sources.estimator_mse(FixedEstimator(0.5), {"inputs": x, "targets": y}, "hand")
    assert list(row) == list(grf_sources.MSE_COLUMNS)
    assert row["rollouts_of"] == "hand" and row["samples"] == 2
    # contact x c with c = 0.5 is exact; the constant 0.25 is off by 0.25 everywhere.
    assert row["mse_contact_x_c"] == 0.0
    assert row["mse_constant_0.25"] == pytest.approx(0.0625)
    # 0.5 everywhere: off by 0.5 on the 6 unloaded of 8 entries.
    assert row["mse_estimator"] == pytest.approx(6 * 0.25 / 8)
    assert row["r2_estimator"] == pytest.approx(1 - row["mse_estimator"] / np.var(y))
    assert row["mse_RF"] == pytest.approx(0.125) and row["mse_RH"] == pytest.approx(0.25)


def test_heldout_mse_collects_one_rollout_per_policy_in_order():
    policies = {"predicted": ZeroPolicy(), "sim": ZeroPolicy()}  # both fed G_sim
    n_envs, seconds = 2, 0.3
    table = grf_sources.heldout_mse(policies, FixedEstimator(0.25), n_envs, seconds, seed=1000,
                                    progress=False)
    assert list(table.columns) == list(grf_sources.MSE_COLUMNS)
    assert list(table["rollouts_of"]) == [label for _, label in grf_sources.HELDOUT_ROLLOUTS]
    assert (table["samples"] == n_envs * round(seconds / c.CONTROL_TIMESTEP)).all()
    # An estimator that predicts 0.25 is the constant baseline; the same policy and seed, the
    # same rollout.
    np.testing.assert_allclose(table["mse_estimator"], table["mse_constant_0.25"])
    assert table["mse_estimator"].iloc[0] == table["mse_estimator"].iloc[1]
    assert ((table["mse_estimator"] >= 0) & (table["mse_estimator"] <= 1)).all()
    assert (table["mse_contact_x_c"] <= table["mse_estimator"] + 0.1).all()


@needs_low_level
def test_frequency_tracking_by_source_on_one_frequency(sim_policy):
    table, traces = ft.frequency_tracking_by_source({"sim": sim_policy}, [2.0], seconds=5.0,
                                                    warmup_s=2.0, progress=False)
    assert list(table.columns) == ["grf_source", *ft.SOURCE_TABLE_COLUMNS]
    assert len(table) == 1 and set(traces) == {"sim"}
    row = table.iloc[0]
    assert row["grf_source"] == "sim" and row["freq_hz_cmd"] == 2.0 and not row["fell"]
    assert abs(row["deviation_mean_hz"]) < 0.2 and row["n_cycles"] >= 4
    assert 0.3 < row["speed_mps"] < 1.3
    assert 0.15 < row["base_height_mean_m"] < 0.45
    assert traces["sim"]["grf"].shape == (1, round(5.0 / c.PHYSICS_TIMESTEP), 4)


def test_oscillator_frequency_of_a_hand_made_phase_trace():
    dt = 0.002
    t = np.arange(0, 4.0, dt)
    # 2 Hz, wrapped to [0, 2 pi) as the task records it: the unwrapped advance is what counts.
    assert ft.oscillator_frequency(np.mod(2 * np.pi * 2.0 * t, 2 * np.pi), dt) == pytest.approx(2.0)
    # A phase that dwells (half speed over half of each cycle) runs slower than its omega.
    slow = np.mod(2 * np.pi * 3.0 * t - 0.3 * np.sin(2 * np.pi * 3.0 * t) - 2 * np.pi * 0.1 * t, 2 * np.pi)
    assert ft.oscillator_frequency(slow, dt) == pytest.approx(2.9, abs=2e-3)
    assert np.isnan(ft.oscillator_frequency([1.0], dt))


def test_source_tracking_metrics_by_hand():
    table = pd.DataFrame({"grf_source": ["sim", "sim", "constant"], "deviation_mean_hz": [0.01, -0.03, 0.2],
                          "deviation_var": [0.001, 0.002, 0.05], "fell": [False, True, False]})
    m = ft.source_tracking_metrics(table)
    assert list(m) == ["sim_max_abs_deviation_hz", "sim_max_deviation_var", "sim_falls",
                       "constant_max_abs_deviation_hz", "constant_max_deviation_var", "constant_falls"]
    assert m["sim_max_abs_deviation_hz"] == 0.03 and m["sim_max_deviation_var"] == 0.002
    assert m["sim_falls"] == 1 and m["constant_falls"] == 0 and isinstance(m["sim_falls"], int)


@needs_low_level
def test_settling_by_source_runs_every_initial_mode(sim_policy):
    seconds = 2.5
    table, results = gs.settling_by_source({"sim": sim_policy}, [2.0], n_seeds=1, stand_s=0.3,
                                           seconds=seconds, progress=False)
    assert list(table.columns) == list(gs.SUMMARY_COLUMNS)
    assert list(zip(table["grf_source"], table["initial"])) == [("sim", "M"), ("sim", "stand")]
    assert (table["runs"] == 1).all() and (table["freq_hz"] == 2.0).all()
    assert table["settled_share"].isin([0.0, 1.0]).all()
    settled = table["settle_median_s"].dropna()
    assert ((settled >= 0) & (settled <= seconds - gs.TROT_HOLD_S)).all()
    assert [r["initial"] for r in results] == ["M", "stand"]
    # The M-based phases are a trot at the command; standing leaves them near a pronk.
    assert gs.trot_error(results[0]["phi0"][0]) < 1e-6
    assert gs.trot_error(results[1]["phi0"][0]) > np.pi / 2
    m = gs.settling_metrics(results)
    assert set(m) == {f"settle_sim_{i}_{k}" for i in gs.INITIAL_MODES for k in ("median_s", "settled_share")}


def test_settling_metrics_by_hand():
    results = [{"grf_source": "sim", "initial": "M", "settle_s": np.array([0.5, np.nan, 1.5])},
               {"grf_source": "constant", "initial": "stand", "settle_s": np.array([np.nan, np.nan])}]
    m = gs.settling_metrics(results)
    assert m["settle_sim_M_median_s"] == 1.0
    assert m["settle_sim_M_settled_share"] == pytest.approx(2 / 3)
    assert np.isnan(m["settle_constant_stand_median_s"]) and m["settle_constant_stand_settled_share"] == 0.0


# --- notebook 08: the real-time controller -------------------------------------------------------

def test_timing_table_converts_to_ms_and_leaves_out_idle_components():
    def comp(median_s, count=10, budget_s=0.01):
        if median_s is None:
            return {"median_s": None, "count": 0, "budget_s": budget_s}
        return {"median_s": median_s, "p99_s": 2 * median_s, "max_s": 3 * median_s, "count": count,
                "budget_s": budget_s, "over_budget": 0, "budget_fraction_p99": 2 * median_s / budget_s}

    timing = {name: comp(0.001) for name, _ in rt.TIMING_COMPONENTS}
    timing["grf_estimator"] = comp(None)
    timing["audio"]["rate_hz"] = 100.0  # 10-ms pieces of the blocks (spread_blocks)
    table = rt.timing_table(timing)
    assert "tracker push (100 Hz)" in table.index
    labels = dict(rt.TIMING_COMPONENTS)
    assert list(table.columns) == list(rt.TIMING_COLUMNS) and table.index.name == "component"
    assert labels["grf_estimator"] not in table.index and len(table) == len(rt.TIMING_COMPONENTS) - 1
    row = table.loc[labels["tick"]]
    assert row["median_ms"] == pytest.approx(1.0) and row["p99_ms"] == pytest.approx(2.0)
    assert row["budget_ms"] == pytest.approx(10.0) and row["p99_of_budget"] == pytest.approx(0.2)


@needs_low_level
def test_latency_sweep_compensation_removes_the_lag(sim_policy):
    from mw_lib.policies.high_level import ZeroModulator

    sweep = rt.latency_sweep(ZeroModulator(), sim_policy, ("mJS4",), (0, 100), seconds=9.0,
                             warmup_s=2.0, progress=False)
    assert list(sweep.columns) == list(rt.LATENCY_COLUMNS)
    assert list(zip(sweep["latency_ms"], sweep["compensate"])) == [(0, True), (0, False), (100, True),
                                                                    (100, False)]
    # Zero latency: one run, copied.
    a, b = sweep.iloc[0], sweep.iloc[1]
    assert a.drop("compensate").equals(b.drop("compensate"))
    assert not sweep["fell"].any()
    # The phase used lags by the latency without compensation, not with it.
    err = sweep.set_index(["latency_ms", "compensate"])["music_phase_error_signed_s"]
    assert abs(err[(100, True)]) < 0.03
    assert err[(100, True)] - err[(100, False)] == pytest.approx(0.1, abs=0.02)
    assert (sweep["dt_max_s"] >= sweep["dt_mean_s"]).all() and (sweep["dt_mean_s"] >= 0).all()


@pytest.fixture(scope="module")
def track():
    from mw_lib.music import synthesize_track

    return synthesize_track(120.0, 12.0, seed=7, style="house")


def test_median_filter_tracker_rows_and_the_plotted_runs(track):
    clean, sr, beats = track
    table, runs = rt.median_filter_tracker(clean, sr, beats, 120.0, (8.0,), (0.1,), short_window_s=4.0,
                                           seconds=12.0, progress=False)
    assert list(table.columns) == list(rt.TRACKER_COLUMNS)
    assert list(zip(table["tracker"], table["window_s"].fillna(0), table["median_of"])) == [
        ("classic", 8.0, 1), ("classic", 8.0, 5), ("classic", 4.0, 1), ("classic", 4.0, 5),
        ("ours", 0, 1), ("ours", 0, 5)]
    assert (table["burst_s"] == 0.1).all() and (table["estimates"] > 0).all()
    assert (table["estimates_off_4pct"] <= table["estimates"]).all()
    assert table["phase_off_0.5rad_share"].between(0, 1).all()
    assert table["phase_error_mean_rad"].between(0, np.pi).all()
    # The default window holds the tempo through one short burst.
    classic8 = table[(table["tracker"] == "classic") & (table["window_s"] == 8.0)]
    assert (classic8["estimates_off_4pct"] == 0).all()
    assert classic8["tempo_min_bpm"].min() > 115 and classic8["tempo_max_bpm"].max() < 125
    assert set(runs) == set(rt.MEDIANS)
    for run in runs.values():
        assert set(run) == {"heard_s", "tempo_bpm", "query_now", "phase_error_rad"}
        assert run["heard_s"].shape == run["tempo_bpm"].shape
        assert run["query_now"].shape == run["phase_error_rad"].shape


@needs_low_level
def test_median_filter_robot_one_row_per_median(sim_policy, track):
    from mw_lib.policies.high_level import ZeroModulator

    clean, sr, beats = track
    table = rt.median_filter_robot(clean, sr, beats, ZeroModulator(), sim_policy, seconds=9.0,
                                   window_s=4.0, warmup_s=2.0, progress=False)
    assert list(table.columns) == list(rt.ROBOT_COLUMNS)
    assert list(table["median_of"]) == list(rt.MEDIANS) and not table["fell"].any()
    assert (table["dt_max_s"] >= table["dt_mean_s"]).all() and (table["dt_max_s"] < 0.5).all()
    assert table["beat_f_measure"].between(0, 1).all()
    # A clean 120-BPM track: the tracker asks for (about) one step frequency, 2 Hz.
    assert (table["step_freq_range_hz"] < 0.2).all()
