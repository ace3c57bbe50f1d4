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


def future_stamp_problem(stamp_ns: int, now_ns: int, max_future_s: float) -> str | None:
    """Why a message stamped ``stamp_ns`` must be refused as coming from the future, or None.

    A clock at 0 (``use_sim_time`` before the first /clock) cannot judge and accepts everything."""
    ahead_s = (stamp_ns - now_ns) / NS_PER_S
    if now_ns > 0 and ahead_s > max_future_s:
        return f"stamped {ahead_s:.2f} s ahead of the clock (limit {max_future_s} s)"
    return None
