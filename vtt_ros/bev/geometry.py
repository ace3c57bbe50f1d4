"""World (``map``) <-> ego frame <-> BEV pixel transforms (vectorised, ROS-free)."""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.scene import EgoState

SUBPIXEL_BITS = 3  # OpenCV fixed-point shift: coordinates carry 1/8 px precision
_SUBPIXEL_SCALE = float(1 << SUBPIXEL_BITS)


def world_to_ego(xy_m: np.ndarray, ego: EgoState) -> np.ndarray:
    """Transform ``[N, 2]`` map points into the ego frame (x forward, y left), metres."""
    c, s = np.cos(ego.yaw_rad), np.sin(ego.yaw_rad)
    dx = xy_m[:, 0] - ego.x_m
    dy = xy_m[:, 1] - ego.y_m
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)


def ego_to_pixel(xy_ego_m: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """Ego-frame ``[N, 2]`` points -> float pixel coordinates ``[N, 2]`` as (col, row) = OpenCV (u, v)."""
    cols = cfg.ego_col - xy_ego_m[:, 1] / cfg.resolution_m
    rows = cfg.ego_row - xy_ego_m[:, 0] / cfg.resolution_m
    return np.stack([cols, rows], axis=1)


def pixel_to_ego(cols_rows: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """Inverse of :func:`ego_to_pixel`: ``[N, 2]`` (col, row) -> ego-frame (x, y) metres."""
    x = (cfg.ego_row - cols_rows[:, 1]) * cfg.resolution_m
    y = (cfg.ego_col - cols_rows[:, 0]) * cfg.resolution_m
    return np.stack([x, y], axis=1)


def world_to_pixel(xy_m: np.ndarray, ego: EgoState, cfg: BevConfig) -> np.ndarray:
    """Map points -> float pixel (col, row)."""
    return ego_to_pixel(world_to_ego(xy_m, ego), cfg)


def to_fixed_point(cols_rows: np.ndarray) -> np.ndarray:
    """Float pixel coordinates -> int32 fixed point for OpenCV drawing with ``shift=SUBPIXEL_BITS``."""
    return np.round(cols_rows * _SUBPIXEL_SCALE).astype(np.int32)


def box_corners(x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float) -> np.ndarray:
    """Corners ``[4, 2]`` of a box centred at (x, y) with heading yaw, counter-clockwise."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * [length_m / 2, width_m / 2]
    rot = np.array([[c, -s], [s, c]])
    return half @ rot.T + [x_m, y_m]


def boxes_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners ``[N, 4, 2]`` of boxes ``[N, 5]`` = (x, y, yaw, length, width), counter-clockwise."""
    c, s = np.cos(boxes[:, 2])[:, None], np.sin(boxes[:, 2])[:, None]
    hl = 0.5 * boxes[:, 3:4] * np.array([[1.0, -1.0, -1.0, 1.0]])  # [N, 4] along the heading
    hw = 0.5 * boxes[:, 4:5] * np.array([[1.0, 1.0, -1.0, -1.0]])  # [N, 4] to the left
    x = boxes[:, 0:1] + c * hl - s * hw
    y = boxes[:, 1:2] + s * hl + c * hw
    return np.stack([x, y], axis=2)


def view_radius_m(cfg: BevConfig) -> float:
    """Radius around the ego that contains the whole raster (for cheap culling)."""
    rows = max(cfg.ego_row, cfg.height_px - cfg.ego_row)
    cols = max(cfg.ego_col, cfg.width_px - cfg.ego_col)
    return float(np.hypot(rows + 1, cols + 1) * cfg.resolution_m)


def inside_raster(cols_rows: np.ndarray, cfg: BevConfig, margin_px: float = 0.0) -> np.ndarray:
    """Boolean ``[N]``: pixel coordinates inside the raster (optionally shrunk by a margin)."""
    c, r = cols_rows[:, 0], cols_rows[:, 1]
    return ((c >= -0.5 + margin_px) & (c <= cfg.width_px - 0.5 - margin_px)
            & (r >= -0.5 + margin_px) & (r <= cfg.height_px - 0.5 - margin_px))


def ego_to_world(xy_ego_m: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """Ego-frame ``[N, 2]`` points -> map frame, for an ego at (x, y, yaw)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.stack([x_m + c * xy_ego_m[:, 0] - s * xy_ego_m[:, 1], y_m + s * xy_ego_m[:, 0] + c * xy_ego_m[:, 1]],
                    axis=1)
