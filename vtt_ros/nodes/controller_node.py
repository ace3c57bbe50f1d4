"""controller_node: track the planner's Path with the LTV-MPC (thin rclpy shell; math in vtt_ros.control).

Subscribes ``/planning/trajectory`` (nav_msgs/Path in ``map``, poses stamped at plan time + k * 0.5 s) and
``/localization/odometry`` (nav_msgs/Odometry, ``map`` -> ``base_link``). Every ``1 / rate_hz`` s
(``lockstep: false``, live use) or once per received plan at the plan's stamp (``lockstep: true``: in step with
the planner, what replays use for identical results run after run) it publishes, with the identical header
(stamp = now, ``base_link``):

- ``/control/cmd_twist`` geometry_msgs/TwistStamped: ``linear.x`` target speed (m/s), ``angular.z`` yaw rate;
- ``/control/actuation`` sensor_msgs/JointState: ``name = [accel_mps2, steering_angle_rad, curvature_1pm]``,
  ``position`` = the values;
- ``/control/predicted_path`` nav_msgs/Path (``map``): the MPC prediction, for display (not when braking;
  only built while someone subscribes).

- ``/diagnostics`` diagnostic_msgs/DiagnosticArray ``vtt_ros/controller_node``: OK tracking, WARN fallback,
  ERROR braking with the reason (on every change of mode or reason, else once a second).

Safety: no / stale / malformed / future-stamped path, or no / stale odometry -> brake to a stop at
``brake_decel_mps2`` with the steering held, the target speed ramping down to 0 (logged, throttled per reason).
A malformed path also drops the previous one; a path or odometry stamped more than ``max_future_s`` ahead of the
clock is refused. A solver failure reuses the previous solution shifted to now for ``fallback_max_s``, then brakes.

Liveness (``lockstep: false``): when no plan arrived for ``plan_deadline_s`` (planner or bev_node dead, frozen or
starved) the controller brakes at once and stays stopped until ``resume_plans`` plans in a row came on time.
Time jumps: a jump of the ROS clock by more than ``time_jump_s`` (a bag replayed again or looped under
``use_sim_time``) drops the latched path, odometry, deadline and solver state, so the new timeline is tracked
as soon as its plans come.

All parameters can change at run time; only ``horizon_steps`` rebuilds the QP, ``rate_hz`` restarts the timer.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import TimeJump
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

import msg_adapters as ma
from msg_adapters.control import command_to_actuation, command_to_twist
from msg_adapters.diagnostics import ERROR, OK, WARN, Health, health_to_diagnostics
from vtt_ros import topics
from vtt_ros.control import (
    CommandMode,
    ControlCommand,
    ControlInputLimits,
    LivenessConfig,
    MpcConfig,
    MpcController,
    PlanLiveness,
    future_stamp_problem,
    input_problem,
)
from vtt_ros.nodes.common import (
    STREAM_QOS,
    WarningThrottle,
    create_output_publisher,
    guarded,
    on_clock_jump,
    qos_of,
    run_node,
    throttle_key,
)
from vtt_ros.nodes.params import (
    Param,
    ParameterTable,
    bound,
    check_choices,
    declare_table,
    read_config,
    table_values,
)
from vtt_ros.scene import EgoState, Trajectory
from vtt_ros.units import NS_PER_S

_MPC = MpcConfig()
_LIM = ControlInputLimits()
_LIVE = LivenessConfig()
DIAGNOSTICS_PERIOD_S = 1.0  # /diagnostics at least this often (and on every change of mode / reason)
_LEVEL = {CommandMode.TRACK: OK, CommandMode.FALLBACK: WARN, CommandMode.BRAKE: ERROR}
PARAMETERS: ParameterTable = {
    "lockstep": Param(False, "false: one command every 1/rate_hz s (live use); true: one command per received "
                      "plan, computed at the plan's stamp once odometry of that stamp is in - lock-step with the "
                      "planner, identical results run after run (replays)"),
    "rate_hz": Param(20.0, "lockstep=false: commands per second, Hz (a change restarts the timer)", (1.0, 200.0)),
    **bound(MpcConfig, {
        "horizon_steps": Param(_MPC.horizon_steps, "MPC horizon in steps of dt_s (horizon_steps * dt_s <= 20 s; "
                               "a change rebuilds the QP)", (2, 200)),
        "dt_s": Param(_MPC.dt_s, "MPC step, s; also the spacing of /control/predicted_path", (0.01, 1.0)),
        "weights.lateral": Param(_MPC.weight_lateral, "cost of lateral error to the path, 1/m^2",
                                 (0.0, 1e4), field="weight_lateral"),
        "weights.longitudinal": Param(_MPC.weight_longitudinal, "cost of position error along the path (being "
                                      "ahead of / behind the plan's timing), 1/m^2", (0.0, 1e4),
                                      field="weight_longitudinal"),
        "weights.yaw": Param(_MPC.weight_yaw, "cost of heading error, 1/rad^2", (0.0, 1e4), field="weight_yaw"),
        "weights.speed": Param(_MPC.weight_speed, "cost of speed error, s^2/m^2", (0.0, 1e4), field="weight_speed"),
        "weights.accel": Param(_MPC.weight_accel, "cost of acceleration away from the plan's, s^4/m^2 (accel, "
                               "steer, steer_rate: at least one > 0)", (0.0, 1e4), field="weight_accel"),
        "weights.steer": Param(_MPC.weight_steer, "cost of steering angle away from the plan's curvature, "
                               "1/rad^2", (0.0, 1e4), field="weight_steer"),
        "weights.steer_rate": Param(_MPC.weight_steer_rate, "cost of steering rate (smoothness), s^2/rad^2",
                                    (0.0, 1e4), field="weight_steer_rate"),
        "weights.terminal_factor": Param(_MPC.terminal_factor, "the state weights are multiplied by this at the "
                                         "last horizon step", (0.01, 100.0), field="terminal_factor"),
        "limits.max_accel_mps2": Param(_MPC.max_accel_mps2, "hard bound on commanded acceleration, m/s^2",
                                       (0.1, 10.0), field="max_accel_mps2"),
        "limits.max_decel_mps2": Param(_MPC.max_decel_mps2, "hard bound on commanded deceleration (positive), "
                                       "m/s^2; >= brake_decel_mps2", (0.1, 15.0), field="max_decel_mps2"),
        "limits.max_steer_rad": Param(_MPC.max_steer_rad, "hard bound on the front-wheel angle, rad (< pi/2)",
                                      (0.01, 1.2), field="max_steer_rad"),
        "limits.max_steer_rate_radps": Param(_MPC.max_steer_rate_radps, "hard bound on the steering rate, rad/s",
                                             (0.01, 5.0), field="max_steer_rate_radps"),
        "brake_decel_mps2": Param(_MPC.brake_decel_mps2, "deceleration of a safety stop (no / stale / bad input), "
                                  "m/s^2; <= limits.max_decel_mps2", (0.1, 15.0)),
        "fallback_max_s": Param(_MPC.fallback_max_s, "after a solver failure the previous solution, shifted to now, "
                                "is reused this long before braking, s", (0.0, 5.0)),
        "solver.max_iter": Param(_MPC.max_iter, "OSQP iteration limit per solve", (1, 100000), field="max_iter"),
        "solver.eps": Param(_MPC.eps, "OSQP eps_abs = eps_rel (smaller: more exact, slower)", (1e-8, 1e-1),
                            field="eps"),
        "solver.time_limit_s": Param(_MPC.time_limit_s, "OSQP wall-time limit per solve, s (0 = none); a solve "
                                     "that hits it counts as a failure", (0.0, 1.0), field="time_limit_s"),
        "vehicle.wheelbase_m": Param(_MPC.wheelbase_m, "rear axle to front axle of the bicycle model, m",
                                     (0.5, 10.0), field="wheelbase_m"),
    }),
    **bound(ControlInputLimits, {
        "max_path_age_s": Param(_LIM.max_path_age_s, "brake when the newest path is older than this (node "
                                "clock), s", (0.05, 10.0)),
        "max_odometry_age_s": Param(_LIM.max_odometry_age_s, "brake when the newest odometry is older than "
                                    "this, s", (0.01, 10.0)),
        "max_future_s": Param(_LIM.max_future_s, "a path or odometry stamped further ahead of the clock than "
                              "this is refused (and the car brakes), s", (0.0, 10.0)),
    }),
    **bound(LivenessConfig, {
        "plan_deadline_s": Param(_LIVE.plan_deadline_s, "lockstep=false: brake at once when no plan arrived for "
                                 "this long (node clock; planner at 10 Hz: 2.5 periods), s", (0.02, 10.0)),
        "resume_plans": Param(_LIVE.resume_plans, "after a missed plan deadline, track again once this many plans "
                              "in a row came on time", (1, 100)),
    }),
    "time_jump_s": Param(1.0, "a jump of the ROS clock (use_sim_time) by more than this, either way, resets the "
                         "latched path, odometry, deadline and solver state, s (read at start-up)", (0.01, 3600.0)),
    "map_frame": Param("map", "fixed frame path and odometry must be in (REP 105); the predicted path's frame"),
    "base_frame": Param("base_link", "ego frame (rear axle): odometry child frame and frame of the commands"),
}


def mpc_config_from_values(values: dict[str, Any]) -> MpcConfig:
    """MpcConfig from parameter values (raises ValueError with a reason when inconsistent)."""
    return read_config(MpcConfig, PARAMETERS, values)


def limits_from_values(values: dict[str, Any]) -> ControlInputLimits:
    """ControlInputLimits from parameter values."""
    return read_config(ControlInputLimits, PARAMETERS, values)


def liveness_from_values(values: dict[str, Any]) -> LivenessConfig:
    """LivenessConfig from parameter values (raises ValueError when invalid)."""
    config = read_config(LivenessConfig, PARAMETERS, values)
    config.validate()
    return config


class ControllerNode(Node):
    """Keeps the newest path and odometry; publishes one command per timer tick."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("controller_node", **kwargs)
        declare_table(self, PARAMETERS)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.factory = ma.RclpyFactory()
        self._warn = WarningThrottle(self)
        self.controller = MpcController(mpc_config_from_values(self._values()))
        self.limits = limits_from_values(self._values())
        self.liveness = PlanLiveness(liveness_from_values(self._values()))
        self.trajectory: Trajectory | None = None
        self.ego: EgoState | None = None
        self.last_mode: CommandMode | None = None
        self.twist_pub = create_output_publisher(self, TwistStamped, topics.CMD_TWIST.name,
                                                 qos_of(topics.CMD_TWIST))
        self.actuation_pub = create_output_publisher(self, JointState, topics.ACTUATION.name,
                                                     qos_of(topics.ACTUATION))
        self.predicted_pub = create_output_publisher(self, Path, topics.PREDICTED_PATH.name,
                                                     qos_of(topics.PREDICTED_PATH))
        self.diag_pub = create_output_publisher(self, DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name,
                                                qos_of(topics.DIAGNOSTICS_TOPIC))
        self._last_health: tuple[int, str] | None = None
        self._last_health_ns = 0
        self.commands_published = 0
        self.brakes_published = 0
        self.time_jumps = 0
        # set by the clock's jump callback (it runs in the /clock subscription, maybe on another executor
        # thread); the next callback of this node drops the latched state
        self._time_jumped = False
        self._jump_handle = on_clock_jump(self, self.param("time_jump_s"), self._on_time_jump)
        # a volatile subscription, as before (the plan is published latched for late-joining visualisers)
        self.create_subscription(Path, topics.TRAJECTORY.name, self.on_trajectory, STREAM_QOS)
        self.create_subscription(Odometry, topics.ODOMETRY.name, self.on_odometry, qos_of(topics.ODOMETRY))
        self._pending_plan_stamp_ns: int | None = None  # lockstep: a plan waiting for its odometry
        self.timer = self._command_timer()

    def _command_timer(self) -> Any:
        """The rate_hz timer; None with lockstep (each plan is answered instead)."""
        if self.param("lockstep"):
            return None
        return self.create_timer(1.0 / self.param("rate_hz"), self.on_timer)

    # -- parameters ---------------------------------------------------------------------------------------
    def param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self, changes: list[Parameter] | None = None) -> dict[str, Any]:
        return table_values(self, PARAMETERS, changes)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            values = self._values(params)
            check_choices(PARAMETERS, values)
            mpc_config_from_values(values)
            limits_from_values(values)
            liveness_from_values(values)
        except (ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        values = self._values()
        self.controller.configure(mpc_config_from_values(values))
        self.limits = limits_from_values(values)
        self.liveness.config = liveness_from_values(values)
        if any(p.name in ("rate_hz", "lockstep") for p in params):
            if self.timer is not None:
                self.destroy_timer(self.timer)  # not cancel(): a cancelled ready timer raises in the executor
            self.timer = self._command_timer()

    # -- time jumps ---------------------------------------------------------------------------------------
    def _on_time_jump(self, jump: TimeJump) -> None:
        self._time_jumped = True

    def _reset_if_time_jumped(self) -> None:
        """After a clock jump: forget path, odometry, deadline and solver state (they belong to the old time)."""
        if not self._time_jumped:
            return
        self._time_jumped = False
        self.time_jumps += 1
        self.trajectory = self.ego = self._pending_plan_stamp_ns = None
        self.liveness.reset()
        self.controller.reset()
        self.get_logger().warning("the clock jumped: path, odometry and solver state reset")

    # -- inputs -------------------------------------------------------------------------------------------
    @guarded
    def on_trajectory(self, msg: Path) -> None:
        self._reset_if_time_jumped()
        now_ns = self.get_clock().now().nanoseconds
        try:
            trajectory = ma.trajectory_from_path(msg, self.param("map_frame"))
            problem = future_stamp_problem(trajectory.stamp_ns, now_ns, self.limits.max_future_s)
            if problem:
                raise ma.AdapterError(f"trajectory {problem}")
            self.trajectory = trajectory
        except ma.AdapterError as err:
            self.trajectory = None  # the planner's newest intent is unknown: stop rather than follow an old one
            self._warn(f"trajectory rejected, braking: {err}", "trajectory rejected")
            if self.param("lockstep"):
                self.publish_command(self.compute(now_ns))
            return
        self.liveness.received(now_ns)
        if self.param("lockstep"):
            self._pending_plan_stamp_ns = self.trajectory.stamp_ns
            self._answer_pending_plan()

    def _answer_pending_plan(self) -> None:
        """lockstep: the command for the pending plan, at the plan's stamp, once odometry has caught up
        with it (plan and odometry arrive on different topics, in either order)."""
        stamp = self._pending_plan_stamp_ns
        if stamp is None or self.ego is None or self.ego.stamp_ns < stamp:
            return
        self._pending_plan_stamp_ns = None
        self.publish_command(self.compute(stamp))

    @guarded
    def on_odometry(self, msg: Odometry) -> None:
        self._reset_if_time_jumped()
        try:
            ego = ma.ego_from_odometry(msg, self.param("map_frame"), self.param("base_frame"))
            problem = future_stamp_problem(ego.stamp_ns, self.get_clock().now().nanoseconds,
                                           self.limits.max_future_s)
            if problem:
                raise ma.AdapterError(f"odometry {problem}")
            self.ego = ego
        except ma.AdapterError as err:
            self._warn(f"odometry rejected: {err}", "odometry rejected")
            return
        self._answer_pending_plan()

    # -- output -------------------------------------------------------------------------------------------
    @guarded
    def on_timer(self) -> None:
        self._reset_if_time_jumped()
        now_ns = self.get_clock().now().nanoseconds
        self.publish_command(self.compute(now_ns, deadline=True))

    def compute(self, now_ns: int, deadline: bool = False) -> ControlCommand:
        """The command for ``now_ns``: MPC when the inputs are usable, otherwise a logged brake.

        ``deadline``: also brake when plans stopped coming (timer mode; lockstep answers plans instead)."""
        problem = input_problem(self.ego, self.trajectory, now_ns, self.limits)
        if deadline:
            problem = self.liveness.problem(now_ns) or problem
        if problem is None:
            try:
                cmd = self.controller.control(self.ego, self.trajectory, now_ns)
            except (ValueError, ArithmeticError) as err:  # never leave the actuators without a command
                cmd = self.controller.brake(self.ego, now_ns, f"controller error: {type(err).__name__}: {err}")
        else:
            cmd = self.controller.brake(self.ego, now_ns, problem)
        if cmd.mode is not CommandMode.TRACK:
            self._warn(f"{cmd.mode.value}: {cmd.reason}", f"{cmd.mode.value}:{cmd.reason.split(':')[0]}")
            # the vehicle's safety rests on this line: say it once per event too, not only every 2 s
            if cmd.reason.startswith("plan deadline missed: no plan") and self.last_mode is CommandMode.TRACK:
                self.get_logger().error(f"braking: {cmd.reason}")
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
        self.commands_published += 1
        self.brakes_published += cmd.mode is CommandMode.BRAKE
        self._publish_health(cmd)
        # display only: a ~40-pose Path costs more to build than the MPC solve, so only for a subscriber
        if len(cmd.predicted_states) >= 2 and self.predicted_pub.get_subscription_count():
            self.predicted_pub.publish(self._predicted_path(cmd))

    def _publish_health(self, cmd: ControlCommand) -> None:
        """/diagnostics on a change of mode or reason kind, else every DIAGNOSTICS_PERIOD_S (wall clock)."""
        level = _LEVEL[cmd.mode]
        message = "tracking" if cmd.mode is CommandMode.TRACK else f"{cmd.mode.value}: {cmd.reason}"
        kind = (level, throttle_key(message))
        now = time.monotonic_ns()
        if kind == self._last_health and now - self._last_health_ns < DIAGNOSTICS_PERIOD_S * NS_PER_S:
            return
        self._last_health, self._last_health_ns = kind, now
        silent_s = self.liveness.silent_s(cmd.stamp_ns)
        values = {"mode": cmd.mode.value, "commands": str(self.commands_published),
                  "brakes": str(self.brakes_published), "deadline_misses": str(self.liveness.deadline_misses),
                  "time_jumps": str(self.time_jumps),
                  "since_last_plan_s": "none" if silent_s is None else f"{silent_s:.3f}",
                  "speed_mps": f"{cmd.speed_mps:.2f}", "accel_mps2": f"{cmd.accel_mps2:.2f}"}
        report = Health("vtt_ros/controller_node", level, message, values)
        self.diag_pub.publish(health_to_diagnostics([report], cmd.stamp_ns, self.factory))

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
