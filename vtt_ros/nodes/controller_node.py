"""controller_node: track the planner's Path with the LTV-MPC (thin rclpy shell; math in vtt_ros.control).

Subscribes ``/planning/trajectory`` (nav_msgs/Path in ``map``, poses stamped at plan time + k * 0.5 s) and
``/localization/odometry`` (nav_msgs/Odometry, ``map`` -> ``base_link``). Every ``1 / rate_hz`` s it publishes,
with the identical header (stamp = now, ``base_link``):

- ``/control/cmd_twist`` geometry_msgs/TwistStamped: ``linear.x`` target speed (m/s), ``angular.z`` yaw rate;
- ``/control/actuation`` sensor_msgs/JointState: ``name = [accel_mps2, steering_angle_rad, curvature_1pm]``,
  ``position`` = the values;
- ``/control/predicted_path`` nav_msgs/Path (``map``): the MPC prediction, for display (not when braking;
  only built while someone subscribes).

Safety: no / stale / malformed / future-stamped path, or no / stale odometry -> brake to a stop at
``brake_decel_mps2`` with the steering held (logged, throttled per reason). A malformed path also drops the
previous one. A solver failure reuses the previous solution shifted to now for ``fallback_max_s``, then brakes.
All parameters can change at run time; only ``horizon_steps`` rebuilds the QP, ``rate_hz`` restarts the timer.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

import msg_adapters as ma
from msg_adapters.control import command_to_actuation, command_to_twist
from vtt_ros import topics
from vtt_ros.control import CommandMode, ControlCommand, ControlInputLimits, MpcConfig, MpcController, input_problem
from vtt_ros.nodes.common import STREAM_QOS, WarningThrottle, create_output_publisher, guarded, qos_of, run_node
from vtt_ros.nodes.params import float_range, int_range
from vtt_ros.scene import EgoState, Trajectory

_MPC = MpcConfig()
_LIM = ControlInputLimits()
# name -> (default, description, range kwargs for ParameterDescriptor)
PARAMETERS: dict[str, tuple[Any, str, dict[str, Any]]] = {
    "rate_hz": (20.0, "control (publish) rate, Hz", float_range(1.0, 200.0)),
    "horizon_steps": (_MPC.horizon_steps, "MPC horizon, steps of dt_s (rebuilds the QP)", int_range(2, 200)),
    "dt_s": (_MPC.dt_s, "MPC step, s", float_range(0.01, 1.0)),
    "weights.lateral": (_MPC.weight_lateral, "lateral position error, 1/m^2", float_range(0.0, 1e4)),
    "weights.longitudinal": (_MPC.weight_longitudinal, "longitudinal position error, 1/m^2", float_range(0., 1e4)),
    "weights.yaw": (_MPC.weight_yaw, "yaw error, 1/rad^2", float_range(0.0, 1e4)),
    "weights.speed": (_MPC.weight_speed, "speed error, s^2/m^2", float_range(0.0, 1e4)),
    "weights.accel": (_MPC.weight_accel, "accel deviation from the reference, s^4/m^2", float_range(0.0, 1e4)),
    "weights.steer": (_MPC.weight_steer, "steering deviation from the reference, 1/rad^2", float_range(0., 1e4)),
    "weights.steer_rate": (_MPC.weight_steer_rate, "steering rate, s^2/rad^2", float_range(0.0, 1e4)),
    "weights.terminal_factor": (_MPC.terminal_factor, "state weights x this at the last step",
                                float_range(0.01, 100.0)),
    "limits.max_accel_mps2": (_MPC.max_accel_mps2, "largest acceleration, m/s^2", float_range(0.1, 10.0)),
    "limits.max_decel_mps2": (_MPC.max_decel_mps2, "largest deceleration (positive), m/s^2", float_range(0.1, 15.)),
    "limits.max_steer_rad": (_MPC.max_steer_rad, "largest front-wheel angle, rad", float_range(0.01, 1.2)),
    "limits.max_steer_rate_radps": (_MPC.max_steer_rate_radps, "largest steering rate, rad/s",
                                    float_range(0.01, 5.0)),
    "brake_decel_mps2": (_MPC.brake_decel_mps2, "deceleration of a safety stop, m/s^2 (<= max_decel)",
                         float_range(0.1, 15.0)),
    "fallback_max_s": (_MPC.fallback_max_s, "after a solver failure reuse the previous solution this long, s",
                       float_range(0.0, 5.0)),
    "max_path_age_s": (_LIM.max_path_age_s, "brake when the newest path is older than this, s",
                       float_range(0.05, 10.0)),
    "max_odometry_age_s": (_LIM.max_odometry_age_s, "brake when odometry is older than this, s",
                           float_range(0.01, 10.0)),
    "max_future_s": (_LIM.max_future_s, "reject stamps further ahead of the clock than this, s",
                     float_range(0.0, 10.0)),
    "solver.max_iter": (_MPC.max_iter, "OSQP iteration limit", int_range(1, 100000)),
    "solver.eps": (_MPC.eps, "OSQP eps_abs = eps_rel", float_range(1e-8, 1e-1)),
    "solver.time_limit_s": (_MPC.time_limit_s, "OSQP time limit per solve, s (0 = none)", float_range(0.0, 1.0)),
    "vehicle.wheelbase_m": (_MPC.wheelbase_m, "wheelbase, m", float_range(0.5, 10.0)),
    "map_frame": ("map", "fixed frame of path and odometry (REP 105)", {}),
    "base_frame": ("base_link", "ego frame (rear axle); frame of the commands", {}),
}
# parameter name -> MpcConfig field
_MPC_FIELDS = {
    "horizon_steps": "horizon_steps", "dt_s": "dt_s", "vehicle.wheelbase_m": "wheelbase_m",
    **{f"weights.{n}": f"weight_{n}" for n in ("lateral", "longitudinal", "yaw", "speed", "accel", "steer",
                                                 "steer_rate")},
    "weights.terminal_factor": "terminal_factor",
    **{f"limits.{n}": n for n in ("max_accel_mps2", "max_decel_mps2", "max_steer_rad", "max_steer_rate_radps")},
    "brake_decel_mps2": "brake_decel_mps2", "fallback_max_s": "fallback_max_s", "solver.max_iter": "max_iter",
    "solver.eps": "eps", "solver.time_limit_s": "time_limit_s",
}
assert set(_MPC_FIELDS.values()) == {f.name for f in fields(MpcConfig)}


def mpc_config_from_values(values: dict[str, Any]) -> MpcConfig:
    """MpcConfig from parameter values (raises ValueError with a reason when inconsistent)."""
    config = MpcConfig(**{field: values[name] for name, field in _MPC_FIELDS.items()})
    config.validate()
    return config


def limits_from_values(values: dict[str, Any]) -> ControlInputLimits:
    """ControlInputLimits from parameter values."""
    return ControlInputLimits(float(values["max_path_age_s"]), float(values["max_odometry_age_s"]),
                       float(values["max_future_s"]))


class ControllerNode(Node):
    """Keeps the newest path and odometry; publishes one command per timer tick."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("controller_node", **kwargs)
        for name, (default, description, ranges) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description, **ranges))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.factory = ma.RclpyFactory()
        self._warn = WarningThrottle(self)
        self.controller = MpcController(mpc_config_from_values(self._values()))
        self.limits = limits_from_values(self._values())
        self.trajectory: Trajectory | None = None
        self.ego: EgoState | None = None
        self.last_mode: CommandMode | None = None
        self.twist_pub = create_output_publisher(self, TwistStamped, topics.CMD_TWIST.name,
                                                 qos_of(topics.CMD_TWIST))
        self.actuation_pub = create_output_publisher(self, JointState, topics.ACTUATION.name,
                                                     qos_of(topics.ACTUATION))
        self.predicted_pub = create_output_publisher(self, Path, topics.PREDICTED_PATH.name,
                                                     qos_of(topics.PREDICTED_PATH))
        # a volatile subscription, as before (the plan is published latched for late-joining visualisers)
        self.create_subscription(Path, topics.TRAJECTORY.name, self.on_trajectory, STREAM_QOS)
        self.create_subscription(Odometry, topics.ODOMETRY.name, self.on_odometry, qos_of(topics.ODOMETRY))
        self.timer = self.create_timer(1.0 / self.param("rate_hz"), self.on_timer)

    # -- parameters ---------------------------------------------------------------------------------------
    def param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self, changes: list[Parameter] | None = None) -> dict[str, Any]:
        values = {name: self.param(name) for name in PARAMETERS}
        for p in changes or []:
            values[p.name] = p.value
        return values

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        unknown = [p.name for p in params if p.name not in PARAMETERS and not p.name.startswith("qos_overrides.")
                   and p.name != "use_sim_time"]
        if unknown:
            return SetParametersResult(successful=False, reason=f"unknown parameter(s) {unknown}")
        try:
            mpc_config_from_values(self._values(params))
        except (ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        values = self._values()
        self.controller.configure(mpc_config_from_values(values))
        self.limits = limits_from_values(values)
        if any(p.name == "rate_hz" for p in params):
            self.destroy_timer(self.timer)  # not cancel(): a cancelled ready timer raises in the executor
            self.timer = self.create_timer(1.0 / self.param("rate_hz"), self.on_timer)

    # -- inputs -------------------------------------------------------------------------------------------
    @guarded
    def on_trajectory(self, msg: Path) -> None:
        try:
            self.trajectory = ma.trajectory_from_path(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            self.trajectory = None  # the planner's newest intent is unknown: stop rather than follow an old one
            self._warn(f"trajectory rejected, braking: {err}", "trajectory rejected")

    @guarded
    def on_odometry(self, msg: Odometry) -> None:
        try:
            self.ego = ma.ego_from_odometry(msg, self.param("map_frame"), self.param("base_frame"))
        except ma.AdapterError as err:
            self._warn(f"odometry rejected: {err}", "odometry rejected")

    # -- output -------------------------------------------------------------------------------------------
    @guarded
    def on_timer(self) -> None:
        self.publish_command(self.compute(self.get_clock().now().nanoseconds))

    def compute(self, now_ns: int) -> ControlCommand:
        """The command for ``now_ns``: MPC when the inputs are usable, otherwise a logged brake."""
        problem = input_problem(self.ego, self.trajectory, now_ns, self.limits)
        if problem is None:
            try:
                cmd = self.controller.control(self.ego, self.trajectory, now_ns)
            except (ValueError, ArithmeticError) as err:  # never leave the actuators without a command
                cmd = self.controller.brake(self.ego, now_ns, f"controller error: {type(err).__name__}: {err}")
        else:
            cmd = self.controller.brake(self.ego, now_ns, problem)
        if cmd.mode is not CommandMode.TRACK:
            self._warn(f"{cmd.mode.value}: {cmd.reason}", f"{cmd.mode.value}:{cmd.reason.split(':')[0]}")
        elif self.last_mode not in (None, CommandMode.TRACK):
            self.get_logger().info("tracking the trajectory again")
        self.last_mode = cmd.mode
        return cmd

    def publish_command(self, cmd: ControlCommand) -> None:
        """Publish twist + actuation (same header) and the prediction."""
        if not cmd.is_finite():  # never publish NaN to the actuators
            cmd = self.controller.brake(None, cmd.stamp_ns, "non-finite command")
        base = self.param("base_frame")
        self.twist_pub.publish(command_to_twist(cmd, self.factory, base))
        self.actuation_pub.publish(command_to_actuation(cmd, self.factory, base))
        # display only: a ~40-pose Path costs more to build than the MPC solve, so only for a subscriber
        if len(cmd.predicted_states) >= 2 and self.predicted_pub.get_subscription_count():
            self.predicted_pub.publish(self._predicted_path(cmd))

    def _predicted_path(self, cmd: ControlCommand) -> Path:
        z = cmd.predicted_states
        t_s = np.arange(len(z)) * self.controller.config.dt_s
        traj = Trajectory(cmd.stamp_ns, t_s, z[:, :2], z[:, 2], z[:, 3])
        return ma.trajectory_to_path(traj, self.factory, self.param("map_frame"))


def main(args: list[str] | None = None) -> None:
    """Console-script / ``ros2 run vtt_ros controller_node`` entry point."""
    run_node(ControllerNode, args, __doc__ or "")


if __name__ == "__main__":
    main()
