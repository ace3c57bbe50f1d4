"""Road queries: point-in-polygon and the on-road test (lane centerlines swept by their width + drivable polygons)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LaneSurface:
    """The drivable surface as plain arrays: lane segments ``start``/``end`` ``[S, 2]`` with half widths
    ``half_width_m [S]``, and polygon rings (each ``[M, 2]``, M >= 3), metres in ``map``."""

    start: np.ndarray
    end: np.ndarray
    half_width_m: np.ndarray
    rings: tuple[np.ndarray, ...] = ()

    @classmethod
    def from_lane_map(cls, lane_map: object) -> LaneSurface:
        """From a ``LaneMap`` (duck-typed: ``lanes[].centerline``, ``lanes[].width_m``, ``drivable_areas[].ring``)."""
        lanes = [lane for lane in lane_map.lanes if len(lane.centerline) >= 2]
        if not lanes:
            empty = np.zeros((0, 2))
            return cls(empty, empty, np.zeros(0), _rings(lane_map.drivable_areas))
        return cls(np.concatenate([lane.centerline[:-1] for lane in lanes]),
                   np.concatenate([lane.centerline[1:] for lane in lanes]),
                   np.concatenate([np.full(len(lane.centerline) - 1, lane.width_m / 2) for lane in lanes]),
                   _rings(lane_map.drivable_areas))


def _rings(areas: Sequence[object]) -> tuple[np.ndarray, ...]:
    return tuple(np.asarray(a.ring, dtype=np.float64) for a in areas if len(a.ring) >= 3)


def points_in_polygon(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd rule: which of ``points`` ``[N, 2]`` lie inside the closed ``ring`` ``[M, 2]``. bool ``[N]``."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = ring[:, 0][None, :], ring[:, 1][None, :]
    x1, y1 = np.roll(ring[:, 0], -1)[None, :], np.roll(ring[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(crosses & (x < x_cross), axis=1) % 2) == 1


def on_road(lane_map: object, points: np.ndarray, tolerance_m: float = 0.3, chunk: int = 2048) -> np.ndarray:
    """bool ``[P]``: points ``[P, 2]`` within half a lane width (+ ``tolerance_m``) of a lane centerline, or inside
    a drivable polygon. Only the lane segments and polygons near each chunk of points are tested.

    ``lane_map``: a ``LaneMap`` or a :class:`LaneSurface` (build that once when querying one map many times).
    """
    surface = lane_map if isinstance(lane_map, LaneSurface) else LaneSurface.from_lane_map(lane_map)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    reach = surface.half_width_m + tolerance_m
    seg_lo = np.minimum(surface.start, surface.end) - reach[:, None]
    seg_hi = np.maximum(surface.start, surface.end) + reach[:, None]
    polygons = [(_bbox(ring), ring) for ring in surface.rings]
    out = np.zeros(len(points), dtype=bool)
    for k in range(0, len(points), chunk):
        pts = points[k:k + chunk]
        box = _bbox(pts)
        near = np.flatnonzero(np.all((seg_hi >= box[:2]) & (seg_lo <= box[2:]), axis=1))
        inside = _near_segments(pts, surface.start[near], surface.end[near], reach[near])
        for ring_box, ring in polygons:
            if not inside.all() and _bboxes_touch(ring_box, box):
                inside |= points_in_polygon(pts, ring)
        out[k:k + chunk] = inside
    return out


def _near_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """bool ``[P]``: within ``reach [S]`` (m) of any segment ``start-end [S, 2]``."""
    if len(start) == 0:
        return np.zeros(len(points), dtype=bool)
    seg = end - start
    rel = points[:, None] - start[None]  # [P, S, 2]
    frac = np.clip(np.einsum("psc,sc->ps", rel, seg) / np.maximum((seg ** 2).sum(axis=1), 1e-12), 0.0, 1.0)
    gap = rel - frac[..., None] * seg[None]
    # squared distances: no sqrt needed for a threshold test
    return np.any((gap ** 2).sum(axis=2) <= reach[None] ** 2, axis=1)


def _bbox(points: np.ndarray) -> np.ndarray:
    """Axis-aligned bounds (x_min, y_min, x_max, y_max) of ``points [N, 2]``."""
    return np.concatenate([points.min(axis=0), points.max(axis=0)])


def _bboxes_touch(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3])
