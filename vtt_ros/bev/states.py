"""The dynamic-state vector that travels with each BEV raster (ego speed, traffic-light state)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.geometry import world_to_ego
from vtt_ros.scene import EgoState, LaneMap, LightState, TrafficLightsFrame

STATE_NAMES = ("ego_speed_mps", "ego_yaw_rate_radps", "light_unknown", "light_green", "light_yellow",
               "light_red", "stop_line_distance_m")
POSE_NAMES = ("ego_x_m", "ego_y_m", "ego_yaw_rad")  # published with the states, not model features
STOP_LINE_LATERAL_TOLERANCE_M = 0.5


@dataclass
class EgoPose:
    """Pose of ``base_link`` in ``map`` that a raster was drawn at."""

    x_m: float
    y_m: float
    yaw_rad: float


def relevant_light(ego: EgoState, lane_map: LaneMap, lights: TrafficLightsFrame | None,
                   lookahead_m: float) -> tuple[LightState, float]:
    """State of the nearest signalised stop line that crosses the ego's heading axis ahead, and its distance.

    Returns (UNKNOWN, lookahead_m) when no stop line lies within ``lookahead_m`` ahead.
    """
    best_state, best_dist = LightState.UNKNOWN, lookahead_m
    for stop in lane_map.stop_lines:
        if not stop.signalised:
            continue
        local = world_to_ego(stop.points, ego)
        ahead_m = float(local[:, 0].mean())
        lo, hi = float(local[:, 1].min()), float(local[:, 1].max())
        crosses = lo - STOP_LINE_LATERAL_TOLERANCE_M <= 0.0 <= hi + STOP_LINE_LATERAL_TOLERANCE_M
        if crosses and 0.0 < ahead_m < best_dist:
            best_dist = ahead_m
            best_state = lights.state_of(stop.stop_line_id) if lights is not None else LightState.UNKNOWN
    return best_state, best_dist


def state_vector(ego: EgoState, lane_map: LaneMap, lights: TrafficLightsFrame | None,
                 cfg: BevConfig) -> np.ndarray:
    """float32 ``[len(STATE_NAMES)]``: speed, yaw rate, one-hot light state, distance to its stop line."""
    state, dist = relevant_light(ego, lane_map, lights, cfg.light_lookahead_m)
    one_hot = np.zeros(4, dtype=np.float32)
    one_hot[int(state)] = 1.0
    return np.array([ego.speed_mps, ego.yaw_rate_radps, *one_hot, dist], dtype=np.float32)
