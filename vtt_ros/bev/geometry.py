"""BEV raster helpers on top of :mod:`vtt_ros.geometry.frames`: map -> pixel, OpenCV fixed point, culling radius,
raster bounds (vectorised, ROS-free). The frame and box maths itself lives in :mod:`vtt_ros.geometry`."""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.geometry import ego_to_pixel, world_to_ego
from vtt_ros.scene import EgoState

SUBPIXEL_BITS = 3  # OpenCV fixed-point shift: coordinates carry 1/8 px precision
_SUBPIXEL_SCALE = float(1 << SUBPIXEL_BITS)


def world_to_pixel(xy_m: np.ndarray, ego: EgoState, cfg: BevConfig) -> np.ndarray:
    """Map points ``[N, 2]`` -> float pixel (col, row) ``[N, 2]`` of the raster centred on ``ego``."""
    return ego_to_pixel(world_to_ego(xy_m, ego), cfg)


def to_fixed_point(cols_rows: np.ndarray) -> np.ndarray:
    """Float pixel coordinates -> int32 fixed point for OpenCV drawing with ``shift=SUBPIXEL_BITS``."""
    return np.round(cols_rows * _SUBPIXEL_SCALE).astype(np.int32)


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
