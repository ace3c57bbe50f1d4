"""Synthetic scenes for the hybrid-planner tests: a straight two-lane road heading east (+x)."""

from __future__ import annotations

from vtt_ros.scene import (
    EgoState,
    Lane,
    LaneMap,
    LightState,
    ObjectsFrame,
    ObjectState,
    Route,
    StopLine,
    TrafficLight,
    TrafficLightsFrame,
)

WIDTH_M = 3.5
LIMIT_MPS = 13.89
STOP_X_M = 40.0


def road(lanes: int = 2, stop_lines: bool = False) -> LaneMap:
    """Lane 1 at y = 0 (the route), lane 2 at y = 3.5 (left of it), both from x = -50 to 300 m."""
    out = LaneMap(lanes=[Lane(k + 1, [[-50.0, WIDTH_M * k], [300.0, WIDTH_M * k]], WIDTH_M, LIMIT_MPS)
                         for k in range(lanes)])
    if stop_lines:
        half = WIDTH_M / 2
        out.stop_lines = [StopLine(10 + k, [[STOP_X_M, WIDTH_M * k - half], [STOP_X_M, WIDTH_M * k + half]],
                                   lane_id=k + 1) for k in range(lanes)]
    return out


def route() -> Route:
    return Route(0, [[-50.0, 0.0], [300.0, 0.0]])


def ego(speed_mps: float, stamp_ns: int = 0, x_m: float = 0.0) -> EgoState:
    return EgoState(stamp_ns, x_m, 0.0, 0.0, speed_mps)


def car(track_id: int, x_m: float, y_m: float = 0.0, speed_mps: float = 0.0, yaw_rad: float = 0.0) -> ObjectState:
    return ObjectState(track_id, "car", x_m, y_m, yaw_rad, 4.5, 1.9, 1.5, speed_mps)


def objects(*objs: ObjectState, stamp_ns: int = 0) -> ObjectsFrame:
    return ObjectsFrame(stamp_ns, list(objs))


def lights(state: LightState, lanes: int = 2, stamp_ns: int = 0) -> TrafficLightsFrame:
    return TrafficLightsFrame(stamp_ns, [TrafficLight(10 + k, state) for k in range(lanes)])
