"""How fast the ego drives where nothing holds it back: the free-road speed of a closed-loop episode (ROS-free).

A step is *free* when no object is ahead in the ego's corridor within ``free_gap_m`` of the front bumper, no red or
yellow signal is within ``free_light_m`` ahead, the path is straight enough to drive at the limit (curvature below
``free_max_curvature_1pm``) and the lane limit is known. Only runs of free steps lasting ``free_min_run_s`` count:
time enough to reach the limit from a stop (13.9 m/s at 2 m/s^2 is 7 s). The episode's value is the highest
speed / limit reached on those runs, so a planner that creeps along an empty road scores low and one that is held
back by traffic is not blamed for it.
"""

from __future__ import annotations

import numpy as np

from vtt_ros.metrics.episode import ClosedLoopConfig, ClosedLoopEpisode, Nearby, Track, run_durations
from vtt_ros.metrics.progress import lead_within, waiting_at_light


def free_steps(track: Track, episode: ClosedLoopEpisode, nearby: Nearby, limits_mps: np.ndarray,
               cfg: ClosedLoopConfig) -> np.ndarray:
    """bool ``[T]``: nothing ahead, no stopping signal near, straight enough, known limit (see the module)."""
    yaw_rate = np.gradient(track.yaw, track.t_s)
    curvature = np.abs(yaw_rate) / np.maximum(track.speed, 1.0)
    return (np.isfinite(limits_mps) & (curvature <= cfg.free_max_curvature_1pm)
            & ~lead_within(track, nearby, episode.geometry, cfg.free_gap_m, cfg.free_lateral_m)
            & ~waiting_at_light(track, episode, cfg.free_light_m, cfg.red_wait_lateral_m))


def free_road_speed_ratio(track: Track, episode: ClosedLoopEpisode, nearby: Nearby, limits: np.ndarray, end: int,
                          cfg: ClosedLoopConfig) -> float | None:
    """Highest speed / lane limit (``limits [T]``, m/s) on free runs of at least ``free_min_run_s`` up to step
    ``end``; None if none."""
    free = free_steps(track, episode, nearby, limits, cfg)
    free[end + 1:] = False
    long_enough = _in_long_runs(free, track.t_s, cfg.free_min_run_s)
    if not long_enough.any():
        return None
    return float(np.max(track.speed[long_enough] / limits[long_enough]))


def _in_long_runs(flags: np.ndarray, t_s: np.ndarray, min_s: float) -> np.ndarray:
    """bool ``[T]``: the steps of the runs of True that last at least ``min_s`` (the whole run, from its start)."""
    out = np.zeros(len(flags), dtype=bool)
    since = run_durations(flags, t_s)
    ends = np.flatnonzero(flags & ~np.append(flags[1:], False))  # last step of each run
    for last in ends:
        if since[last] >= min_s:
            first = int(np.searchsorted(t_s, t_s[last] - since[last] - 1e-9))
            out[first:last + 1] = True
    return out
