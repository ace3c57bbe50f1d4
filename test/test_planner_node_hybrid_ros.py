"""planner_node with the hybrid backend (the default) as a process: it reads the map, route and objects, publishes
/planning/candidates and the winner's term scores in /diagnostics, and stops behind a standing car (no safe stop)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import spin_until, start_node, stop
from sensor_msgs.msg import Image, JointState
from test_planner_node_ros import ROOT, frame
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from msg_adapters.diagnostics import diagnostics_to_health
from vtt_ros import topics
from vtt_ros.bev import bev_preset
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS
from vtt_ros.scene import Lane, LaneMap, ObjectsFrame, ObjectState, Route
from vtt_ros.train.checkpoint import save_checkpoint

F = ma.RclpyFactory()
# the ego of test_planner_node_ros.frame: (50, 20) heading north at 8 m/s, on this lane
ROAD = LaneMap(lanes=[Lane(1, np.array([[50.0, -100.0], [50.0, 300.0]]), width_m=3.5, speed_limit_mps=10.0)])
ROUTE = Route(0, np.array([[50.0, 0.0], [50.0, 300.0]]))


class HybridClient:
    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("hybrid_test_client", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        n = self.node
        self.bev_pub = n.create_publisher(Image, topics.BEV.name, STREAM_QOS)
        self.states_pub = n.create_publisher(JointState, topics.BEV_STATES.name, STREAM_QOS)
        self.map_pub = n.create_publisher(MarkerArray, topics.MAP.name, LATCHED_QOS)
        self.route_pub = n.create_publisher(Path, topics.ROUTE.name, LATCHED_QOS)
        self.objects_pub = n.create_publisher(MarkerArray, topics.OBJECTS.name, STREAM_QOS)
        self.paths, self.candidates, self.diags = [], [], []
        deep = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        n.create_subscription(Path, topics.TRAJECTORY.name, self.paths.append, deep)
        n.create_subscription(MarkerArray, topics.CANDIDATES.name, self.candidates.append, 20)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name, self.diags.append, 20)

    def plan(self, stamp_ns: int, objects: ObjectsFrame | None = None, timeout_s: float = 20.0) -> Path:
        self.objects_pub.publish(ma.objects_to_markers(objects or ObjectsFrame(stamp_ns), F))
        spin_until(self.ex, lambda: False, 0.05)
        image, states = frame(stamp_ns, ROAD)
        self.bev_pub.publish(image)
        self.states_pub.publish(states)
        assert spin_until(self.ex, lambda: any(ma.stamp_to_ns(p.header.stamp) == stamp_ns for p in self.paths),
                          timeout_s), f"no plan for {stamp_ns}"
        return next(p for p in self.paths if ma.stamp_to_ns(p.header.stamp) == stamp_ns)

    def report_for(self, stamp_ns: int) -> dict[str, str]:
        spin_until(self.ex, lambda: any(self._values(d).get("plan_stamp_ns") == str(stamp_ns) for d in self.diags),
                   5.0)
        return next(v for v in map(self._values, self.diags) if v.get("plan_stamp_ns") == str(stamp_ns))

    @staticmethod
    def _values(msg: DiagnosticArray) -> dict[str, str]:
        return diagnostics_to_health(msg)[0].values

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture(scope="module")
def hybrid(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hybrid")
    cfg = ModelConfig.from_bev_config(bev_preset("fast"), "tiny")
    save_checkpoint(tmp / "tiny.pt", build_model(cfg), cfg, bev_preset("fast"), {"data_hash": "test"})
    proc = start_node("vtt_ros.nodes.planner_node", {"checkpoint": str(tmp / "tiny.pt"), "num_threads": 1,
                                                     "input_queue_depth": 10, "liveness.frame_deadline_s": 0.0},
                      tmp / "planner.log", ROOT / "params" / "bev_fast.yaml")
    client = HybridClient()
    try:
        client.map_pub.publish(ma.lane_map_to_markers(ROAD, 10**9, F))
        client.route_pub.publish(ma.route_to_path(ROUTE, F))
        deadline = time.monotonic() + 40
        while not client.paths and time.monotonic() < deadline:
            image, states = frame(10**9, ROAD)
            client.bev_pub.publish(image)
            client.states_pub.publish(states)
            spin_until(client.ex, lambda: bool(client.paths), 1.0)
        assert client.paths, f"planner_node never answered; log:\n{(tmp / 'planner.log').read_text()}"
        yield proc, client, tmp / "planner.log"
    finally:
        client.close()
        stop(proc)


def _speeds(path: Path) -> np.ndarray:
    plan = ma.trajectory_from_path(path)
    return plan.speed_mps, plan.xy_m


def test_candidates_and_winner_scores_are_published(hybrid):
    _proc, client, _log = hybrid
    stamp = 2 * 10**9
    client.plan(stamp)
    assert spin_until(client.ex, lambda: any(
        ma.stamp_to_ns(m.markers[-1].header.stamp) == stamp for m in client.candidates if m.markers), 5.0)
    msg = next(m for m in client.candidates if m.markers and ma.stamp_to_ns(m.markers[-1].header.stamp) == stamp)
    proposals = ma.candidates_from_markers(msg)
    assert len(proposals) >= 5
    winners = [p for p in proposals if p["winner"]]
    assert len(winners) == 1 and winners[0]["admissible"]
    assert winners[0]["scores"]["total"] == max(p["scores"]["total"] for p in proposals if p["admissible"])
    assert {"progress", "ttc", "comfort", "learned_cost", "total"} <= set(winners[0]["scores"])
    report = client.report_for(stamp)
    assert report["safe_stop"] == "false" and report["backend"].startswith("torch:")
    assert float(report["winner.total"]) == pytest.approx(winners[0]["scores"]["total"], abs=1e-3)
    assert report["winner"].replace(";", ",").replace("=", ":") == winners[0]["label"]


def test_a_standing_car_ahead_makes_it_stop_behind_without_a_safe_stop(hybrid):
    _proc, client, _log = hybrid
    stamp = 3 * 10**9
    car = ObjectState(7, "car", 50.0, 45.0, math.pi / 2, 4.5, 1.9, speed_mps=0.0)  # 25 m ahead, in the lane
    path = client.plan(stamp, ObjectsFrame(stamp, [car]))
    speeds, xy = _speeds(path)
    assert speeds[-1] < 0.5, f"does not stop: {speeds}"
    rear_of_car_y = 45.0 - 4.5 / 2
    assert xy[:, 1].max() < rear_of_car_y - 1.0  # the front of the ego stays behind the car (rear axle + ~3.8 m)
    report = client.report_for(stamp)
    assert report["safe_stop"] == "false"  # stopping for a car is driving, not a fallback
    # the car leaves: the next frame drives on (no latched veto)
    free = 4 * 10**9
    speeds, _xy = _speeds(client.plan(free))
    assert speeds[-1] > 5.0

