"""Closed-loop measures of one driven episode (log-sim or world-sim), vectorised over time (ROS-free).

An episode is what the simulator recorded while the planner drove: the ego's rear-axle poses (~10 Hz), the other
agents (replayed from the log in log-sim, reacting in world-sim), the traffic lights, the map and the route.
:func:`evaluate_episode` turns it into :class:`EpisodeMetrics`:

- route completion: progress along the route polyline (monotone projection of the rear axle inside a search
  window), as a fraction of the route remaining from the ego's start; 1 once within ``route_end_tolerance_m``.
- collisions: ego box vs object boxes (separating axes), each object counted once per contact (contacts with the
  same track less than ``collision_merge_s`` apart merge), classed pedestrian / vehicle / static.
- off-road: more than ``offroad_share`` of the footprint samples outside lanes (centerline +- width / 2) and
  drivable polygons; a run longer than ``offroad_tolerance_s`` ends the route.
- red lights: the rear axle crosses a signalised stop line in its lane's driving direction while it shows red.
- speeding: excess of the ego speed over the speed limit of the nearest lane heading the same way.
- comfort: longitudinal acceleration / jerk, lateral acceleration and yaw rate from the pose series.
- blocked: speed below ``blocked_speed_mps`` while not waiting at a red / yellow light or behind a lead object;
  a run longer than ``max_blocked_s`` ends the route. Deviating more than ``max_route_deviation_m`` from the
  route ends it too (CARLA's route deviation).

Everything after the end of the route (termination, or completion) is ignored.

Where: :mod:`.episode` (thresholds, the recorded episode, the metrics record, the run as arrays),
:mod:`.progress` (route progress, blocked, the end), :mod:`.infractions` (off-road, collisions, red lights,
speeding), :mod:`.comfort`; the geometry they use is :mod:`vtt_ros.geometry`. This module assembles them and is the
public entry point (its names are re-exported here).
"""

from __future__ import annotations

import numpy as np

from vtt_ros.metrics.comfort import calculate_comfort
from vtt_ros.metrics.episode import (
    COLLISION_CLASSES,
    PEDESTRIAN_CLASSES,
    SCENARIO_TYPES,
    STATUSES,
    VEHICLE_CLASSES,
    ClosedLoopConfig,
    ClosedLoopEpisode,
    CollisionEvent,
    EpisodeMetrics,
    RedLightEvent,
    collision_class,
    episode_track,
    nearby_objects,
    run_durations,
    step_durations,
)
from vtt_ros.metrics.free_road import free_road_speed_ratio
from vtt_ros.metrics.infractions import (
    calculate_collisions,
    calculate_offroad_steps,
    calculate_red_lights,
    calculate_speed_excess,
    track_speed_limits,
)
from vtt_ros.metrics.progress import calculate_blocked_steps, calculate_end, calculate_progress

__all__ = [
    "COLLISION_CLASSES", "PEDESTRIAN_CLASSES", "SCENARIO_TYPES", "STATUSES", "VEHICLE_CLASSES", "ClosedLoopConfig",
    "ClosedLoopEpisode", "CollisionEvent", "EpisodeMetrics", "RedLightEvent", "collision_class", "evaluate_episode",
]


def evaluate_episode(episode: ClosedLoopEpisode, cfg: ClosedLoopConfig | None = None) -> EpisodeMetrics:
    """All closed-loop measures of one episode (see the module docstring)."""
    cfg = cfg or ClosedLoopConfig()
    track = episode_track(episode.ego)
    nearby = nearby_objects(episode, track, cfg)
    progress_m, deviation_m, route_length_m = calculate_progress(track, episode.route, cfg)
    offroad = calculate_offroad_steps(track, episode.lane_map, episode.geometry, cfg)
    blocked = calculate_blocked_steps(track, episode, nearby, cfg)
    end, status = calculate_end(track, progress_m, route_length_m, offroad, blocked, deviation_m, cfg)
    dt_s = step_durations(track.t_s)
    upto = slice(0, end + 1)
    limits = track_speed_limits(track, episode.lane_map, cfg)  # [T] m/s, for speeding and free-road speed
    speed_excess = calculate_speed_excess(track, limits, cfg)[upto]
    collisions = calculate_collisions(track, nearby, episode.geometry, end, cfg)
    red_lights = calculate_red_lights(track, episode.lane_map, episode.lights, end)
    comfort = calculate_comfort(track, end, cfg)
    completion = 1.0 if status == "completed" else float(np.clip(progress_m[end] / max(route_length_m, 1e-9), 0, 1))
    at_expert = _progress_at(track.t_s, progress_m, end, route_length_m, episode.expert_duration_s, cfg)
    return EpisodeMetrics(
        name=episode.name, scenario_types=tuple(episode.scenario_types), status=status,
        end_time_s=float(track.t_s[end]), route_length_m=route_length_m, progress_m=float(progress_m[end]),
        route_completion=completion, distance_m=float(np.hypot(*np.diff(track.xy[upto], axis=0).T).sum()),
        collisions={name: sum(e.collision_class == name for e in collisions) for name in COLLISION_CLASSES},
        collision_events=collisions, red_light_violations=len(red_lights), red_light_events=red_lights,
        offroad_time_s=float(dt_s[upto][offroad[upto]].sum()), max_route_deviation_m=float(deviation_m[upto].max()),
        blocked_max_s=float(max(0.0, run_durations(blocked, track.t_s)[upto].max())),
        speed_excess_mean_mps=float(np.sum(speed_excess * dt_s[upto]) / max(dt_s[upto].sum(), 1e-9)),
        speed_excess_max_mps=float(speed_excess.max()), speeding_time_s=float(dt_s[upto][speed_excess > 0].sum()),
        progress_at_expert_time=at_expert,
        free_road_speed_ratio=free_road_speed_ratio(track, episode, nearby, limits, end, cfg), **comfort)


def _progress_at(t_s: np.ndarray, progress_m: np.ndarray, end: int, route_length_m: float,
                 expert_duration_s: float | None, cfg: ClosedLoopConfig) -> float | None:
    """Route progress (0..1) at the expert's finishing time, or at the episode's end if that came first (a
    completed route counts 1, as for route completion)."""
    if expert_duration_s is None:
        return None
    k = min(end, int(np.searchsorted(t_s, expert_duration_s + 1e-6, side="right")) - 1)
    done_m = progress_m[max(k, 0)]
    if done_m >= route_length_m - cfg.route_end_tolerance_m:
        return 1.0
    return float(np.clip(done_m / max(route_length_m, 1e-9), 0.0, 1.0))
