"""Is a point on the road? Lanes (centerline swept by width) and drivable polygons of a LaneMap. ROS-free."""

from __future__ import annotations

import numpy as np

from vtt_ros.scene import LaneMap


def points_in_polygon(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd rule: which of ``points`` [N, 2] lie inside the closed ``ring`` [M, 2]. Returns bool [N]."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = ring[:, 0][None, :], ring[:, 1][None, :]
    x1, y1 = np.roll(ring[:, 0], -1)[None, :], np.roll(ring[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(crosses & (x < x_cross), axis=1) % 2) == 1


def on_road_mask(lane_map: LaneMap, points: np.ndarray, tolerance_m: float = 0.3) -> np.ndarray:
    """bool [N]: point within half a lane width (+ tolerance) of a lane centerline or inside a drivable polygon."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    inside = np.zeros(len(points), dtype=bool)
    for lane in lane_map.lanes:
        if len(lane.centerline) >= 2:
            inside |= _distance_to_polyline(points, lane.centerline) <= lane.width_m / 2 + tolerance_m
    for polygon in lane_map.drivable_areas:
        if not inside.all() and len(polygon.ring) >= 3:
            inside |= points_in_polygon(points, polygon.ring)
    return inside


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    start, end = line[:-1][None], line[1:][None]
    seg = end - start
    rel = points[:, None, :] - start
    t = np.clip(np.sum(rel * seg, axis=2) / np.maximum(np.sum(seg * seg, axis=2), 1e-12), 0.0, 1.0)
    nearest = start + t[..., None] * seg
    return np.min(np.hypot(*(points[:, None, :] - nearest).transpose(2, 0, 1)), axis=1)


def box_corners(x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float) -> np.ndarray:
    """Corners [4, 2] of a box centred at (x, y) with heading ``yaw_rad``."""
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float) * [length_m / 2, width_m / 2]
    rotation = np.array([[np.cos(yaw_rad), np.sin(yaw_rad)], [-np.sin(yaw_rad), np.cos(yaw_rad)]])
    return np.array([x_m, y_m]) + half @ rotation


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals [4, 2]."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            normal = np.array([-edge[1], edge[0]])
            pa, pb = a @ normal, b @ normal
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True
