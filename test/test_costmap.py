"""OccupancyGrid contract for ego-aligned cost maps: values, layout, origin, overlay in map."""

from __future__ import annotations

import math

import numpy as np
import pytest

import msg_adapters as ma
from vtt_ros.bev import bev_preset
from vtt_ros.bev.costmap import EgoGrid, to_occupancy_values
from vtt_ros.geometry import pixel_to_ego
from vtt_ros.scene import EgoState

CFG = bev_preset("fast")


def ego_to_map(xy_ego: np.ndarray, ego: EgoState) -> np.ndarray:
    c, s = math.cos(ego.yaw_rad), math.sin(ego.yaw_rad)
    return np.array([ego.x_m + c * xy_ego[0] - s * xy_ego[1], ego.y_m + s * xy_ego[0] + c * xy_ego[1]])


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, math.pi])
def test_bev_pixel_overlays_its_map_position(yaw):
    ego = EgoState(5, 100.0, -40.0, yaw)
    grid = EgoGrid(CFG.height_px, CFG.width_px, CFG.resolution_m, CFG.ego_row, CFG.ego_col, ego)
    values = np.zeros((CFG.height_px, CFG.width_px), dtype=np.int8)
    r, c = 30, 100  # ahead and right of the ego
    values[r, c] = 100
    msg = ma.grid_to_occupancy(values, grid, ego.stamp_ns, ma.RclpyFactory())
    stamp, data, (ox, oy, oyaw), res = ma.occupancy_to_array(msg)
    assert stamp == 5 and res == pytest.approx(CFG.resolution_m) and oyaw == pytest.approx(math.atan2(
        math.sin(yaw), math.cos(yaw)))
    assert data.shape == (CFG.width_px, CFG.height_px) and (data == 100).sum() == 1
    j, i = np.argwhere(data == 100)[0]  # row j (grid y), column i (grid x)
    # RViz's rule: cell centre = origin + R(yaw) * ((i + 0.5) res, (j + 0.5) res)
    gx, gy = (i + 0.5) * res, (j + 0.5) * res
    centre = np.array([ox + math.cos(oyaw) * gx - math.sin(oyaw) * gy, oy + math.sin(oyaw) * gx + math.cos(oyaw) * gy])
    expected = ego_to_map(pixel_to_ego(np.array([[c, r]], float), CFG)[0], ego)
    np.testing.assert_allclose(centre, expected, atol=1e-9)
    assert grid.world_to_map(*expected) == (i, j)
    np.testing.assert_allclose(grid.map_to_world(i, j), expected, atol=1e-9)


def test_outside_lookup_is_none():
    grid = EgoGrid(CFG.height_px, CFG.width_px, CFG.resolution_m, CFG.ego_row, CFG.ego_col, EgoState(0, 0, 0, 0))
    assert grid.world_to_map(500.0, 0.0) is None and grid.world_to_map(0.0, -60.0) is None


def test_values_scale_to_0_100_and_nan_is_unknown():
    out = to_occupancy_values(np.array([[0.0, 0.5, 1.0, np.nan, 7.0]]), max_value=1.0)
    assert out.dtype == np.int8 and out.tolist() == [[0, 50, 100, -1, 100]]
    assert to_occupancy_values(np.array([[2.0, 4.0]])).tolist() == [[50, 100]]


def test_bad_grids_are_rejected():
    grid = EgoGrid(4, 4, 1.0, 2, 2, EgoState(0, 0, 0, 0))
    with pytest.raises(ma.AdapterError):
        ma.grid_to_occupancy(np.zeros((4, 4), dtype=np.float32), grid, 0, ma.RclpyFactory())
    msg = ma.grid_to_occupancy(np.zeros((4, 4), dtype=np.int8), grid, 0, ma.RclpyFactory())
    msg.info.width = 5
    with pytest.raises(ma.AdapterError, match="cells"):
        ma.occupancy_to_array(msg)
