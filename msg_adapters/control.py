"""controller_node outputs <-> :class:`vtt_ros.control.command.ControlCommand`.

Two standard messages with the **identical header** (stamp = control time, ``frame_id`` = ``base_link``):

- ``/control/cmd_twist`` geometry_msgs/TwistStamped: ``twist.linear.x`` = target speed (m/s, one MPC step
  ahead), ``twist.angular.z`` = yaw rate (rad/s) = target speed * curvature; all other components 0;
- ``/control/actuation`` sensor_msgs/JointState: ``name = ["accel_mps2", "steering_angle_rad", "curvature_1pm"]``
  (:data:`~vtt_ros.control.command.ACTUATION_NAMES`), ``position`` = the values; velocity / effort empty.

The command mode (track / fallback / brake) is not on the wire; the node logs it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msg_adapters.common import AdapterError, make_header, stamp_to_ns
from msg_adapters.factory import MessageFactory
from vtt_ros.control.command import ACTUATION_NAMES, ControlCommand


def command_to_twist(cmd: ControlCommand, factory: MessageFactory, frame_id: str = "base_link") -> Any:
    """ControlCommand -> geometry_msgs/TwistStamped (linear.x speed, angular.z yaw rate)."""
    linear = factory.new("geometry_msgs/msg/Vector3", x=float(cmd.speed_mps), y=0.0, z=0.0)
    angular = factory.new("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=float(cmd.yaw_rate_radps))
    return factory.new("geometry_msgs/msg/TwistStamped", header=make_header(factory, cmd.stamp_ns, frame_id),
                       twist=factory.new("geometry_msgs/msg/Twist", linear=linear, angular=angular))


def command_to_actuation(cmd: ControlCommand, factory: MessageFactory, frame_id: str = "base_link") -> Any:
    """ControlCommand -> sensor_msgs/JointState named ACTUATION_NAMES."""
    position = np.array([cmd.accel_mps2, cmd.steering_rad, cmd.curvature_1pm], dtype=np.float64)
    return factory.new("sensor_msgs/msg/JointState", header=make_header(factory, cmd.stamp_ns, frame_id),
                       name=list(ACTUATION_NAMES), position=position)


def command_from_msgs(actuation: Any, twist: Any | None = None) -> ControlCommand:
    """JointState (+ optional TwistStamped) -> ControlCommand; without the twist the speed / yaw rate are NaN.

    Raises AdapterError for missing names, a length mismatch, non-finite values or twists of another stamp.
    """
    names, values = list(actuation.name), np.asarray(actuation.position, dtype=np.float64)
    if len(names) != len(values):
        raise AdapterError(f"/control/actuation: {len(names)} names but {len(values)} values")
    missing = [n for n in ACTUATION_NAMES if n not in names]
    if missing:
        raise AdapterError(f"/control/actuation: missing {missing}")
    accel, steer, curvature = (float(values[names.index(n)]) for n in ACTUATION_NAMES)
    stamp_ns = stamp_to_ns(actuation.header.stamp)
    speed = yaw_rate = float("nan")
    if twist is not None:
        if stamp_to_ns(twist.header.stamp) != stamp_ns:
            raise AdapterError("/control/cmd_twist: stamp differs from /control/actuation")
        speed, yaw_rate = float(twist.twist.linear.x), float(twist.twist.angular.z)
    cmd = ControlCommand(stamp_ns, accel, steer, curvature, speed, yaw_rate)
    if not np.all(np.isfinite([accel, steer, curvature])) or (twist is not None and not cmd.is_finite()):
        raise AdapterError("/control: NaN or infinite command")
    return cmd
