"""Rough ground: a heightfield of random bumps on the floor, redrawn every episode.

`add_terrain(root)` adds the heightfield asset and its geom to a Go1 MJCF (`mw_lib.go1.model`);
the geom covers the robot's path (`constants.TERRAIN_*`) and lies on the floor plane, which stays
underneath. `draw_heights(random, peak_to_peak_m)` draws one ground: heights (m, world z above the
floor) on a coarse grid of spacing `TERRAIN_BUMP_SPACING_M`, uniform in [0, peak_to_peak_m],
bilinearly interpolated onto the heightfield's grid, and flat (0) within
`TERRAIN_FLAT_RADIUS_M` of the start, ramping to full height over as much again, so that the
robot settles on level ground. `set_heights(model, heights)` writes them into a compiled model
(MuJoCo's heightfield data are elevations in [0, 1] times the elevation scale) and
`heights_of(model)` reads them back (m).

Heightfield rows run along the world y axis, columns along x (MuJoCo's convention).
"""

from __future__ import annotations

import mujoco
import numpy as np

from mw_lib.go1 import constants as c

# Depth of the heightfield's base below the floor (m): only its top surface is ever touched.
_BASE_DEPTH_M = 0.05


def grid_shape() -> tuple[int, int]:
    """(rows along y, columns along x) of the heightfield."""
    hx, hy = c.TERRAIN_HALF_EXTENT_M
    return int(round(2 * hy / c.TERRAIN_CELL_M)) + 1, int(round(2 * hx / c.TERRAIN_CELL_M)) + 1


def grid_xy() -> tuple[np.ndarray, np.ndarray]:
    """World x (columns) and y (rows) of the heightfield's grid points (m)."""
    hx, hy = c.TERRAIN_HALF_EXTENT_M
    rows, cols = grid_shape()
    return (c.TERRAIN_CENTER_X_M + np.linspace(-hx, hx, cols), np.linspace(-hy, hy, rows))


def add_terrain(root) -> None:
    """Adds the (flat until drawn) heightfield and its geom to an MJCF root with a floor."""
    rows, cols = grid_shape()
    hx, hy = c.TERRAIN_HALF_EXTENT_M
    root.asset.add("hfield", name=c.TERRAIN_HFIELD, nrow=rows, ncol=cols,
                   size=(hx, hy, c.TERRAIN_MAX_HEIGHT_M, _BASE_DEPTH_M))
    floor = root.worldbody.find("geom", c.FLOOR_GEOM)
    root.worldbody.add("geom", name=c.TERRAIN_GEOM, type="hfield", hfield=c.TERRAIN_HFIELD,
                       pos=(c.TERRAIN_CENTER_X_M, 0.0, 0.0), material=floor.material,
                       friction=floor.friction, contype=floor.contype, conaffinity=floor.conaffinity)


def draw_heights(random: np.random.Generator, peak_to_peak_m: float) -> np.ndarray:
    """One rough ground: heights (rows, cols) in m, in [0, peak_to_peak_m], flat at the start."""
    if not 0.0 <= peak_to_peak_m <= c.TERRAIN_MAX_HEIGHT_M:
        raise ValueError(f"peak_to_peak_m must be in [0, {c.TERRAIN_MAX_HEIGHT_M}] m, got {peak_to_peak_m}")
    x, y = grid_xy()
    cx = np.arange(x[0], x[-1] + c.TERRAIN_BUMP_SPACING_M, c.TERRAIN_BUMP_SPACING_M)
    cy = np.arange(y[0], y[-1] + c.TERRAIN_BUMP_SPACING_M, c.TERRAIN_BUMP_SPACING_M)
    coarse = random.uniform(0.0, peak_to_peak_m, (cy.size, cx.size))
    # Bilinear interpolation: along x for every coarse row, then along y for every column.
    along_x = np.stack([np.interp(x, cx, row) for row in coarse])
    heights = np.stack([np.interp(y, cy, col) for col in along_x.T], axis=1)
    dist = np.hypot(x[None, :], y[:, None])
    ramp = np.clip((dist - c.TERRAIN_FLAT_RADIUS_M) / c.TERRAIN_FLAT_RADIUS_M, 0.0, 1.0)
    return heights * ramp


def terrain_ids(model: mujoco.MjModel) -> tuple[int, int] | None:
    """(geom id, hfield id) of the rough ground, or None when the model has none."""
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, c.TERRAIN_GEOM)
    if geom < 0:
        return None
    return geom, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, c.TERRAIN_HFIELD)


def _hfield_slice(model: mujoco.MjModel, hfield: int) -> slice:
    start = model.hfield_adr[hfield]
    return slice(start, start + model.hfield_nrow[hfield] * model.hfield_ncol[hfield])


def set_heights(model: mujoco.MjModel, heights: np.ndarray) -> None:
    """Writes heights (rows, cols; m) into the model's heightfield (collision reads it at once)."""
    ids = terrain_ids(model)
    if ids is None:
        raise ValueError("the model has no rough ground (build it with terrain=True)")
    _, hfield = ids
    scale = model.hfield_size[hfield, 2]
    model.hfield_data[_hfield_slice(model, hfield)] = (np.asarray(heights, float) / scale).ravel()


def heights_of(model: mujoco.MjModel) -> np.ndarray | None:
    """The model's rough-ground heights (rows, cols; m), or None without one."""
    ids = terrain_ids(model)
    if ids is None:
        return None
    _, hfield = ids
    data = model.hfield_data[_hfield_slice(model, hfield)] * model.hfield_size[hfield, 2]
    return data.reshape(model.hfield_nrow[hfield], model.hfield_ncol[hfield]).copy()


def height_at(model: mujoco.MjModel, x_m: float, y_m: float) -> float:
    """Height (m) of the ground under the world point (x, y): the rough ground's, bilinear between
    its grid points; 0 on the flat floor, outside the grid or without rough ground."""
    heights = heights_of(model)
    if heights is None:
        return 0.0
    gx, gy = grid_xy()
    if not (gx[0] <= x_m <= gx[-1] and gy[0] <= y_m <= gy[-1]):
        return 0.0
    col, row = np.interp(x_m, gx, np.arange(gx.size)), np.interp(y_m, gy, np.arange(gy.size))
    r0, c0 = int(row), int(col)
    r1, c1 = min(r0 + 1, gy.size - 1), min(c0 + 1, gx.size - 1)
    fr, fc = row - r0, col - c0
    return float((1 - fr) * ((1 - fc) * heights[r0, c0] + fc * heights[r0, c1])
                 + fr * ((1 - fc) * heights[r1, c0] + fc * heights[r1, c1]))
