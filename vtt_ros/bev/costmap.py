"""Ego-aligned cost grids in the OccupancyGrid convention (ROS-free; like nav2's PyCostmap2D).

Contract (nav_msgs/OccupancyGrid): int8 values 0..100, -1 unknown; row-major from the origin; the origin pose is
the *corner* of cell (0, 0); cell (i, j) (column i along the grid x axis, row j along grid y) has its centre at
``origin + ((i + 0.5) * res, (j + 0.5) * res)`` in the origin's frame.

Our grids are ego-aligned: grid x = ego forward, grid y = ego left. A BEV-shaped array ``[H, W]`` (row 0 =
farthest ahead, column 0 = leftmost) becomes the grid ``[W, H]`` (rows along y, columns along x) by flipping
both axes and transposing; the origin is the rear-right corner of the raster, rotated by the ego yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import ego_to_world, pixel_to_ego, world_to_ego
from vtt_ros.scene import EgoState

UNKNOWN = -1
MAX_COST = 100


@dataclass
class EgoGrid:
    """Geometry of one ego-aligned grid: BEV-style size ``[H, W]``, resolution, ego pixel, ego pose in map."""

    height_px: int  # BEV rows (ahead <-> behind)
    width_px: int  # BEV columns (left <-> right)
    resolution_m: float
    ego_row: float  # BEV row of the ego rear axle (may be fractional on a coarse grid)
    ego_col: float
    ego: EgoState

    def origin_pose(self) -> tuple[float, float, float]:
        """Map-frame (x, y, yaw) of the corner of grid cell (0, 0) = the BEV raster's rear-right corner."""
        # centre of BEV pixel (H-1, W-1) in the ego frame, then half a cell further back and right
        corner = pixel_to_ego(np.array([[self.width_px - 1, self.height_px - 1]], dtype=np.float64), self)
        corner -= 0.5 * self.resolution_m
        x_m, y_m = ego_to_world(corner, self.ego.x_m, self.ego.y_m, self.ego.yaw_rad)[0]
        return float(x_m), float(y_m), self.ego.yaw_rad

    def world_to_map(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """Map-frame point -> grid (i, j) = (column, row), or None when outside (never raises)."""
        origin = EgoState(0, *self.origin_pose())
        gx, gy = world_to_ego(np.array([[x_m, y_m]], dtype=np.float64), origin)[0]
        i, j = math.floor(gx / self.resolution_m), math.floor(gy / self.resolution_m)
        if 0 <= i < self.height_px and 0 <= j < self.width_px:
            return i, j
        return None

    def map_to_world(self, i: int, j: int) -> tuple[float, float]:
        """Grid (column i, row j) -> map-frame centre of that cell."""
        ox, oy, yaw = self.origin_pose()
        centre = np.array([[(i + 0.5) * self.resolution_m, (j + 0.5) * self.resolution_m]])
        x_m, y_m = ego_to_world(centre, ox, oy, yaw)[0]
        return float(x_m), float(y_m)


def bev_to_grid(values: np.ndarray) -> np.ndarray:
    """BEV-layout ``[H, W]`` -> OccupancyGrid layout ``[W, H]`` (rows = grid y = ego left, cols = grid x)."""
    return np.ascontiguousarray(values[::-1, ::-1].T)


def grid_to_bev(values: np.ndarray) -> np.ndarray:
    """Inverse of :func:`bev_to_grid`: OccupancyGrid layout ``[W, H]`` -> BEV layout ``[H, W]``."""
    return np.ascontiguousarray(values.T[::-1, ::-1])


def to_occupancy_values(costs: np.ndarray, max_value: float | None = None) -> np.ndarray:
    """Float costs -> int8 0..100 (scaled by ``max_value``, default the array max); NaN -> -1 (unknown)."""
    costs = np.asarray(costs, dtype=np.float64)
    finite = np.isfinite(costs)
    top = max_value if max_value is not None else (float(costs[finite].max()) if finite.any() else 1.0)
    scaled = np.zeros(costs.shape, dtype=np.float64)
    if top > 0:
        scaled[finite] = np.clip(costs[finite] / top, 0.0, 1.0) * MAX_COST
    out = np.rint(scaled).astype(np.int8)
    out[~finite] = UNKNOWN
    return out
