"""The dynamic-state vector that travels with each BEV raster (ego speed, traffic light, speed limit).

Every state has a name (:data:`STATE_NAMES`); bev_node publishes all of them on ``/planning/bev_states`` and a
model reads the ones its checkpoint names (``ModelConfig.state_names``), picked by name.
:data:`LEGACY_STATE_NAMES` is the input set of checkpoints that record none (the one shipped before the speed limits).

``speed_limit_mps``: the limit of the lane the ego drives on (the nearest lane centreline, within half its width
+ :data:`EGO_LANE_TOLERANCE_M`, that points the ego's way within 90 deg), in m/s, capped at
``BevConfig.speed_limit_max_mps`` (an infinite limit = "no limit" reads as that cap). No such lane, or a lane whose
limit is NaN or <= 0: 0.0 = unknown (a real limit is never 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.rasterizer import PreparedMap
from vtt_ros.geometry import world_to_ego, wrap_angle
from vtt_ros.scene import EgoState, LaneMap, LightState, TrafficLightsFrame

LEGACY_STATE_NAMES = ("ego_speed_mps", "ego_yaw_rate_radps", "light_unknown", "light_green", "light_yellow",
                      "light_red", "stop_line_distance_m")
STATE_NAMES = (*LEGACY_STATE_NAMES, "speed_limit_mps")
# what a model divides each state by (ModelConfig.state_scale follows its state_names from this)
STATE_SCALES = {"ego_speed_mps": 10.0, "ego_yaw_rate_radps": 0.5, "light_unknown": 1.0, "light_green": 1.0,
                "light_yellow": 1.0, "light_red": 1.0, "stop_line_distance_m": 50.0, "speed_limit_mps": 10.0}
POSE_NAMES = ("ego_x_m", "ego_y_m", "ego_yaw_rad")  # published with the states, not model features
STOP_LINE_LATERAL_TOLERANCE_M = 0.5
EGO_LANE_TOLERANCE_M = 1.0  # the ego may be this far outside a lane's half width and still be "on" it
UNKNOWN_SPEED_LIMIT_MPS = 0.0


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


def clamp_speed_limit(limit_mps: float, max_mps: float) -> float:
    """A lane limit as the state reads it: capped at ``max_mps`` (inf too); NaN or <= 0 -> 0.0 (unknown)."""
    if math.isnan(limit_mps) or limit_mps <= 0.0:
        return UNKNOWN_SPEED_LIMIT_MPS
    return min(float(limit_mps), max_mps)


def ego_lane_speed_limit_mps(ego: EgoState, lane_map: LaneMap | PreparedMap, max_mps: float) -> float:
    """Speed limit of the lane under the ego, m/s (see the module docstring; 0.0 = unknown)."""
    pm = lane_map if isinstance(lane_map, PreparedMap) else PreparedMap(lane_map)
    near = pm.segments_at(ego.x_m, ego.y_m, EGO_LANE_TOLERANCE_M) if len(pm.seg_start) else np.zeros(0, int)
    if len(near) == 0:
        return UNKNOWN_SPEED_LIMIT_MPS
    pos = np.array([ego.x_m, ego.y_m])
    start, ab = pm.seg_start[near], pm.seg_end[near] - pm.seg_start[near]
    t = np.clip(((pos - start) * ab).sum(axis=1) / np.maximum((ab ** 2).sum(axis=1), 1e-12), 0.0, 1.0)
    proj = start + t[:, None] * ab
    dist_m = np.hypot(proj[:, 0] - pos[0], proj[:, 1] - pos[1])
    same_way = np.abs(wrap_angle(pm.seg_heading[near] - ego.yaw_rad)) < np.pi / 2
    on_lane = same_way & (dist_m <= 0.5 * pm.seg_width[near] + EGO_LANE_TOLERANCE_M)
    if not on_lane.any():
        return UNKNOWN_SPEED_LIMIT_MPS
    best = int(near[np.flatnonzero(on_lane)[np.argmin(dist_m[on_lane])]])
    return clamp_speed_limit(float(pm.seg_speed_limit[best]), max_mps)


def state_vector(ego: EgoState, lane_map: LaneMap | PreparedMap, lights: TrafficLightsFrame | None,
                 cfg: BevConfig, names: tuple[str, ...] = STATE_NAMES) -> np.ndarray:
    """float32 ``[len(names)]``: the named states (default all of :data:`STATE_NAMES`, in that order).

    ``lane_map``: a :class:`PreparedMap` (what the BEV was drawn from: no per-frame flattening) or a LaneMap.
    """
    unknown = [n for n in names if n not in STATE_NAMES]
    if unknown:
        raise ValueError(f"unknown state names {unknown}, known: {list(STATE_NAMES)}")
    plain_map = lane_map.lane_map if isinstance(lane_map, PreparedMap) else lane_map
    state, dist = relevant_light(ego, plain_map, lights, cfg.light_lookahead_m)
    one_hot = np.zeros(4, dtype=np.float32)
    one_hot[int(state)] = 1.0
    values = dict(zip(LEGACY_STATE_NAMES, [ego.speed_mps, ego.yaw_rate_radps, *one_hot, dist], strict=True))
    if "speed_limit_mps" in names:
        values["speed_limit_mps"] = ego_lane_speed_limit_mps(ego, lane_map, cfg.speed_limit_max_mps)
    return np.array([values[n] for n in names], dtype=np.float32)
