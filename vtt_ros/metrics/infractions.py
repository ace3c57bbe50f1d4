"""Infractions of a closed-loop episode: off-road, collisions, red lights, speeding (ROS-free)."""

from __future__ import annotations

import numpy as np

from vtt_ros.geometry import (
    boxes_corners,
    boxes_overlap,
    footprint_boxes,
    footprint_points,
    lane_speed_limits,
    on_road,
    segments_cross,
    stop_line_directions,
)
from vtt_ros.metrics.episode import ClosedLoopConfig, CollisionEvent, Nearby, RedLightEvent, Track, collision_class
from vtt_ros.scene import LaneMap, LightState, TrafficLightsFrame, VehicleGeometry, light_states


def calculate_offroad_steps(track: Track, lane_map: LaneMap, geometry: VehicleGeometry,
                             cfg: ClosedLoopConfig) -> np.ndarray:
    """bool ``[T]``: more than ``offroad_share`` of the footprint samples are off the road."""
    pts = footprint_points(track.xy, track.yaw, geometry.length_m, geometry.width_m, geometry.center_offset_m,
                           cfg.footprint_samples)  # [T, S, 2]
    inside = on_road(lane_map, pts.reshape(-1, 2), cfg.drivable_tolerance_m).reshape(pts.shape[:2])
    return (1.0 - inside.mean(axis=1)) > cfg.offroad_share


def calculate_collisions(track: Track, nearby: Nearby, geometry: VehicleGeometry, end: int,
                          cfg: ClosedLoopConfig) -> list[CollisionEvent]:
    """One event per object per contact, up to step ``end``."""
    keep = nearby.step <= end
    if not keep.any():
        return []
    step, tid, cls, box = nearby.step[keep], nearby.track_id[keep], nearby.object_class[keep], nearby.box[keep]
    ego_boxes = footprint_boxes(track.xy, track.yaw, geometry.length_m, geometry.width_m, geometry.center_offset_m)
    ego = boxes_corners(ego_boxes[step])
    hit = boxes_overlap(ego, boxes_corners(box))
    events = []
    for track_id in np.unique(tid[hit]):
        rows = np.flatnonzero(hit & (tid == track_id))
        times = track.t_s[step[rows]]
        order = np.argsort(times)
        new = np.concatenate([[True], np.diff(times[order]) > cfg.collision_merge_s])
        for row in rows[order][new]:
            events.append(CollisionEvent(float(track.t_s[step[row]]), int(track_id), collision_class(cls[row]),
                                         str(cls[row])))
    return sorted(events, key=lambda e: (e.time_s, e.track_id))


def calculate_red_lights(track: Track, lane_map: LaneMap, lights: list[TrafficLightsFrame],
                          end: int) -> list[RedLightEvent]:
    """Rear-axle crossings of signalised stop lines, in their lane's direction, while red, up to step ``end``."""
    stops = [s for s in lane_map.stop_lines if s.signalised and len(s.points) == 2]
    if not stops or not lights or end < 1:
        return []
    p0, p1 = track.xy[:end], track.xy[1:end + 1]  # motion in steps 1..end
    q = np.array([s.points for s in stops])  # [L, 2, 2]
    crossed = segments_cross(p0, p1, q[:, 0], q[:, 1])  # [end, L]
    direction = stop_line_directions(lane_map, stops)
    forward = ((p1 - p0) @ np.nan_to_num(direction).T > 0) | np.isnan(direction[:, 0])[None]
    red = light_states(lights, track.stamps_ns[1:end + 1], [s.stop_line_id for s in stops]) == LightState.RED
    steps, which = np.nonzero(crossed & forward & red)
    return [RedLightEvent(float(track.t_s[k + 1]), stops[j].stop_line_id) for k, j in zip(steps, which, strict=True)]


def calculate_speed_excess(track: Track, limits: np.ndarray, cfg: ClosedLoopConfig) -> np.ndarray:
    """``[T]`` m/s above the lane limit ``limits [T]`` (:func:`track_speed_limits`; + tolerance), 0 within it."""
    return np.maximum(0.0, track.speed - limits - cfg.speed_tolerance_mps)


def track_speed_limits(track: Track, lane_map: LaneMap, cfg: ClosedLoopConfig) -> np.ndarray:
    """``[T]`` the lane limit at each ego step (m/s; inf where no lane is within ``lane_search_m``)."""
    return lane_speed_limits(lane_map, track.xy, track.yaw, cfg.lane_search_m)
