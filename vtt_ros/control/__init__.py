"""Trajectory tracking for the VTT planner's 6 s Path: kinematic bicycle, reference resampling, LTV-MPC (OSQP).

ROS-free; ``vtt_ros.nodes.controller_node`` is the rclpy shell and ``msg_adapters.control`` the message side.
"""

from vtt_ros.control.bicycle import KinematicBicycle, curvature_from_steering, steering_from_curvature
from vtt_ros.control.command import ACTUATION_NAMES, CommandMode, ControlCommand
from vtt_ros.control.liveness import LivenessConfig, PlanLiveness
from vtt_ros.control.mpc import MpcConfig, MpcController
from vtt_ros.control.reference import Reference, resample
from vtt_ros.control.safety import ControlInputLimits, future_stamp_problem, input_problem

__all__ = [
    "ACTUATION_NAMES", "CommandMode", "ControlCommand", "ControlInputLimits", "KinematicBicycle", "LivenessConfig",
    "MpcConfig", "MpcController", "PlanLiveness", "Reference", "curvature_from_steering", "future_stamp_problem",
    "input_problem", "resample", "steering_from_curvature",
]
