"""controller_node as a real process over the SHM-only DDS profile: commands, no UDP, braking on stale or bad
paths, survival of malformed inputs, live parameters."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path as FsPath

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.srv import SetParameters
from ros_helpers import ClientNode, param_msg, read_params_file, spin_until, start_node, stop, udp_sockets_held
from sensor_msgs.msg import JointState

import msg_adapters as ma
from msg_adapters.control import command_from_msgs
from vtt_ros import topics
from vtt_ros.nodes.common import STREAM_QOS
from vtt_ros.nodes.controller_node import PARAMETERS, mpc_config_from_values
from vtt_ros.scene import EgoState, Trajectory

F = ma.RclpyFactory()
PARAMS_FILE = FsPath(__file__).resolve().parents[1] / "params" / "controller.yaml"
S = 1_000_000_000
SPEED_MPS = 10.0
BRAKE_MPS2 = 3.0  # params/controller.yaml brake_decel_mps2


class Harness(ClientNode):
    """The test side: publishes odometry + a straight 10 m/s plan at ~10 Hz, records the commands."""

    def __init__(self) -> None:
        super().__init__("controller_test_harness")
        n = self.node
        self.path_pub = n.create_publisher(Path, topics.TRAJECTORY.name, STREAM_QOS)
        self.odom_pub = n.create_publisher(Odometry, topics.ODOMETRY.name, STREAM_QOS)
        self.twists: list[TwistStamped] = []
        self.actuations: list[JointState] = []
        self.predicted: list[Path] = []
        n.create_subscription(TwistStamped, topics.CMD_TWIST.name, self.twists.append, STREAM_QOS)
        n.create_subscription(JointState, topics.ACTUATION.name, self.actuations.append, STREAM_QOS)
        n.create_subscription(Path, topics.PREDICTED_PATH.name, self.predicted.append, STREAM_QOS)
        self.set_params = n.create_client(SetParameters, "/controller_node/set_parameters")
        self.t0_ns = self.now_ns()

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def ego(self, stamp_ns: int) -> EgoState:
        """On the plan's line y = 0.2 m, at its position for this time."""
        return EgoState(stamp_ns, SPEED_MPS * (stamp_ns - self.t0_ns) / S, 0.2, 0.0, SPEED_MPS)

    def plan(self, stamp_ns: int) -> Path:
        t_s = 0.5 * np.arange(1, 13)
        x0 = SPEED_MPS * (stamp_ns - self.t0_ns) / S
        xy = np.column_stack([x0 + SPEED_MPS * t_s, np.zeros(12)])
        return ma.trajectory_to_path(Trajectory(stamp_ns, t_s, xy, np.zeros(12), np.full(12, SPEED_MPS)), F)

    def drive(self, seconds: float, path: bool = True) -> None:
        """Publish odometry (and the plan) every 0.1 s for ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            now = self.now_ns()
            self.odom_pub.publish(ma.ego_to_odometry(self.ego(now), F))
            if path:
                self.path_pub.publish(self.plan(now))
            spin_until(self.executor, lambda: False, 0.1)

    def drive_until_tracking(self, max_s: float, step_s: float = 0.3) -> bool:
        """Drive with fresh plans until the newest command tracks (no brake) or ``max_s`` passes; True if it does.

        The node's reaction is checked, not its latency: under CI load it can take a few cycles to run again."""
        deadline = time.monotonic() + max_s
        while time.monotonic() < deadline:
            self.drive(step_s)
            if self.latest().accel_mps2 > -1.0:
                return True
        return False

    def latest(self):
        """The newest (actuation, twist) pair with the same stamp, as a ControlCommand."""
        twists = {(t.header.stamp.sec, t.header.stamp.nanosec): t for t in self.twists}
        for act in reversed(self.actuations):
            twist = twists.get((act.header.stamp.sec, act.header.stamp.nanosec))
            if twist is not None:
                return command_from_msgs(act, twist)
        raise AssertionError("no paired command received")

    def call(self, request, timeout_s: float = 10.0):
        return super().call(self.set_params, request, timeout_s)


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    log = tmp_path_factory.mktemp("controller_node") / "controller_node.log"
    proc = start_node("vtt_ros.nodes.controller_node", {"max_path_age_s": 0.6}, log, PARAMS_FILE)
    harness = Harness()
    try:
        deadline = time.monotonic() + 20.0
        while not harness.predicted and time.monotonic() < deadline and proc.poll() is None:
            harness.drive(0.3)
        assert harness.predicted, f"controller_node tracked nothing; log:\n{log.read_text()}"
        yield proc, harness, log
    finally:
        harness.close()
        stop(proc)


def test_params_file_matches_declared_defaults_and_is_valid():
    params = read_params_file(PARAMS_FILE)
    defaults = {name: p.default for name, p in PARAMETERS.items()}
    assert params == defaults
    assert all(type(params[k]) is type(v) for k, v in defaults.items())  # 20.0 stays a double
    mpc_config_from_values(defaults)


def test_node_holds_no_udp_socket_and_tracks_the_plan(running):
    proc, harness, _ = running
    assert proc.poll() is None
    assert udp_sockets_held(proc.pid) == set() and udp_sockets_held(os.getpid()) == set()
    harness.drive(1.0)
    cmd = harness.latest()
    assert cmd.speed_mps == pytest.approx(SPEED_MPS, abs=0.5) and abs(cmd.accel_mps2) < 1.0
    assert cmd.steering_rad < 0.0  # 0.2 m left of the line: steer right
    assert harness.actuations[-1].header.frame_id == "base_link"
    assert len(harness.predicted[-1].poses) == 31 and harness.predicted[-1].header.frame_id == "map"


def test_commands_come_at_the_rate(running):
    _, harness, _ = running
    before = len(harness.actuations)
    harness.drive(1.0)
    assert 12 <= len(harness.actuations) - before <= 25  # 20 Hz


def test_stale_path_brakes_and_is_logged(running):
    _, harness, log = running
    old = harness.plan(harness.now_ns() - 5 * S)  # planned 5 s ago
    harness.path_pub.publish(old)
    harness.drive(0.5, path=False)
    cmd = harness.latest()
    assert cmd.accel_mps2 == pytest.approx(-BRAKE_MPS2) and cmd.speed_mps < SPEED_MPS
    assert harness.drive_until_tracking(5.0)  # fresh plans again: tracking
    assert "trajectory is stale" in log.read_text()


def test_malformed_inputs_do_not_crash_and_bad_paths_brake(running):
    proc, harness, log = running
    now = harness.now_ns()
    harness.odom_pub.publish(ma.ego_to_odometry(EgoState(now, math.nan, 0.0, 0.0, 5.0), F))
    wrong = harness.plan(now)
    wrong.header.frame_id = "odom"
    harness.path_pub.publish(wrong)
    spin_until(harness.executor, lambda: False, 0.3)
    assert harness.latest().accel_mps2 == pytest.approx(-BRAKE_MPS2)  # wrong frame: the plan is dropped
    huge = Path()
    huge.header = harness.plan(now).header
    pose = PoseStamped()
    pose.header = huge.header
    huge.poses = [pose] * 100_000
    harness.path_pub.publish(huge)
    spin_until(harness.executor, lambda: False, 1.0)
    assert proc.poll() is None
    assert harness.latest().accel_mps2 == pytest.approx(-BRAKE_MPS2)
    recovered = harness.drive_until_tracking(18.0)  # rclpy needs seconds under load to convert 100k poses
    assert proc.poll() is None and recovered
    text = log.read_text()
    for expected in ("NaN", "frame_id 'odom'", "100000", "braking"):
        assert expected in text, f"no warning about {expected!r} in:\n{text}"


def test_parameters_are_validated_and_take_effect_at_run_time(running):
    _, harness, _ = running
    result = harness.call(SetParameters.Request(parameters=[param_msg("limits.max_decel_mps2", 1.0)]))
    assert not result.results[0].successful and "brake_decel_mps2" in result.results[0].reason
    result = harness.call(SetParameters.Request(parameters=[param_msg("horizon_steps", 150), param_msg("dt_s", 0.5)]))
    assert not all(r.successful for r in result.results)
    result = harness.call(SetParameters.Request(parameters=[param_msg("horizon_steps", 50)]))
    assert result.results[0].successful
    harness.predicted.clear()
    harness.drive(0.5)
    assert harness.predicted and len(harness.predicted[-1].poses) == 51
