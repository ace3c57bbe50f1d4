"""``/localization/odometry`` (nav_msgs/Odometry) <-> :class:`vtt_ros.scene.EgoState`.

Pose of ``base_link`` (rear axle) in ``map``; twist in ``base_link`` (REP 105): ``linear.x`` is the speed,
``angular.z`` the yaw rate.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import (
    AdapterError,
    check_frame,
    check_unit_quaternion,
    make_header,
    make_pose,
    stamp_to_ns,
    yaw_from_quaternion,
)
from msg_adapters.factory import MessageFactory
from vtt_ros.scene import EgoState
from vtt_ros.topics import ODOMETRY


def ego_from_odometry(msg: Any, expected_frame: str | None = "map",
                      expected_child_frame: str | None = "base_link") -> EgoState:
    """Convert Odometry to EgoState; raises AdapterError on wrong frames or non-finite values."""
    check_frame(msg.header, expected_frame, ODOMETRY.name)
    if expected_child_frame is not None and msg.child_frame_id != expected_child_frame:
        raise AdapterError(f"/localization/odometry: child_frame_id '{msg.child_frame_id}' is not "
                           f"'{expected_child_frame}'")
    pose, twist = msg.pose.pose, msg.twist.twist
    check_unit_quaternion(pose.orientation, "/localization/odometry")
    ego = EgoState(
        stamp_ns=stamp_to_ns(msg.header.stamp), x_m=float(pose.position.x), y_m=float(pose.position.y),
        yaw_rad=yaw_from_quaternion(pose.orientation), speed_mps=float(twist.linear.x),
        yaw_rate_radps=float(twist.angular.z))
    if not ego.is_finite():
        raise AdapterError("/localization/odometry: pose or twist contains NaN or infinite values")
    return ego


def ego_to_odometry(ego: EgoState, factory: MessageFactory, frame_id: str = "map",
                    child_frame_id: str = "base_link") -> Any:
    """Convert EgoState to Odometry (covariances left zero)."""
    linear = factory.new("geometry_msgs/msg/Vector3", x=float(ego.speed_mps), y=0.0, z=0.0)
    angular = factory.new("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=float(ego.yaw_rate_radps))
    twist = factory.new("geometry_msgs/msg/Twist", linear=linear, angular=angular)
    zeros = np.zeros(36, dtype=np.float64)
    return factory.new(
        "nav_msgs/msg/Odometry", header=make_header(factory, ego.stamp_ns, frame_id), child_frame_id=child_frame_id,
        pose=factory.new("geometry_msgs/msg/PoseWithCovariance",
                         pose=make_pose(factory, ego.x_m, ego.y_m, ego.yaw_rad), covariance=zeros.copy()),
        twist=factory.new("geometry_msgs/msg/TwistWithCovariance", twist=twist, covariance=zeros.copy()))
