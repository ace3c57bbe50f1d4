"""Sample points over the ego footprint at each waypoint, in BEV pixels (shared by the gate and the metrics)."""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.geometry import ego_to_pixel, footprint_points


def footprint_pixels(traj_ego: np.ndarray, cfg: BevConfig, samples: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (col, row) of a ``samples x samples`` grid over the ego box at each waypoint.

    Args:
        traj_ego: ``[..., T, >=3]`` rear-axle poses (x m, y m, yaw rad) in the ego frame of the raster.
    Returns:
        (pixels int ``[..., T, samples**2, 2]``, inside bool ``[..., T, samples**2]``).
    """
    v = cfg.vehicle
    points = footprint_points(traj_ego[..., :2], traj_ego[..., 2], v.length_m, v.width_m, v.center_offset_m, samples)
    flat = points.reshape(-1, 2)
    pix = np.rint(ego_to_pixel(flat, cfg)).astype(np.int64).reshape(*points.shape)
    inside = (pix[..., 0] >= 0) & (pix[..., 0] < cfg.width_px) & (pix[..., 1] >= 0) & (pix[..., 1] < cfg.height_px)
    return pix, inside


def lookup(raster: np.ndarray, pix: np.ndarray, inside: np.ndarray, outside_value: bool) -> np.ndarray:
    """Boolean values of a 2-D raster ``[H, W]`` at ``pix`` (``outside_value`` where not inside)."""
    out = np.full(inside.shape, outside_value, dtype=bool)
    out[inside] = raster[pix[inside][:, 1], pix[inside][:, 0]] > 0
    return out
