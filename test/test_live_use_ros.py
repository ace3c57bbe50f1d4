"""Live use out of the box: the three nodes started with no parameters (only use_sim_time) and `vtt-play --clock`
give a plain rclpy subscriber plans from the shipped network, cost maps and commands; a BEV geometry that does
not match the checkpoint is refused loudly (no plan, ERROR in /diagnostics saying what to set), never a silent
fallback."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import node_env, popen_node, spin_until, start_node, stop
from sensor_msgs.msg import Image, JointState
from test_planner_node_ros import frame

from msg_adapters.diagnostics import ERROR, diagnostics_to_health
from vtt_ros import topics
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "lane_change"


class Listener:
    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("live_use_listener", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.plans, self.costs, self.twists, self.diags = [], [], [], []
        self.node.create_subscription(PathMsg, topics.TRAJECTORY.name, self.plans.append, 100)
        self.node.create_subscription(OccupancyGrid, topics.COST_MAP_AGGREGATED.name, self.costs.append, LATCHED_QOS)
        self.node.create_subscription(TwistStamped, topics.CMD_TWIST.name, self.twists.append, 100)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name, self.diags.append, 100)

    def planner_reports(self) -> list:
        return [h for d in self.diags for h in diagnostics_to_health(d) if h.name == "vtt_ros/planner_node"]

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def listener():
    client = Listener()
    yield client
    client.close()


def test_three_nodes_without_parameters_and_vtt_play_give_plans_from_the_shipped_network(listener, tmp_path):
    nodes = [start_node(f"vtt_ros.nodes.{name}", {"use_sim_time": "true"}, tmp_path / f"{name}.log")
             for name in ("bev_node", "planner_node", "controller_node")]
    player = None
    try:
        ready = spin_until(listener.ex, lambda: listener.node.count_subscribers(topics.BEV.name) > 0
                           and listener.node.count_subscribers(topics.ODOMETRY.name) >= 2, 90.0)
        assert ready, "the nodes did not subscribe: " + (tmp_path / "planner_node.log").read_text()
        player = popen_node([sys.executable, "-m", "vtt_ros.harness.play", str(BAG), "--clock", "--quiet",
                                   "--rate", "1.0", "--wait-for-subscribers", "30"], env=node_env(),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        got_all = spin_until(listener.ex, lambda: len(listener.plans) >= 10 and listener.costs
                             and len(listener.twists) >= 10, 60.0)
        logs = {p.name: p.read_text() for p in tmp_path.glob("*.log")}
        assert got_all, f"plans {len(listener.plans)}, cost maps {len(listener.costs)}, " \
                        f"commands {len(listener.twists)}; logs: {logs}"
        reports = listener.planner_reports()
        assert reports and reports[-1].values["backend"] == "torch:vtt"  # the shipped network, not a fallback
        # No error but the BEV watchdog's: a frame late by a few tens of ms on a loaded machine is the
        # watchdog doing its job (its own test: test_planner_node_watchdog_ros), not the network failing.
        errors = [h.message for h in reports if h.level == ERROR]
        assert all("no BEV frame for" in m for m in errors), errors
        assert any(t.twist.linear.x > 1.0 for t in listener.twists)  # it drives
    finally:
        if player is not None:
            player.kill()
            player.wait()
        for proc in nodes:
            stop(proc)


def last_planner_report(listener, log_path):
    """Publish BEV frames until planner_node reports on /diagnostics (at most 60 s); its newest report."""
    images = listener.node.create_publisher(Image, topics.BEV.name, STREAM_QOS)
    states = listener.node.create_publisher(JointState, topics.BEV_STATES.name, STREAM_QOS)
    deadline = time.monotonic() + 60.0
    while not listener.planner_reports() and time.monotonic() < deadline:
        image, state = frame(time.time_ns())
        images.publish(image)
        states.publish(state)
        spin_until(listener.ex, lambda: bool(listener.planner_reports()), 0.5)
    reports = listener.planner_reports()
    assert reports, log_path.read_text()
    return reports[-1]


def test_a_geometry_that_does_not_match_the_checkpoint_is_refused_with_what_to_set(listener, tmp_path):
    planner = start_node("vtt_ros.nodes.planner_node", {}, tmp_path / "planner.log", ROOT / "params" / "bev_paper.yaml")
    try:
        report = last_planner_report(listener, tmp_path / "planner.log")
        assert report.level == ERROR and report.values["backend"] == "none"
        assert "expects another BEV geometry" in report.message and "bev_fast.yaml" in report.message
        assert listener.plans == []  # refusing means no plan: the controller brakes on its deadline
        assert "not planning" in (tmp_path / "planner.log").read_text()
    finally:
        stop(planner)


def test_a_checkpoint_needing_an_input_the_bev_lacks_is_refused_with_what_to_set(listener, tmp_path):
    """A model trained with the speed-limit channel (as the shipped one), the nodes with the channel turned off
    (params/bev_no_speed_limits.yaml): refused, the reason in the log and /diagnostics."""
    from vtt_ros.bev import STATE_NAMES, bev_preset
    from vtt_ros.model.config import ModelConfig
    from vtt_ros.model.factory import build_model
    from vtt_ros.train.checkpoint import save_checkpoint

    limits = bev_preset("fast_limits")
    cfg = ModelConfig.from_bev_config(limits, "tiny", state_names=STATE_NAMES)
    save_checkpoint(tmp_path / "limits.pt", build_model(cfg), cfg, limits, {})
    planner = start_node("vtt_ros.nodes.planner_node", {"checkpoint": str(tmp_path / "limits.pt")},
                         tmp_path / "planner.log", ROOT / "params" / "bev_no_speed_limits.yaml")
    try:
        report = last_planner_report(listener, tmp_path / "planner.log")
        assert report.level == ERROR and report.values["backend"] == "none"
        assert "needs BEV channel(s) ['speed_limits']" in report.message
        assert "speed_limit_channel: true" in report.message
        assert listener.plans == []
        assert "speed_limits" in (tmp_path / "planner.log").read_text()
    finally:
        stop(planner)
