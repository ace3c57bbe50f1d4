"""Route progress, the blocked ego and the end of the route of a closed-loop episode (ROS-free)."""

from __future__ import annotations

import numpy as np

from vtt_ros.geometry import arc_lengths, poses_to_frames, project, segment_projections
from vtt_ros.metrics.episode import STATUSES, ClosedLoopConfig, ClosedLoopEpisode, Nearby, Track, run_durations
from vtt_ros.scene import LightState, Route, VehicleGeometry, light_states


def calculate_progress(track: Track, route: Route, cfg: ClosedLoopConfig) -> tuple[np.ndarray, np.ndarray, float]:
    """Progress ``[T]`` (m from the start projection, monotone), distance to the route ``[T]`` and remaining length.

    Two pointers walk the route: ``tracked`` follows the ego's projection inside a window around it at every step,
    whatever the ego's lateral offset, so that the search never loses the ego (a car that starts a few lanes away from
    the route's lane and changes over later used to keep its progress at 0 for the whole route: the window stayed at
    the start while the car drove on); ``progress`` takes the tracked value only on steps where the ego is within
    ``route_lateral_m`` of the route, i.e. on the route's road, as nuPlan counts progress along the route's
    roadblocks, whatever the lane.
    """
    line = route.points
    if len(line) < 2:
        raise ValueError("the route needs at least 2 points")
    s_seg, d_seg = segment_projections(track.xy, line)  # [T, S]
    start_s = float(project(track.xy[:1], line)[0][0])
    progress = np.zeros(len(track.xy))
    tracked = counted = start_s
    back_m, ahead_m = cfg.route_window_back_m, cfg.route_window_ahead_m
    for step in range(len(track.xy)):
        window = (s_seg[step] >= tracked - back_m) & (s_seg[step] <= tracked + ahead_m)
        if window.any():
            dist = np.where(window, d_seg[step], np.inf)
            best = int(np.argmin(dist))
            tracked = max(tracked, float(s_seg[step, best]))
            if dist[best] <= cfg.route_lateral_m:
                counted = tracked
        progress[step] = counted - start_s
    return progress, d_seg.min(axis=1), float(arc_lengths(line)[-1] - start_s)


def calculate_blocked_steps(track: Track, episode: ClosedLoopEpisode, nearby: Nearby,
                             cfg: ClosedLoopConfig) -> np.ndarray:
    """bool ``[T]``: slower than ``blocked_speed_mps`` and neither waiting at a light nor queueing behind an object."""
    slow = track.speed < cfg.blocked_speed_mps
    waiting = waiting_at_light(track, episode, cfg.red_wait_distance_m, cfg.red_wait_lateral_m)
    return slow & ~waiting & ~lead_within(track, nearby, episode.geometry, cfg.lead_gap_m, cfg.lead_lateral_m)


def waiting_at_light(track: Track, episode: ClosedLoopEpisode, distance_m: float, lateral_m: float) -> np.ndarray:
    """bool ``[T]``: a red or yellow signalised stop line within ``distance_m`` ahead of the rear axle (and
    ``lateral_m`` to the side)."""
    stops = [s for s in episode.lane_map.stop_lines if s.signalised]
    if not stops or not episode.lights:
        return np.zeros(len(track.t_s), dtype=bool)
    centres = np.array([s.center for s in stops])  # [L, 2]
    rel = poses_to_frames(centres[None], track.xy[:, None], track.yaw[:, None])  # [T, L, 2]
    ahead = (rel[..., 0] >= 0) & (rel[..., 0] <= distance_m) & (np.abs(rel[..., 1]) <= lateral_m)
    states = light_states(episode.lights, track.stamps_ns, [s.stop_line_id for s in stops])
    stopping = (states == LightState.RED) | (states == LightState.YELLOW)
    return np.any(ahead & stopping, axis=1)


def lead_within(track: Track, nearby: Nearby, geometry: VehicleGeometry, gap_m: float,
                lateral_m: float) -> np.ndarray:
    """bool ``[T]``: an object ahead with its centre within ``gap_m`` (+ half its length) of the front bumper and
    ``lateral_m`` of the ego's axis."""
    out = np.zeros(len(track.t_s), dtype=bool)
    if len(nearby.step) == 0:
        return out
    rel = poses_to_frames(nearby.box[:, :2], track.xy[nearby.step], track.yaw[nearby.step])  # [R, 2]
    front_m = geometry.length_m - geometry.rear_overhang_m
    reach = front_m + gap_m + nearby.box[:, 3] / 2
    lead = (rel[:, 0] > 0) & (rel[:, 0] <= reach) & (np.abs(rel[:, 1]) <= lateral_m)
    out[nearby.step[lead]] = True
    return out


def calculate_end(track: Track, progress_m: np.ndarray, route_length_m: float, offroad: np.ndarray,
                   blocked: np.ndarray, deviation_m: np.ndarray, cfg: ClosedLoopConfig) -> tuple[int, str]:
    """Index of the last step that counts and the episode status (first of the ending events, else log end)."""
    events = {
        "completed": progress_m >= route_length_m - cfg.route_end_tolerance_m,
        "off_road": run_durations(offroad, track.t_s) > cfg.offroad_tolerance_s,
        "blocked": run_durations(blocked, track.t_s) > cfg.max_blocked_s,
        "route_deviation": deviation_m > cfg.max_route_deviation_m,
    }
    firsts = {name: int(np.argmax(flags)) for name, flags in events.items() if flags.any()}
    if not firsts:
        return len(track.t_s) - 1, "log_ended"
    status = min(firsts, key=lambda name: (firsts[name], STATUSES.index(name)))
    return firsts[status], status


