"""Polylines: arc length, projection, distances, crossings (vectorised).

All polylines are ``[N, 2]`` float arrays in metres (``map`` frame); arc lengths ``s`` are metres from the first
point.
"""

from __future__ import annotations

import numpy as np


def arc_lengths(line: np.ndarray) -> np.ndarray:
    """Cumulative arc length ``[N]`` (m) of a polyline ``[N, 2]``, 0 at the first point."""
    steps = np.hypot(*np.diff(line, axis=0).T) if len(line) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(steps)])


def dedupe(line: np.ndarray, min_step_m: float = 1e-6) -> np.ndarray:
    """``line`` without points closer than ``min_step_m`` to the previous kept one (zero-length segments have no
    heading)."""
    if len(line) < 2:
        return line
    keep = np.concatenate([[True], np.hypot(*np.diff(line, axis=0).T) >= min_step_m])
    return line[keep]


def point_segment_components(points: np.ndarray, start: np.ndarray,
                             end: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The one point-to-segment projection of vtt_ros: every point ``[P, 2]`` on every segment ``start-end``
    ``[S, 2]``.

    Returns:
        (frac ``[P, S]`` position of the nearest point along each segment, 0..1; the offset from that nearest point
        to the point, x and y ``[P, S]`` each, m). Zero-length segments project everything on their start.
        x and y are kept apart: for the few segments of a query, numpy's per-call cost dominates and ``[P, S, 2]``
        arrays with an einsum cost twice the time (same values).
    """
    sx, sy = end[:, 0] - start[:, 0], end[:, 1] - start[:, 1]
    rx, ry = points[:, 0:1] - start[None, :, 0], points[:, 1:2] - start[None, :, 1]  # [P, S]
    frac = np.clip((rx * sx + ry * sy) / np.maximum(sx * sx + sy * sy, 1e-12), 0.0, 1.0)
    return frac, rx - frac * sx, ry - frac * sy


def point_segment_offsets(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`point_segment_components` with the offset as one array: (frac ``[P, S]``, offset ``[P, S, 2]``, m)."""
    frac, dx, dy = point_segment_components(points, start, end)
    return frac, np.stack([dx, dy], axis=-1)


def point_segment_distance(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance ``[P, S]`` (m) of every point ``[P, 2]`` to every segment ``start-end`` ``[S, 2]``."""
    _, dx, dy = point_segment_components(points, start, end)
    return np.hypot(dx, dy)


def segment_projections(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project every point on every segment of ``line``.

    Args:
        points: ``[P, 2]`` m; line: ``[N, 2]`` m with N >= 2.
    Returns:
        (s ``[P, N-1]`` arc length of the nearest point on each segment, dist ``[P, N-1]`` distance to it), m.
    """
    frac, dx, dy = point_segment_components(points, line[:-1], line[1:])
    seg_len_m = np.sqrt(np.maximum((np.diff(line, axis=0) ** 2).sum(axis=1), 1e-12))  # [S]
    s = arc_lengths(line)[:-1][None] + frac * seg_len_m[None]
    return s, np.hypot(dx, dy)


def project(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point on ``line`` for each of ``points`` ``[P, 2]``: (arc length ``[P]``, distance ``[P]``), m."""
    s, dist = segment_projections(points, line)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    return s[rows, best], dist[rows, best]


def point_at(line: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[K, 2]`` and headings ``[K]`` (rad) at arc lengths ``s [K]``; beyond the ends, straight on."""
    s = np.asarray(s, dtype=np.float64).reshape(-1)
    arc = arc_lengths(line)
    seg = np.diff(line, axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])  # [N-1]
    idx = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(seg) - 1)
    offset = s - arc[idx]
    xy = line[idx] + offset[:, None] * np.stack([np.cos(heading[idx]), np.sin(heading[idx])], axis=1)
    return xy, heading[idx]


def segments_cross(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Intersection of segments ``p0-p1`` ``[A, 2]`` with ``q0-q1`` ``[B, 2]``: bool ``[A, B]``.

    ``p`` is half-open (its end point excluded), so a polyline of consecutive ``p`` segments crosses a line once
    even when one of its vertices lies exactly on it.
    """
    d = (p1 - p0)[:, None, :]  # [A, 1, 2]
    e = (q1 - q0)[None, :, :]  # [1, B, 2]
    w = q0[None] - p0[:, None]  # [A, B, 2]
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom  # along p
        u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / denom  # along q
    return (np.abs(denom) > 1e-12) & (t >= 0) & (t < 1) & (u >= 0) & (u <= 1)


def crossing_arc(line: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float | None:
    """Arc length (m) where ``line`` first crosses the segment ``q0-q1`` (``[2]`` each), or None."""
    hits = segments_cross(line[:-1], line[1:], q0[None], q1[None])[:, 0]
    if not hits.any():
        return None
    k = int(np.argmax(hits))
    d, e, w = line[k + 1] - line[k], q1 - q0, q0 - line[k]
    t = (w[0] * e[1] - w[1] * e[0]) / (d[0] * e[1] - d[1] * e[0])
    return float(arc_lengths(line)[k] + t * np.hypot(*d))
