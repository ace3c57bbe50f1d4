"""``/planning/trajectory`` (nav_msgs/Path in ``map``) <-> :class:`vtt_ros.scene.Trajectory`.

Each PoseStamped is stamped at plan time + k * dt (0.5 s for VTT's 12 waypoints), so speed is recoverable
from consecutive poses; the header stamp is the plan time (= the input BEV stamp).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import (
    AdapterError,
    check_frame,
    make_header,
    make_pose,
    stamp_to_ns,
    yaw_from_quaternion,
)
from msg_adapters.factory import MessageFactory
from vtt_ros.scene import Trajectory
from vtt_ros.units import NS_PER_S

MAX_POSES = 10_000


def trajectory_to_path(traj: Trajectory, factory: MessageFactory, frame_id: str = "map") -> Any:
    """Trajectory -> Path with per-pose stamps ``stamp_ns + t_s[k]``."""
    poses = []
    for t, (x, y), yaw in zip(traj.t_s, traj.xy_m, traj.yaw_rad, strict=True):
        header = make_header(factory, traj.stamp_ns + int(round(t * NS_PER_S)), frame_id)
        poses.append(factory.new("geometry_msgs/msg/PoseStamped", header=header, pose=make_pose(factory, x, y, yaw)))
    return factory.new("nav_msgs/msg/Path", header=make_header(factory, traj.stamp_ns, frame_id), poses=poses)


def trajectory_from_path(msg: Any, expected_frame: str | None = "map") -> Trajectory:
    """Path with increasing per-pose stamps -> Trajectory; speeds from consecutive poses (last repeats).

    Raises AdapterError for a wrong frame, fewer than 2 poses, too many poses, non-finite values or stamps
    that do not increase.
    """
    check_frame(msg.header, expected_frame, "trajectory")
    n = len(msg.poses)
    if n < 2 or n > MAX_POSES:
        raise AdapterError(f"trajectory: needs 2..{MAX_POSES} poses, got {n}")
    stamp_ns = stamp_to_ns(msg.header.stamp)
    t_s = np.array([(stamp_to_ns(p.header.stamp) - stamp_ns) / NS_PER_S for p in msg.poses])
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=np.float64)
    yaw = np.array([yaw_from_quaternion(p.pose.orientation) for p in msg.poses])
    if not (np.all(np.isfinite(xy)) and np.all(np.isfinite(yaw))):
        raise AdapterError("trajectory: NaN or infinite pose")
    dt = np.diff(t_s)
    if np.any(dt <= 0):
        raise AdapterError("trajectory: pose stamps must strictly increase (plan time + k * dt)")
    speed = np.hypot(*np.diff(xy, axis=0).T) / dt
    return Trajectory(stamp_ns, t_s, xy, yaw, np.append(speed, speed[-1]))
