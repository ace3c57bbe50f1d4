"""Differentiable Gaussian rasterization of the ego footprint along a trajectory (paper eq. 10, Fig. 5).

Each waypoint (x_m, y_m, yaw_rad) of the rear axle becomes an ellipse Gaussian centred on the box centre
(``center_offset_m`` ahead of the rear axle), axes along / across the heading:

    G(p) = exp(-0.5 * (lon^2 / sigma_lon^2 + lat^2 / sigma_lat^2)),   peak 1 (unnormalised)
    sigma_lon = sqrt((scale * length / 2)^2 + (cell / 2)^2),  sigma_lat likewise with the width

(the cell term keeps a narrow car from falling between the sample points of a coarse raster).
"""

from __future__ import annotations

import torch

from vtt_ros.model.grid import GridGeometry


def gaussian_footprint(waypoints: torch.Tensor, grid: GridGeometry, length_m: float, width_m: float,
                       rear_overhang_m: float, sigma_scale: float = 0.5) -> torch.Tensor:
    """``waypoints [B, T, >=3]`` (x_m, y_m, yaw_rad, ...) -> footprint ``[B, T, H, W]`` in 0..1 on ``grid``."""
    assert waypoints.dim() == 3 and waypoints.shape[-1] >= 3, waypoints.shape
    x_cells, y_cells = grid.cell_centres_torch(waypoints.device, waypoints.dtype)
    x, y, yaw = waypoints[..., 0], waypoints[..., 1], waypoints[..., 2]
    center_offset_m = length_m / 2.0 - rear_overhang_m
    cos, sin = torch.cos(yaw), torch.sin(yaw)
    cx, cy = x + center_offset_m * cos, y + center_offset_m * sin
    dx = x_cells.view(1, 1, -1, 1) - cx[..., None, None]  # [B, T, H, 1]
    dy = y_cells.view(1, 1, 1, -1) - cy[..., None, None]  # [B, T, 1, W]
    cos, sin = cos[..., None, None], sin[..., None, None]
    lon = dx * cos + dy * sin
    lat = dy * cos - dx * sin
    half_cell = grid.cell_m / 2.0
    var_lon = (sigma_scale * length_m / 2.0) ** 2 + half_cell ** 2
    var_lat = (sigma_scale * width_m / 2.0) ** 2 + half_cell ** 2
    return torch.exp(-0.5 * (lon.square() / var_lon + lat.square() / var_lat))


def footprint_overlap(footprint: torch.Tensor, mask: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Fraction of the footprint mass on ``mask``: ``[B, T, H, W]`` x ``[B, T or 1, H, W]`` -> ``[B, T]`` in 0..1."""
    assert footprint.dim() == 4 and mask.dim() == 4 and mask.shape[-2:] == footprint.shape[-2:]
    return (footprint * mask).sum(dim=(-2, -1)) / (footprint.sum(dim=(-2, -1)) + eps)
