"""Rough ground: the heightfield's draw, its geometry in the world, and the task's use of it."""

import dataclasses

import mujoco
import numpy as np
import pandas as pd
import pytest

from mw_lib.evaluation import robustness as rb
from mw_lib.go1 import constants as c
from mw_lib.go1 import terrain
from mw_lib.go1.model import build_model
from mw_lib.tasks.phase_tracking import BatchedPhaseTracking, DomainRandomization, TaskConfig


def test_draw_heights_range_flat_start_and_bilinear_bumps():
    h = terrain.draw_heights(np.random.default_rng(0), 0.04)
    assert h.shape == terrain.grid_shape()
    assert h.min() >= 0.0 and h.max() <= 0.04 and h.max() > 0.03
    x, y = terrain.grid_xy()
    dist = np.hypot(x[None, :], y[:, None])
    assert np.all(h[dist <= c.TERRAIN_FLAT_RADIUS_M] == 0.0)
    # Bilinear between bump points 0.2 m (4 cells) apart: along a row, away from the start,
    # every second difference vanishes except at the bump points.
    row = h[0]
    second = np.abs(np.diff(row, 2))
    kink = (np.arange(1, row.size - 1) % int(round(c.TERRAIN_BUMP_SPACING_M / c.TERRAIN_CELL_M))) == 0
    assert second[~kink].max() < 1e-12 and second[kink].max() > 1e-3
    assert np.all(terrain.draw_heights(np.random.default_rng(0), 0.0) == 0.0)
    with pytest.raises(ValueError, match="peak_to_peak_m"):
        terrain.draw_heights(np.random.default_rng(0), 0.5)


def test_heights_are_where_the_world_puts_them():
    """A ray cast straight down meets the ground at the drawn height of that grid point: rows run
    along y, columns along x, the start region level with the floor."""
    model = mujoco.MjModel.from_xml_string(build_model(feet_only=True, terrain=True).to_xml_string())
    data = mujoco.MjData(model)
    heights = terrain.draw_heights(np.random.default_rng(1), 0.06)
    terrain.set_heights(model, heights)
    np.testing.assert_allclose(terrain.heights_of(model), heights, atol=1e-7)
    mujoco.mj_forward(model, data)
    x, y = terrain.grid_xy()
    geomid = np.zeros(1, np.int32)
    for r, col in [(10, 300), (60, 250), (100, 77), (68, 36)]:
        dist = mujoco.mj_ray(model, data, np.array([x[col], y[r], 1.0]), np.array([0.0, 0.0, -1.0]),
                             None, 1, -1, geomid)
        assert abs((1.0 - dist) - heights[r, col]) < 1e-6, (r, col)
    assert heights[68, 36] == 0.0  # x = -0.2, y = 0.4 m: the flat start (beside the robot)


def test_rough_randomization_is_drawn_per_robot_and_read_back():
    dr = dataclasses.replace(rb.ROUGH, rough_height_range_m=(0.02, 0.04), friction_range=(0.5, 1.5))
    env = BatchedPhaseTracking(6, dataclasses.replace(TaskConfig(), randomization=dr), seed=2)
    env.reset()
    applied = pd.DataFrame(rb.applied_randomization(env))
    assert applied["rough_height_m"].between(0.0, 0.04).all()
    assert applied["rough_height_m"].std() > 1e-3
    grounds = [terrain.heights_of(m) for m in env.models]
    assert not np.allclose(grounds[0], grounds[1])
    # The robots settle on the flat start at the home height.
    assert np.all(np.abs(env.base_height() - c.HOME_TRUNK_HEIGHT) < 0.05)
    # Friction randomization reaches the heightfield as it reaches the floor.
    assert applied["friction_scale"].std() > 0.05
    geom, _ = terrain.terrain_ids(env.models[0])
    for m in env.models:
        assert m.geom_friction[geom, 0] == m.geom_friction[env.layout.floor_geom, 0]


def test_flat_floor_builds_no_heightfield_and_keeps_the_draws():
    env = BatchedPhaseTracking(3, TaskConfig(), seed=4)
    env.reset()
    assert terrain.terrain_ids(env.models[0]) is None
    assert all(row["rough_height_m"] == 0.0 for row in rb.applied_randomization(env))
    off = dataclasses.replace(TaskConfig().randomization, rough_height_range_m=(0.0, 0.0))
    env_b = BatchedPhaseTracking(3, dataclasses.replace(TaskConfig(), randomization=off), seed=4)
    env_b.reset()
    assert rb.applied_randomization(env_b) == rb.applied_randomization(env)
    np.testing.assert_array_equal(env_b.state, env.state)


def test_bad_rough_range_is_refused():
    with pytest.raises(ValueError, match="rough_height_range_m"):
        DomainRandomization(rough_height_range_m=(0.03, 0.01))
    with pytest.raises(ValueError, match="rough_height_range_m"):
        DomainRandomization(rough_height_range_m=(0.0, 0.5))


def test_height_at_reads_the_grid_and_interpolates_between_its_points():
    model = mujoco.MjModel.from_xml_string(build_model(feet_only=True, terrain=True).to_xml_string())
    heights = terrain.draw_heights(np.random.default_rng(4), 0.04)
    terrain.set_heights(model, heights)
    x, y = terrain.grid_xy()
    stored = terrain.heights_of(model)
    for r, col in [(10, 300), (60, 250), (100, 77)]:
        assert terrain.height_at(model, x[col], y[r]) == pytest.approx(stored[r, col], abs=1e-9)
        mid = terrain.height_at(model, 0.5 * (x[col] + x[col + 1]), y[r])
        assert mid == pytest.approx(0.5 * (stored[r, col] + stored[r, col + 1]), abs=1e-9)
    assert terrain.height_at(model, x[-1] + 1.0, 0.0) == 0.0  # off the grid: the floor
    flat = mujoco.MjModel.from_xml_string(build_model(feet_only=True).to_xml_string())
    assert terrain.height_at(flat, x[300], y[10]) == 0.0


def test_roll_pitch_of_known_rotations():
    from mw_lib.go1.physics import roll_pitch_deg

    half = np.radians(30.0) / 2
    roll, pitch = roll_pitch_deg(np.array([np.cos(half), np.sin(half), 0.0, 0.0]))
    assert roll == pytest.approx(30.0) and pitch == pytest.approx(0.0, abs=1e-9)
    half = np.radians(-20.0) / 2
    roll, pitch = roll_pitch_deg(np.array([np.cos(half), 0.0, np.sin(half), 0.0]))
    assert pitch == pytest.approx(-20.0) and roll == pytest.approx(0.0, abs=1e-9)
