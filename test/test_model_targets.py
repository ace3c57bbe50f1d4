"""Target builders: grid geometry, expert grid path, future-footprint maps, build_targets, synthetic batches."""

from __future__ import annotations

import numpy as np
import pytest

from vtt_ros.model import STAY_ACTION, build_targets, footprint_targets, grid_path, preset
from vtt_ros.model.grid import ACTION_OFFSETS, GridGeometry
from vtt_ros.model.synthetic import synthetic_batch

CFG = preset("default")
VI = CFG.vi_grid


def straight(speed_mps: float, lateral_mps: float = 0.0) -> np.ndarray:
    t = np.arange(1, 13) * 0.5
    yaw = np.full(12, np.arctan2(lateral_mps, speed_mps))
    return np.stack([speed_mps * t, lateral_mps * t, yaw, np.full(12, np.hypot(speed_mps, lateral_mps))], axis=1)


def test_grid_geometry_matches_bev_pixel_convention():
    bev = GridGeometry(128, 128, 1, 0.8, 90, 64)
    rows, cols = bev.ego_to_cell(np.array([0.0, 0.8 * 10, -0.8 * 3]), np.array([0.0, 0.8 * 5, -0.8 * 7]))
    assert rows.tolist() == [90, 80, 93] and cols.tolist() == [64, 59, 71]  # x forward = up, y left = left
    x_m, y_m = VI.cell_centres_m()
    r, c = VI.ego_to_cell(x_m, y_m)
    assert (r == np.arange(VI.height)).all() and (c == np.arange(VI.width)).all()
    assert VI.ego_cell == (22, 16)


def _check_contiguous(cells, actions, valid):
    for k in np.flatnonzero(valid)[:-1]:
        dr, dc = ACTION_OFFSETS[actions[k]]
        assert tuple(cells[k + 1]) == (cells[k][0] + dr, cells[k][1] + dc)


def test_grid_path_straight_ahead_moves_up():
    wp = straight(8.0)
    cells, actions, valid = grid_path(wp[:, :2], VI, 24)
    final_row = int(VI.ego_to_cell(wp[-1:, 0], wp[-1:, 1])[0][0])
    assert valid.sum() == 22 - final_row and (actions[valid] == 1).all()  # action 1 = (-1, 0) = ahead
    assert tuple(cells[0]) == VI.ego_cell and (cells[valid][:, 1] == 16).all()
    _check_contiguous(cells, actions, valid)


def test_grid_path_diagonal_is_contiguous_and_reaches_last_waypoint():
    wp = straight(6.0, lateral_mps=4.0)  # forward-left
    cells, actions, valid = grid_path(wp[:, :2], VI, 24)
    _check_contiguous(cells, actions, valid)
    assert 0 in actions[valid]  # up-left moves
    last = np.flatnonzero(valid)[-1]
    dr, dc = ACTION_OFFSETS[actions[last]]
    end = (cells[last][0] + dr, cells[last][1] + dc)
    rows, cols = VI.ego_to_cell(wp[-1:, 0], wp[-1:, 1])
    assert end == (rows[0], cols[0])


def test_grid_path_truncates_at_grid_edge_and_horizon():
    cells, actions, valid = grid_path(straight(40.0)[:, :2], VI, 40)  # 240 m: leaves the 72 m view
    assert valid.sum() == 22 and cells[valid][-1][0] == 1  # last move goes into row 0
    _, _, valid_short = grid_path(straight(8.0)[:, :2], VI, 5)
    assert valid_short.sum() == 5


def test_grid_path_of_a_stopped_expert_is_one_stay():
    cells, actions, valid = grid_path(np.zeros((12, 2)), VI, 24, stopped=True)
    assert valid.sum() == 1 and actions[0] == STAY_ACTION and tuple(cells[0]) == VI.ego_cell
    assert grid_path(np.zeros((12, 2)), VI, 24, stopped=False)[2].sum() == 0


def test_footprint_targets_cover_the_box_and_follow_the_trajectory():
    grid = CFG.cost_grid
    wp = straight(8.0)
    maps = footprint_targets(wp, grid, 4.8, 1.9, 1.0)
    assert maps.shape == (12, 64, 64) and maps.dtype == np.float32 and set(np.unique(maps)) <= {0.0, 1.0}
    area_cells = 4.8 * 1.9 / grid.cell_m ** 2  # ~3.6 cells
    assert (maps.sum(axis=(1, 2)) >= area_cells * 0.8).all() and (maps.sum(axis=(1, 2)) <= area_cells * 4).all()
    for t in range(12):
        r, c = grid.ego_to_cell(wp[t:t + 1, 0] + 1.4, wp[t:t + 1, 1])  # box centre 1.4 m ahead of the axle
        assert maps[t, r[0], c[0]] == 1.0
        rows = np.flatnonzero(maps[t].any(axis=1))
        assert rows.max() - rows.min() <= 4  # about 4.8 m / 1.6 m long
    gone = footprint_targets(straight(40.0), grid, 4.8, 1.9, 1.0)
    assert gone[-1].sum() == 0  # 240 m ahead: off the map


def _footprint_every_cell(wp: np.ndarray, grid: GridGeometry, length_m: float, width_m: float,
                          rear_overhang_m: float, s: int = 3) -> np.ndarray:
    """Reference: every sample point of the whole grid against every box (what the windowed version skips)."""
    off = (np.arange(s) + 0.5) / s
    rows_f = (np.arange(grid.height)[:, None] + off).reshape(-1)
    cols_f = (np.arange(grid.width)[:, None] + off).reshape(-1)
    x_m = (grid.ego_row + 0.5 - rows_f * grid.stride_px) * grid.resolution_m
    y_m = (grid.ego_col + 0.5 - cols_f * grid.stride_px) * grid.resolution_m
    centre = length_m / 2 - rear_overhang_m
    cx, cy = wp[:, 0] + centre * np.cos(wp[:, 2]), wp[:, 1] + centre * np.sin(wp[:, 2])
    cos, sin = np.cos(wp[:, 2])[:, None, None], np.sin(wp[:, 2])[:, None, None]
    dx, dy = x_m[None, :, None] - cx[:, None, None], y_m[None, None, :] - cy[:, None, None]
    lon, lat = dx * cos + dy * sin, dy * cos - dx * sin
    covered = ((np.abs(lon) <= length_m / 2) & (np.abs(lat) <= width_m / 2))
    covered = covered.reshape(len(wp), grid.height, s, grid.width, s).any(axis=(2, 4))
    rows, cols = grid.ego_to_cell(cx, cy)
    for t in np.flatnonzero(grid.inside(rows, cols)):
        covered[t, rows[t], cols[t]] = True
    return covered.astype(np.float32)


def test_footprint_targets_equal_testing_every_cell():
    """The windowed footprint is the whole-grid one, bit for bit: boxes anywhere, at the edges and off the grid."""
    rng = np.random.default_rng(3)
    grid = CFG.cost_grid
    for _ in range(300):
        wp = np.zeros((12, 4))
        wp[:, 0], wp[:, 1] = rng.uniform(-80, 120, 12), rng.uniform(-70, 70, 12)
        wp[:, 2] = rng.uniform(-4, 4, 12)
        length_m, width_m = rng.uniform(2, 12), rng.uniform(1, 3)
        np.testing.assert_array_equal(footprint_targets(wp, grid, length_m, width_m, 1.0),
                                      _footprint_every_cell(wp, grid, length_m, width_m, 1.0))


def test_build_targets_keys_shapes_and_validation():
    out = build_targets(straight(8.0), 8.0, CFG)
    shapes = {k: v.shape for k, v in out.items()}
    assert shapes == {"expert_waypoints": (12, 4), "expert_controls": (12, 2), "grid_cells": (24, 2),
                      "grid_actions": (24,), "grid_valid": (24,), "cost_targets": (12, 64, 64)}
    assert np.allclose(out["expert_controls"], 0.0, atol=1e-5)
    with pytest.raises(AssertionError):
        build_targets(np.zeros((6, 4)), 0.0, CFG)


def test_synthetic_batch_is_consistent():
    batch = synthetic_batch(CFG, 3, seed=1)
    assert batch["bev"].shape == (3, 12, 128, 128) and batch["bev"].dtype.is_floating_point is False
    assert batch["states"].shape == (3, 7) and batch["grid_valid"].any(dim=1).all()
    assert (batch["bev"][:, CFG.goal_channel] > 0).flatten(1).any(dim=1).all()
    # the expert's waypoints lie on the drivable corridor
    for b in range(3):
        rows, cols = GridGeometry(128, 128, 1, 0.8, 90, 64).ego_to_cell(batch["expert_waypoints"][b, :, 0].numpy(),
                                                                        batch["expert_waypoints"][b, :, 1].numpy())
        assert (batch["bev"][b, CFG.drivable_channel, rows, cols] == 255).all()
