"""Oriented boxes: corners (counter-clockwise from front-left), rear-axle footprints, separating-axis overlap."""

from __future__ import annotations

import numpy as np


def box_corners(x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float) -> np.ndarray:
    """Corners ``[4, 2]`` of one box centred at (x, y) with heading ``yaw_rad``: front-left, rear-left,
    rear-right, front-right (counter-clockwise)."""
    return boxes_corners(np.array([[x_m, y_m, yaw_rad, length_m, width_m]], dtype=np.float64))[0]


def boxes_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners ``[N, 4, 2]`` of boxes ``[N, 5]`` = (x, y, yaw, length, width), counter-clockwise from front-left."""
    c, s = np.cos(boxes[:, 2])[:, None], np.sin(boxes[:, 2])[:, None]
    hl = 0.5 * boxes[:, 3:4] * np.array([[1.0, -1.0, -1.0, 1.0]])  # [N, 4] along the heading
    hw = 0.5 * boxes[:, 4:5] * np.array([[1.0, 1.0, -1.0, -1.0]])  # [N, 4] to the left
    x = boxes[:, 0:1] + c * hl - s * hw
    y = boxes[:, 1:2] + s * hl + c * hw
    return np.stack([x, y], axis=2)


def footprint_boxes(xy_m: np.ndarray, yaw_rad: np.ndarray, length_m: float, width_m: float,
                    center_offset_m: float) -> np.ndarray:
    """Vehicle boxes ``[T, 5]`` from rear-axle poses ``xy_m [T, 2]``, ``yaw_rad [T]``.

    ``center_offset_m``: box centre ahead of the rear axle (``VehicleGeometry.center_offset_m``).
    """
    yaw_rad = np.asarray(yaw_rad, dtype=np.float64)
    centre = xy_m + center_offset_m * np.stack([np.cos(yaw_rad), np.sin(yaw_rad)], axis=1)
    size = np.broadcast_to([length_m, width_m], (len(yaw_rad), 2))
    return np.column_stack([centre, yaw_rad, size])


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of convex quads, pairwise: ``a``, ``b`` ``[N, 4, 2]`` -> bool ``[N]``.

    Touching counts as overlapping. The axes are the edge normals of both quads; a pair is apart if any axis
    separates it. Broadcast one quad against many with ``np.broadcast_to``.
    """
    quads = np.concatenate([a, b], axis=1)  # [N, 8, 2]: corners of a (0..3) and of b (4..7)
    edges = np.concatenate([np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b], axis=1)
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)  # [N, 8, 2]
    proj = np.einsum("nkd,nad->nka", normals, quads)  # [N, 8 axes, 8 corners]
    pa, pb = proj[..., :4], proj[..., 4:]
    separated = (pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1))
    return ~separated.any(axis=1)


def footprint_points(xy_m: np.ndarray, yaw_rad: np.ndarray, length_m: float, width_m: float,
                     center_offset_m: float, samples: int) -> np.ndarray:
    """A ``samples x samples`` grid of points over the vehicle box at each rear-axle pose, metres.

    Args:
        xy_m: ``[..., 2]`` rear-axle positions; yaw_rad: ``[...]`` headings (same frame).
        center_offset_m: box centre ahead of the rear axle (``VehicleGeometry.center_offset_m``).
    Returns:
        ``[..., samples**2, 2]``: the cell centres of the grid, outer index along the heading (rear to front),
        inner index across it (right to left).
    """
    u = (np.arange(samples) + 0.5) / samples - 0.5
    along = (center_offset_m + u[:, None] * length_m + 0 * u[None, :]).ravel()  # [S]
    across = (0 * u[:, None] + u[None, :] * width_m).ravel()
    yaw_rad = np.asarray(yaw_rad, dtype=np.float64)
    c, s = np.cos(yaw_rad)[..., None], np.sin(yaw_rad)[..., None]
    x, y = xy_m[..., 0:1], xy_m[..., 1:2]
    return np.stack([x + c * along - s * across, y + s * along + c * across], axis=-1)
