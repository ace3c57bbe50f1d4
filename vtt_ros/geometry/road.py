"""Road queries: point-in-polygon, the on-road test (lane centerlines swept by their width + drivable polygons),
lane speed limits and stop-line directions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry.polylines import point_segment_components, point_segment_distance, segment_projections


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


def on_road(lane_map: object, points: np.ndarray, tolerance_m: float = 0.3, chunk: int = 2048,
            max_pairs: int = 250_000) -> np.ndarray:
    """bool ``[P]``: points ``[P, 2]`` within half a lane width (+ ``tolerance_m``) of a lane centerline, or inside
    a drivable polygon. Only the lane segments and polygons near the points are tested: in one pass when the
    points times the segments near all of them are at most ``max_pairs``, else in spatially compact chunks of
    about ``chunk`` points, each against the segments near it (the verdicts are the same either way).

    ``lane_map``: a ``LaneMap`` or a :class:`LaneSurface` (build that once when querying one map many times).
    """
    surface = lane_map if isinstance(lane_map, LaneSurface) else LaneSurface.from_lane_map(lane_map)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    reach = surface.half_width_m + tolerance_m
    seg_lo = np.minimum(surface.start, surface.end) - reach[:, None]
    seg_hi = np.maximum(surface.start, surface.end) + reach[:, None]
    polygons = [(_bbox(ring), ring) for ring in surface.rings]
    out = np.zeros(len(points), dtype=bool)
    if not len(points):
        return out
    one_pass = len(points) * max(1, len(_near(seg_lo, seg_hi, _bbox(points)))) <= max_pairs
    for idx in [slice(None)] if one_pass else spatial_chunks(points, chunk):
        pts = points[idx]
        box = _bbox(pts)
        near = _near(seg_lo, seg_hi, box)
        inside = _near_segments(pts, surface.start[near], surface.end[near], reach[near])
        for ring_box, ring in polygons:
            if not inside.all() and _bboxes_touch(ring_box, box):
                inside |= points_in_polygon(pts, ring)
        out[idx] = inside
    return out


def _near(lo: np.ndarray, hi: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Indices of the bounds ``lo``/``hi [S, 2]`` that overlap ``box`` (x_min, y_min, x_max, y_max)."""
    return np.flatnonzero(np.all((hi >= box[:2]) & (lo <= box[2:]), axis=1))


def spatial_order(xy: np.ndarray, cell_m: float = 10.0) -> np.ndarray:
    """Indices ordering ``xy [Q, 2]`` by ``cell_m`` cells, so that consecutive points lie close together."""
    cells = np.floor(xy / cell_m)
    return np.lexsort((cells[:, 1], cells[:, 0]))


def spatial_chunks(xy: np.ndarray, chunk: int) -> list[np.ndarray]:
    """Indices of ``xy [Q, 2]`` in spatially compact chunks of about ``chunk`` points: equal chunks (2404 by 600:
    4 of 601, not 4 of 600 and one of 4), since each chunk costs the same numpy calls however few its points."""
    order = spatial_order(xy)
    size = max(1, -(-len(order) // max(1, round(len(order) / chunk))))
    return [order[k:k + size] for k in range(0, len(order), size)]


def _near_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """bool ``[P]``: within ``reach [S]`` (m) of any segment ``start-end [S, 2]``."""
    if len(start) == 0:
        return np.zeros(len(points), dtype=bool)
    _, dx, dy = point_segment_components(points, start, end)  # [P, S] each
    # squared distances: no sqrt needed for a threshold test
    return np.any(dx * dx + dy * dy <= reach[None] ** 2, axis=1)


def _bbox(points: np.ndarray) -> np.ndarray:
    """Axis-aligned bounds (x_min, y_min, x_max, y_max) of ``points [N, 2]``."""
    return np.concatenate([points.min(axis=0), points.max(axis=0)])


def _bboxes_touch(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3])


def lane_speed_limits(lane_map: object, xy: np.ndarray, yaw: np.ndarray, search_m: float,
                      chunk: int = 256) -> np.ndarray:
    """Speed limit ``[T]`` (m/s) of the nearest lane segment heading within 90 deg of ``yaw [T]`` at ``xy [T, 2]``;
    inf when none is within ``search_m`` (then the nearest of any heading is not used either).

    ``lane_map``: duck-typed ``lanes[].centerline``, ``lanes[].speed_limit_mps`` (a ``LaneMap``).
    """
    lanes = [lane for lane in lane_map.lanes if len(lane.centerline) >= 2]
    if not lanes:
        return np.full(len(xy), np.inf)
    start = np.concatenate([lane.centerline[:-1] for lane in lanes])
    end = np.concatenate([lane.centerline[1:] for lane in lanes])
    limit = np.concatenate([np.full(len(lane.centerline) - 1, lane.speed_limit_mps) for lane in lanes])
    heading = np.arctan2(*(end - start).T[::-1])
    out = np.full(len(xy), np.inf)
    for k in range(0, len(xy), chunk):
        pts, ang = xy[k:k + chunk], yaw[k:k + chunk]
        lo, hi = pts.min(axis=0) - search_m, pts.max(axis=0) + search_m
        near = np.flatnonzero(np.all((np.maximum(start, end) >= lo) & (np.minimum(start, end) <= hi), axis=1))
        if len(near) == 0:
            continue
        dist = point_segment_distance(pts, start[near], end[near])  # [P, S]
        aligned = np.cos(heading[near][None] - ang[:, None]) > 0
        dist = np.where(aligned & (dist <= search_m), dist, np.inf)
        best = np.argmin(dist, axis=1)
        found = np.isfinite(dist[np.arange(len(pts)), best])
        out[k:k + chunk] = np.where(found, limit[near][best], np.inf)
    return out


def stop_line_directions(lane_map: object, stops: Sequence[object]) -> np.ndarray:
    """Driving direction ``[L, 2]`` (unit) of each stop line's lane near the line; NaN when its lane is unknown.

    ``lane_map``: duck-typed ``lanes[].lane_id``, ``lanes[].centerline``; ``stops``: ``.lane_id``, ``.center``
    (``StopLine``).
    """
    lanes = {lane.lane_id: lane.centerline for lane in lane_map.lanes if len(lane.centerline) >= 2}
    out = np.full((len(stops), 2), np.nan)
    for k, stop in enumerate(stops):
        line = lanes.get(stop.lane_id)
        if line is None:
            continue
        _, dist = segment_projections(stop.center[None], line)
        seg = int(np.argmin(dist[0]))
        delta = line[seg + 1] - line[seg]
        out[k] = delta / max(np.hypot(*delta), 1e-12)
    return out
