"""The controller's output, ROS-free (``msg_adapters.control`` turns it into messages).

Published by controller_node as two standard messages, both stamped at the control time in ``base_link``:

- ``/control/cmd_twist`` geometry_msgs/TwistStamped: ``linear.x`` = target speed (m/s) one MPC step ahead,
  ``angular.z`` = yaw rate (rad/s) = target speed * curvature;
- ``/control/actuation`` sensor_msgs/JointState: ``name = [accel_mps2, steering_angle_rad, curvature_1pm]``,
  ``position`` = their values (velocity / effort empty).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

ACTUATION_NAMES = ("accel_mps2", "steering_angle_rad", "curvature_1pm")


class CommandMode(enum.Enum):
    """Where a command came from."""

    TRACK = "track"  # fresh MPC solution
    FALLBACK = "fallback"  # the solver failed: previous solution, shifted to now
    BRAKE = "brake"  # no usable path / odometry / solution: brake to a stop, steering held


@dataclass
class ControlCommand:
    """One control command at ``stamp_ns``.

    ``predicted_states [N+1, 4]`` (x, y, yaw, v in ``map``) is the MPC prediction (empty when braking).
    """

    stamp_ns: int
    accel_mps2: float
    steering_rad: float
    curvature_1pm: float
    speed_mps: float  # target speed one MPC step ahead
    yaw_rate_radps: float
    mode: CommandMode = CommandMode.TRACK
    solver_status: str = ""
    solve_time_s: float = 0.0
    reason: str = ""  # why a FALLBACK / BRAKE command was issued
    predicted_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    def is_finite(self) -> bool:
        """True when every published number is finite."""
        values = (self.accel_mps2, self.steering_rad, self.curvature_1pm, self.speed_mps, self.yaw_rate_radps)
        return bool(np.all(np.isfinite(values)))
