"""planner_node as a process over SHM-only DDS: pairs BEV + states, publishes path, cost maps, diagnostics;
safety gate, live parameters (checkpoint, backend, thresholds), bad input."""

from __future__ import annotations

import math
import time
from pathlib import Path as FsPath

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import param_msg, spin_until, start_node, stop, udp_sockets_held
from sensor_msgs.msg import Image, JointState
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from msg_adapters.diagnostics import diagnostics_to_health
from vtt_ros import topics
from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset, state_vector
from vtt_ros.bev.states import EgoPose
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS
from vtt_ros.scene import EgoState, Lane, LaneMap, ObjectsFrame, ObjectState
from vtt_ros.train.checkpoint import save_checkpoint

ROOT = FsPath(__file__).resolve().parents[1]
FAST = bev_preset("fast")  # the tiny checkpoint's raster: 12 channels, as checkpoints before the speed limits
NODE_BEV = bev_preset("fast_limits")  # what bev_node draws at its defaults (13 channels, every state)
F = ma.RclpyFactory()
EGO = EgoState(0, 50.0, 20.0, math.pi / 2, 8.0)
ROAD = LaneMap(lanes=[Lane(1, [[50.0, -100.0], [50.0, 300.0]], width_m=3.5)])


def frame(stamp_ns: int, road: LaneMap = ROAD, input_stamps_ns: dict[str, int] | None = None):
    """BEV image + states of the ego on ``road`` as bev_node publishes them at its defaults (planner_node picks the
    tiny checkpoint's 12 channels and 7 states by name); ``input_stamps_ns``: the input frames it says it was
    drawn from."""
    ego = EgoState(stamp_ns, EGO.x_m, EGO.y_m, EGO.yaw_rad, EGO.speed_mps)
    raster = BevRasterizer(NODE_BEV).rasterize(BevScene(ego=ego, lane_map=PreparedMap(road)))
    states = state_vector(ego, road, None, NODE_BEV)
    return (ma.bev_to_image(raster, stamp_ns, F),
            ma.states_to_msg(states, EgoPose(ego.x_m, ego.y_m, ego.yaw_rad), stamp_ns, F,
                             input_stamps_ns=input_stamps_ns))


def car_ahead(stamp_ns: int, ahead_m: float) -> ObjectsFrame:
    """A stopped car in the ego's lane, ``ahead_m`` in front of it (EGO drives along +y)."""
    return ObjectsFrame(stamp_ns, [ObjectState(7, "car", EGO.x_m, EGO.y_m + ahead_m, EGO.yaw_rad, 4.5, 1.9)])


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    cfg = ModelConfig.from_bev_config(FAST, "tiny")
    save_checkpoint(path, build_model(cfg), cfg, FAST, {"data_hash": "test"})
    return path


class Client:
    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("planner_test_client", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.bev_pub = self.node.create_publisher(Image, topics.BEV.name, STREAM_QOS)
        self.states_pub = self.node.create_publisher(JointState, topics.BEV_STATES.name, STREAM_QOS)
        self.objects_pub = self.node.create_publisher(MarkerArray, topics.OBJECTS.name, STREAM_QOS)
        self.paths, self.grids, self.diags = [], {}, []
        # deep queue: a burst of plans must not overwrite one another before we spin (latched QoS is depth 1)
        deep = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(Path, topics.TRAJECTORY.name, self.paths.append, deep)
        for name in ("cost_map_00", "cost_map_11", "cost_map_aggregated", "route_svf"):
            self.node.create_subscription(OccupancyGrid, f"/planning/{name}",
                                          lambda m, n=name: self.grids.__setitem__(n, m), LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name, self.diags.append, 10)
        self.params = self.node.create_client(SetParameters, "/planner_node/set_parameters")

    def send(self, stamp_ns: int, road: LaneMap = ROAD, states_first: bool = False) -> None:
        image, states = frame(stamp_ns, road)
        for msg in ((states, image) if states_first else (image, states)):
            (self.states_pub if msg is states else self.bev_pub).publish(msg)

    def plan(self, stamp_ns: int, road: LaneMap = ROAD, timeout_s: float = 15.0) -> Path:
        self.send(stamp_ns, road)
        ok = spin_until(self.ex, lambda: any(ma.stamp_to_ns(p.header.stamp) == stamp_ns for p in self.paths),
                        timeout_s)
        assert ok, f"no plan for {stamp_ns}"
        return next(p for p in self.paths if ma.stamp_to_ns(p.header.stamp) == stamp_ns)

    def set(self, **values):
        assert self.params.wait_for_service(timeout_sec=10)
        future = self.params.call_async(SetParameters.Request(parameters=[param_msg(k, v) for k, v in values.items()]))
        assert spin_until(self.ex, future.done, 30)
        return future.result().results

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture(scope="module")
def running(tiny_checkpoint, tmp_path_factory):
    log = tmp_path_factory.mktemp("planner") / "planner.log"
    # a deep input queue (as replays set): these tests publish several frames back to back and must see each one
    # the BEV watchdog off: these tests pause between frames and look plans up by stamp
    proc = start_node("vtt_ros.nodes.planner_node", {"checkpoint": str(tiny_checkpoint), "num_threads": 1,
                                                     "input_queue_depth": 10, "liveness.frame_deadline_s": 0.0},
                      log, ROOT / "params" / "bev_fast.yaml")
    client = Client()
    try:
        deadline = time.monotonic() + 30
        while not client.paths and time.monotonic() < deadline:
            client.send(10**9)
            spin_until(client.ex, lambda: bool(client.paths), 1.0)
        assert client.paths, f"planner_node never answered; log:\n{log.read_text()}"
        yield proc, client, log
    finally:
        client.close()
        stop(proc)


def test_plan_path_is_stamped_per_pose_in_map(running):
    proc, client, _ = running
    path = client.plan(2 * 10**9)
    assert path.header.frame_id == "map" and len(path.poses) == 12
    stamps = [ma.stamp_to_ns(p.header.stamp) for p in path.poses]
    assert stamps == [2 * 10**9 + k * 500_000_000 for k in range(1, 13)]
    traj = ma.trajectory_from_path(path)
    assert np.all(np.isfinite(traj.xy_m))
    assert udp_sockets_held(proc.pid) == set()


def test_cost_maps_overlay_the_ego_grid(running):
    _, client, _ = running
    client.plan(3 * 10**9)
    assert spin_until(client.ex, lambda: len(client.grids) == 4, 10)
    stamp, data, (ox, oy, oyaw), res = ma.occupancy_to_array(client.grids["cost_map_00"])
    assert data.min() >= 0 and data.max() <= 100
    assert oyaw == pytest.approx(EGO.yaw_rad)
    # the grid is ego-aligned: the ego position lies inside it, in the rear third
    grid_x = math.cos(oyaw) * (EGO.x_m - ox) + math.sin(oyaw) * (EGO.y_m - oy)
    assert 0 < grid_x < data.shape[1] * res * 0.5
    svf = ma.occupancy_to_array(client.grids["route_svf"])[1]
    assert svf.max() > 0


def test_diagnostics_report_stage_timings(running):
    _, client, _ = running
    client.plan(4 * 10**9)
    assert spin_until(client.ex, lambda: bool(client.diags), 5)
    health = diagnostics_to_health(client.diags[-1])[0]
    assert health.name == "vtt_ros/planner_node"
    assert float(health.values["model_ms"]) > 0 and float(health.values["total_ms"]) > 0
    assert health.values["soft_vi"] == "fused"  # the compiled kernel, not the log-space fallback


def test_pairing_works_in_either_arrival_order(running):
    _, client, _ = running
    client.send(5 * 10**9, states_first=True)
    assert spin_until(client.ex, lambda: any(ma.stamp_to_ns(p.header.stamp) == 5 * 10**9 for p in client.paths),
                      10)


def test_off_road_plan_triggers_the_safe_stop_with_reason(running):
    _, client, _ = running
    assert client.set(backend="constant_velocity")[0].successful
    curved = LaneMap(lanes=[Lane(1, [[50.0, -100.0], [50.0, 24.0], [150.0, 24.0]], width_m=3.5)])  # turns right
    path = client.plan(6 * 10**9, curved)
    traj = ma.trajectory_from_path(path)
    assert traj.speed_mps[-1] < 0.5  # a stop, not constant velocity into the field
    assert spin_until(client.ex, lambda: any("safe stop" in diagnostics_to_health(d)[0].message
                                             for d in client.diags), 5)
    assert client.set(**{"safety.enabled": False})[0].successful
    traj = ma.trajectory_from_path(client.plan(7 * 10**9, curved))
    assert traj.speed_mps[-1] > 7.0  # gate off: the baseline's constant velocity goes through
    assert client.set(**{"safety.enabled": True}, backend="vtt")[0].successful


def test_bad_checkpoint_is_rejected_and_the_old_one_keeps_running(running, tmp_path):
    _, client, _ = running
    (tmp_path / "junk.pt").write_bytes(b"junk")
    result = client.set(checkpoint=str(tmp_path / "junk.pt"))[0]
    assert not result.successful and "checkpoint" in result.reason
    result = client.set(height_px=200)[0]
    assert not result.successful  # the geometry no longer matches the checkpoint
    client.plan(8 * 10**9)


def test_malformed_frames_never_crash(running):
    proc, client, log = running
    image, states = frame(9 * 10**9)
    image.step = 3
    client.bev_pub.publish(image)
    client.states_pub.publish(states)
    bad_states = frame(10 * 10**9)[1]
    bad_states.position = [math.nan] * len(bad_states.position)
    client.bev_pub.publish(frame(10 * 10**9)[0])
    client.states_pub.publish(bad_states)
    spin_until(client.ex, lambda: False, 1.0)
    client.plan(11 * 10**9)
    assert proc.poll() is None
    assert "step" in log.read_text() and "NaN" in log.read_text()


def test_input_queue_depth_one_skips_to_the_newest_frame_and_can_change_at_run_time(running):
    _, client, _ = running

    def burst(first_s: int, count: int = 8) -> list[int]:
        """Publish ``count`` frames back to back (faster than the planner plans); stamps that were planned."""
        stamps = [(first_s + k) * 10**9 for k in range(count)]
        frames = [frame(t, ROAD) for t in stamps]  # built first: publishing must outrun planning
        for image, states in frames:
            client.bev_pub.publish(image)
            client.states_pub.publish(states)
        spin_until(client.ex, lambda: any(ma.stamp_to_ns(p.header.stamp) == stamps[-1] for p in client.paths), 15.0)
        spin_until(client.ex, lambda: False, 1.0)
        return [t for t in stamps if any(ma.stamp_to_ns(p.header.stamp) == t for p in client.paths)]

    def resubscribed(depth: int, probe_s: int) -> None:
        assert client.set(input_queue_depth=depth)[0].successful
        spin_until(client.ex, lambda: False, 1.0)  # the new subscriptions are matched
        client.plan(probe_s * 10**9)  # and deliver

    resubscribed(1, 19)  # the node's default
    newest_only = burst(20)
    assert newest_only[-1] == 27 * 10**9 and len(newest_only) < 8  # depth 1 skips to the newest frame
    resubscribed(10, 39)
    assert len(burst(40)) == 8  # a deep queue (what replays set) plans every frame
    assert not client.set(input_queue_depth=0)[0].successful


def _planned(client, stamp_ns: int) -> Path | None:
    return next((p for p in client.paths if ma.stamp_to_ns(p.header.stamp) == stamp_ns), None)


def _report(client, stamp_ns: int):
    for msg in reversed(client.diags):
        health = diagnostics_to_health(msg)[0]
        if health.values.get("plan_stamp_ns") == str(stamp_ns):
            return health
    return None


def test_a_frame_is_planned_with_the_perception_it_was_drawn_from_even_when_that_comes_later(running):
    _, client, _ = running
    assert client.set(backend="constant_velocity", input_sync_timeout_s=10.0)[0].successful
    try:
        t = 60 * 10**9
        client.objects_pub.publish(ma.objects_to_markers(ObjectsFrame(t - 10**8, []), F))  # the stamp before: free
        spin_until(client.ex, lambda: False, 0.5)
        image, states = frame(t, input_stamps_ns={"perception": t})
        client.bev_pub.publish(image)
        client.states_pub.publish(states)
        spin_until(client.ex, lambda: False, 1.0)
        assert _planned(client, t) is None  # waits for the perception of t instead of taking the free road of t-1
        client.objects_pub.publish(ma.objects_to_markers(car_ahead(t, 12.0), F))
        assert spin_until(client.ex, lambda: _planned(client, t) is not None, 10)
        assert ma.trajectory_from_path(_planned(client, t)).speed_mps[-1] < 0.5  # the gate saw the car: a stop
        assert spin_until(client.ex, lambda: _report(client, t) is not None, 5)
        assert "collision" in _report(client, t).message and "inputs_not_as_drawn" not in _report(client, t).values
    finally:
        assert client.set(backend="vtt", input_sync_timeout_s=0.2)[0].successful


def test_a_lost_perception_frame_costs_the_sync_timeout_and_is_reported(running):
    _, client, log = running
    assert client.set(input_sync_timeout_s=0.5)[0].successful
    try:
        t = 70 * 10**9
        image, states = frame(t, input_stamps_ns={"perception": t})  # its perception frame never comes
        sent = time.monotonic()
        client.bev_pub.publish(image)
        client.states_pub.publish(states)
        assert spin_until(client.ex, lambda: _planned(client, t) is not None, 10)
        assert time.monotonic() - sent >= 0.5
        assert spin_until(client.ex, lambda: _report(client, t) is not None, 5)
        assert _report(client, t).values["inputs_not_as_drawn"] == "perception"
        assert "planned without the perception frame it was drawn from" in log.read_text()
    finally:
        assert client.set(input_sync_timeout_s=0.2)[0].successful
