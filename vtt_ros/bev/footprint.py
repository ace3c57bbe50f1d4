"""Sample points over the ego footprint at each waypoint, in BEV pixels (shared by the gate and the metrics)."""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.geometry import ego_to_pixel


def footprint_pixels(traj_ego: np.ndarray, cfg: BevConfig, samples: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (col, row) of a ``samples x samples`` grid over the ego box at each waypoint.

    Args:
        traj_ego: ``[..., T, >=3]`` rear-axle poses (x m, y m, yaw rad) in the ego frame of the raster.
    Returns:
        (pixels int ``[..., T, samples**2, 2]``, inside bool ``[..., T, samples**2]``).
    """
    v = cfg.vehicle
    u = (np.arange(samples) + 0.5) / samples - 0.5
    along = (v.center_offset_m + u[:, None] * v.length_m) * np.ones((1, samples))
    across = (u[None, :] * v.width_m) * np.ones((samples, 1))
    along, across = along.ravel(), across.ravel()  # [S]
    x, y, yaw = traj_ego[..., 0:1], traj_ego[..., 1:2], traj_ego[..., 2:3]
    c, s = np.cos(yaw), np.sin(yaw)
    px = x + c * along - s * across
    py = y + s * along + c * across
    flat = np.stack([px.ravel(), py.ravel()], axis=1)
    pix = np.rint(ego_to_pixel(flat, cfg)).astype(np.int64).reshape(*px.shape, 2)
    inside = (pix[..., 0] >= 0) & (pix[..., 0] < cfg.width_px) & (pix[..., 1] >= 0) & (pix[..., 1] < cfg.height_px)
    return pix, inside


def lookup(raster: np.ndarray, pix: np.ndarray, inside: np.ndarray, outside_value: bool) -> np.ndarray:
    """Boolean values of a 2-D raster ``[H, W]`` at ``pix`` (``outside_value`` where not inside)."""
    out = np.full(inside.shape, outside_value, dtype=bool)
    out[inside] = raster[pix[inside][:, 1], pix[inside][:, 0]] > 0
    return out
