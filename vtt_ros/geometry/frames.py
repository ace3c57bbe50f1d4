"""Frame transforms: ``map`` <-> ego (``base_link``, x forward, y left) <-> raster pixel (col, row)."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Pose(Protocol):
    """Anything with a planar pose in ``map`` (``EgoState``, ``EgoPose``)."""

    x_m: float
    y_m: float
    yaw_rad: float


class RasterGeometry(Protocol):
    """Anything that places the ego on a raster (``BevConfig``, ``GridGeometry``)."""

    resolution_m: float
    ego_row: float
    ego_col: float


def world_to_ego(xy_m: np.ndarray, pose: Pose) -> np.ndarray:
    """Map points ``[N, 2]`` -> the frame of ``pose`` (x forward, y left), metres ``[N, 2]``."""
    return poses_to_frames(xy_m, np.array([pose.x_m, pose.y_m]), pose.yaw_rad)


def ego_to_world(xy_ego_m: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """Ego-frame points ``[N, 2]`` of an ego at (x, y, yaw) in ``map`` -> map points ``[N, 2]``, metres."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.stack([x_m + c * xy_ego_m[:, 0] - s * xy_ego_m[:, 1], y_m + s * xy_ego_m[:, 0] + c * xy_ego_m[:, 1]],
                    axis=1)


def poses_to_frames(points: np.ndarray, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Map points ``[..., 2]`` -> the frames of poses ``xy [..., 2]``, ``yaw [...]`` (numpy broadcasting), metres.

    The batched form of :func:`world_to_ego` (many points against many poses at once).
    """
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = points[..., 0] - xy[..., 0], points[..., 1] - xy[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def ego_to_pixel(xy_ego_m: np.ndarray, raster: RasterGeometry) -> np.ndarray:
    """Ego-frame points ``[N, 2]`` -> float pixel coordinates ``[N, 2]`` as (col, row) = OpenCV (u, v)."""
    cols = raster.ego_col - xy_ego_m[:, 1] / raster.resolution_m
    rows = raster.ego_row - xy_ego_m[:, 0] / raster.resolution_m
    return np.stack([cols, rows], axis=1)


def pixel_to_ego(cols_rows: np.ndarray, raster: RasterGeometry) -> np.ndarray:
    """Inverse of :func:`ego_to_pixel`: ``[N, 2]`` (col, row) -> ego-frame (x, y) metres."""
    x = (raster.ego_row - cols_rows[:, 1]) * raster.resolution_m
    y = (raster.ego_col - cols_rows[:, 0]) * raster.resolution_m
    return np.stack([x, y], axis=1)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to [-pi, pi], rad (same shape; pi and -pi both occur, from the sign of a rounded sine)."""
    return np.angle(np.exp(1j * np.asarray(angle_rad)))
