"""A hand-made four-way signalised intersection, used by tests, benchmarks and the render demo (ROS-free).

Two-lane roads (one lane per direction, 3.5 m wide) along x and y, crossing at the origin; the junction box
spans +-7 m. Traffic drives on the right. The ego approaches from the south heading north.
"""

from __future__ import annotations

import math

import numpy as np

from vtt_ros.scene import (
    EgoState,
    Lane,
    LaneMap,
    LightState,
    ObjectsFrame,
    ObjectState,
    Polygon,
    Polyline,
    Route,
    StopLine,
    TrafficLight,
    TrafficLightsFrame,
)
from vtt_ros.units import NS_PER_S

ARM_M = 150.0
JUNCTION_M = 7.0
LANE_W_M = 3.5


def _straight(start: tuple[float, float], end: tuple[float, float], step_m: float = 5.0) -> np.ndarray:
    n = max(2, int(math.hypot(end[0] - start[0], end[1] - start[1]) / step_m) + 1)
    return np.linspace(start, end, n)


def intersection_map() -> LaneMap:
    """Lanes (id 1..8: inbound/outbound per arm), boundaries, drivable areas, stop lines, crosswalks."""
    h, a, j = LANE_W_M / 2, ARM_M, JUNCTION_M
    lanes = [
        Lane(1, _straight((h, -a), (h, -j)), LANE_W_M, 13.9, "south_in"),
        Lane(2, _straight((-h, -j), (-h, -a)), LANE_W_M, 13.9, "south_out"),
        Lane(3, _straight((-h, a), (-h, j)), LANE_W_M, 13.9, "north_in"),
        Lane(4, _straight((h, j), (h, a)), LANE_W_M, 13.9, "north_out"),
        Lane(5, _straight((a, h), (j, h)), LANE_W_M, 13.9, "east_in"),
        Lane(6, _straight((j, -h), (a, -h)), LANE_W_M, 13.9, "east_out"),
        Lane(7, _straight((-a, -h), (-j, -h)), LANE_W_M, 13.9, "west_in"),
        Lane(8, _straight((-j, h), (-a, h)), LANE_W_M, 13.9, "west_out"),
    ]
    w = LANE_W_M
    boundaries = []
    for k, sign in enumerate((1, -1)):
        boundaries += [
            Polyline(10 + 4 * k, [(sign * w, -a), (sign * w, -j)]),
            Polyline(11 + 4 * k, [(sign * w, j), (sign * w, a)]),
            Polyline(12 + 4 * k, [(-a, sign * w), (-j, sign * w)]),
            Polyline(13 + 4 * k, [(j, sign * w), (a, sign * w)]),
        ]
    drivable = [
        Polygon(100, [(-w, -a), (w, -a), (w, a), (-w, a)]),
        Polygon(101, [(-a, -w), (a, -w), (a, w), (-a, w)]),
        Polygon(102, [(-j, -j), (j, -j), (j, j), (-j, j)]),
    ]
    stop_lines = [
        StopLine(201, [(0.0, -j), (w, -j)], lane_id=1),
        StopLine(203, [(0.0, j), (-w, j)], lane_id=3),
        StopLine(205, [(j, 0.0), (j, w)], lane_id=5),
        StopLine(207, [(-j, 0.0), (-j, -w)], lane_id=7),
    ]
    crosswalks = [
        Polygon(301, [(-w, -j - 0.5), (w, -j - 0.5), (w, -j - 3.5), (-w, -j - 3.5)]),
        Polygon(303, [(-w, j + 0.5), (w, j + 0.5), (w, j + 3.5), (-w, j + 3.5)]),
    ]
    return LaneMap(lanes, boundaries, drivable, stop_lines, crosswalks)


def left_turn_route(stamp_ns: int = 0) -> Route:
    """From the south inbound lane, turn left into the west outbound lane."""
    h = LANE_W_M / 2
    arc = [(h - (h + JUNCTION_M) * (1 - math.cos(t)) + 0.0, -JUNCTION_M + (JUNCTION_M + h) * math.sin(t))
           for t in np.linspace(0, math.pi / 2, 8)]
    pts = np.vstack([_straight((h, -ARM_M), (h, -JUNCTION_M)), arc, _straight((-JUNCTION_M, h), (-ARM_M, h))])
    return Route(stamp_ns, pts)


def ego_approaching(stamp_ns: int = 10 * NS_PER_S, distance_m: float = 20.0, speed_mps: float = 8.0) -> EgoState:
    """Ego on the south inbound lane, ``distance_m`` before the stop line, heading north."""
    return EgoState(stamp_ns, LANE_W_M / 2, -JUNCTION_M - distance_m, math.pi / 2, speed_mps, 0.0)


def traffic(stamp_ns: int, t_s: float) -> ObjectsFrame:
    """A few objects moving at constant speed; positions at scene time ``t_s``."""
    h = LANE_W_M / 2
    objects = [
        ObjectState(1, "car", h, -5.0 + 8.0 * t_s, math.pi / 2, 4.5, 1.9, 1.5, 8.0),  # leader ahead of the ego
        ObjectState(2, "car", -h, 40.0 - 7.0 * t_s, -math.pi / 2, 4.5, 1.9, 1.5, 7.0),  # oncoming
        ObjectState(3, "truck", 30.0 - 5.0 * t_s, h, math.pi, 9.0, 2.5, 3.2, 5.0),  # from the east
        ObjectState(4, "pedestrian", -4.5, -10.0 + 1.2 * t_s, math.pi / 2, 0.6, 0.6, 1.8, 1.2),
    ]
    return ObjectsFrame(stamp_ns, objects)


def lights(stamp_ns: int, ego_state: LightState = LightState.RED) -> TrafficLightsFrame:
    """The ego's approach (stop line 201) shows ``ego_state``; the crossing road the opposite."""
    cross = LightState.GREEN if ego_state == LightState.RED else LightState.RED
    frame = TrafficLightsFrame(stamp_ns, [])
    for stop in intersection_map().stop_lines:
        state = ego_state if stop.stop_line_id in (201, 203) else cross
        frame.lights.append(TrafficLight(stop.stop_line_id, state, *stop.center))
    return frame
