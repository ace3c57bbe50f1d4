"""``/map/lanes`` (visualization_msgs/MarkerArray) <-> :class:`vtt_ros.scene.LaneMap`.

Namespaces (all LINE_STRIP markers in ``map``):

======================  ==========================================================================
``lane_centerlines``    one strip per lane in travel direction, ``id`` = lane id,
                        ``text`` = ``name=<source id>;width_m=<w>;speed_limit_mps=<v>``
``lane_boundaries``     one strip per boundary polyline
``drivable_area``       one closed ring per polygon (first point repeated at the end, for RViz)
``stop_lines``          two points per stop line, ``id`` = stop line id,
                        ``text`` = ``lane_id=<controlled lane>;signalised=<0|1>``
``crosswalks``          one closed ring per crosswalk
======================  ==========================================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import (
    AdapterError,
    check_frame,
    color,
    make_header,
    make_pose,
    parse_key_values,
    points_to_xy,
    require_finite,
    xy_to_points,
)
from msg_adapters.factory import MessageFactory
from vtt_ros.geometry import segments_cross
from vtt_ros.scene import Lane, LaneMap, Polygon, Polyline, StopLine

LINE_STRIP = 4
ADD = 0
DELETE = 2
DELETEALL = 3

NS_CENTERLINES = "lane_centerlines"
NS_BOUNDARIES = "lane_boundaries"
NS_DRIVABLE = "drivable_area"
NS_STOP_LINES = "stop_lines"
NS_CROSSWALKS = "crosswalks"
MAP_NAMESPACES = (NS_CENTERLINES, NS_BOUNDARIES, NS_DRIVABLE, NS_STOP_LINES, NS_CROSSWALKS)


def lane_map_from_markers(msg: Any, expected_frame: str | None = "map") -> tuple[LaneMap, list[str]]:
    """Convert a ``/map/lanes`` MarkerArray into a LaneMap.

    Returns the map and a list of warnings for markers that were skipped (unknown namespace, wrong type,
    non-finite points, too few points). Raises AdapterError only when a marker is in the wrong frame.
    """
    lane_map = LaneMap()
    warnings: list[str] = []
    for marker in msg.markers:
        if marker.action != ADD:
            continue
        check_frame(marker.header, expected_frame, f"/map/lanes marker {marker.ns}/{marker.id}")
        if marker.ns not in MAP_NAMESPACES:
            warnings.append(f"ignored marker in unknown namespace '{marker.ns}'")
            continue
        if marker.type != LINE_STRIP:
            warnings.append(f"ignored {marker.ns}/{marker.id}: type {marker.type} is not LINE_STRIP")
            continue
        xy = points_to_xy(marker.points)
        try:
            require_finite(xy, f"{marker.ns}/{marker.id}")
        except AdapterError as err:
            warnings.append(f"ignored {err}")
            continue
        problem = _add_marker(lane_map, marker, xy)
        if problem:
            warnings.append(problem)
    return lane_map, warnings


def _add_marker(lane_map: LaneMap, marker: Any, xy: np.ndarray) -> str | None:
    ns, marker_id = marker.ns, int(marker.id)
    attrs = parse_key_values(marker.text)
    if ns in (NS_DRIVABLE, NS_CROSSWALKS):
        ring = _open_ring(xy)
        if len(ring) < 3:
            return f"ignored {ns}/{marker_id}: a polygon needs 3 points, got {len(ring)}"
        problem = ring_problem(ring)
        if problem:
            return f"ignored {ns}/{marker_id}: {problem}"
        target = lane_map.drivable_areas if ns == NS_DRIVABLE else lane_map.crosswalks
        target.append(Polygon(marker_id, ring))
        return None
    if len(xy) < 2:
        return f"ignored {ns}/{marker_id}: a line needs 2 points, got {len(xy)}"
    if ns == NS_CENTERLINES:
        lane_map.lanes.append(Lane(
            lane_id=marker_id, centerline=xy, name=attrs.get("name", ""),
            width_m=_float(attrs.get("width_m"), 3.2), speed_limit_mps=_float(attrs.get("speed_limit_mps"), 13.89)))
    elif ns == NS_BOUNDARIES:
        lane_map.boundaries.append(Polyline(marker_id, xy))
    else:
        lane_map.stop_lines.append(StopLine(
            stop_line_id=marker_id, points=xy[[0, -1]], lane_id=int(_float(attrs.get("lane_id"), -1)),
            signalised=attrs.get("signalised", "1") != "0"))
    return None


def _float(text: str | None, default: float) -> float:
    try:
        return float(text) if text is not None else default
    except ValueError:
        return default


MIN_RING_AREA_M2 = 1e-3


def ring_problem(ring: np.ndarray) -> str | None:
    """Why a polygon ring ``[N, 2]`` (open, N >= 3) cannot be an area, or None: zero area or self-intersecting
    (the even-odd point-in-polygon test then marks parts of it inside out)."""
    x, y = ring[:, 0], ring[:, 1]
    area_m2 = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if not area_m2 >= MIN_RING_AREA_M2:
        return f"a polygon with zero area ({area_m2:.2g} m^2)"
    start, end = ring, np.roll(ring, -1, axis=0)
    crosses = segments_cross(start, end, start, end)
    n = len(ring)
    index = np.arange(n)
    # neighbouring edges share a vertex; that is not a crossing
    adjacent = (np.abs(index[:, None] - index[None, :]) <= 1) | (np.abs(index[:, None] - index[None, :]) == n - 1)
    if np.any(crosses & ~adjacent):
        return "a self-intersecting polygon"
    return None


def _open_ring(xy: np.ndarray) -> np.ndarray:
    if len(xy) > 1 and np.allclose(xy[0], xy[-1]):
        return xy[:-1]
    return xy


def lane_map_to_markers(lane_map: LaneMap, stamp_ns: int, factory: MessageFactory,
                        frame_id: str = "map") -> Any:
    """Convert a LaneMap into a ``/map/lanes`` MarkerArray (a leading DELETEALL clears stale markers)."""
    header = make_header(factory, stamp_ns, frame_id)
    markers = [factory.new("visualization_msgs/msg/Marker", header=header, action=DELETEALL)]

    def strip(ns: str, marker_id: int, xy: np.ndarray, rgba: tuple, width_m: float, text: str = "") -> None:
        markers.append(factory.new(
            "visualization_msgs/msg/Marker", header=header, ns=ns, id=int(marker_id), type=LINE_STRIP,
            action=ADD, pose=make_pose(factory, 0.0, 0.0, 0.0),
            scale=factory.new("geometry_msgs/msg/Vector3", x=width_m, y=0.0, z=0.0),
            color=color(factory, *rgba), points=xy_to_points(factory, xy), text=text))

    for lane in lane_map.lanes:
        text = f"name={lane.name};width_m={lane.width_m:.3f};speed_limit_mps={lane.speed_limit_mps:.3f}"
        strip(NS_CENTERLINES, lane.lane_id, lane.centerline, (0.2, 0.6, 1.0, 1.0), 0.15, text)
    for line in lane_map.boundaries:
        strip(NS_BOUNDARIES, line.polyline_id, line.points, (1.0, 1.0, 1.0, 0.8), 0.1)
    for poly in lane_map.drivable_areas:
        strip(NS_DRIVABLE, poly.polygon_id, _closed_ring(poly.ring), (0.4, 0.4, 0.4, 0.6), 0.05)
    for stop in lane_map.stop_lines:
        text = f"lane_id={stop.lane_id};signalised={int(stop.signalised)}"
        strip(NS_STOP_LINES, stop.stop_line_id, stop.points, (1.0, 0.2, 0.2, 1.0), 0.3, text)
    for poly in lane_map.crosswalks:
        strip(NS_CROSSWALKS, poly.polygon_id, _closed_ring(poly.ring), (1.0, 1.0, 0.0, 0.8), 0.1)
    return factory.new("visualization_msgs/msg/MarkerArray", markers=markers)


def _closed_ring(ring: np.ndarray) -> np.ndarray:
    return np.vstack([ring, ring[:1]]) if len(ring) else ring
