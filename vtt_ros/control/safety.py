"""When the controller must not track: stale or missing path / odometry (ROS-free, pure checks).

Ages are measured on the controller's clock against the message stamps (the plan time of a Path, the
odometry stamp); a stamp too far in the future counts as a clock problem.
"""

from __future__ import annotations

from dataclasses import dataclass

from vtt_ros.scene import EgoState, Trajectory
from vtt_ros.units import NS_PER_S


@dataclass
class ControlInputLimits:
    """Freshness limits in seconds."""

    max_path_age_s: float = 1.0  # a plan older than this is stale -> brake
    max_odometry_age_s: float = 0.5  # odometry older than this is stale -> brake
    max_future_s: float = 0.5  # stamps further ahead of the clock than this are rejected


def input_problem(ego: EgoState | None, trajectory: Trajectory | None, now_ns: int,
                  limits: ControlInputLimits) -> str | None:
    """The reason not to track (brake instead), or None when both inputs are present and fresh."""
    if trajectory is None:
        return "no valid trajectory"
    if ego is None:
        return "no valid odometry"
    path_age_s = (now_ns - trajectory.stamp_ns) / NS_PER_S
    if path_age_s > limits.max_path_age_s:
        return f"trajectory is stale: {path_age_s:.2f} s old (limit {limits.max_path_age_s:.2f} s)"
    if -path_age_s > limits.max_future_s:
        return f"trajectory is stamped {-path_age_s:.2f} s in the future"
    odom_age_s = (now_ns - ego.stamp_ns) / NS_PER_S
    if odom_age_s > limits.max_odometry_age_s:
        return f"odometry is stale: {odom_age_s:.2f} s old (limit {limits.max_odometry_age_s:.2f} s)"
    if -odom_age_s > limits.max_future_s:
        return f"odometry is stamped {-odom_age_s:.2f} s in the future"
    return None
