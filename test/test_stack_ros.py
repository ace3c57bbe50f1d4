"""vtt-stack (bev_node + planner_node + controller_node in one process, or one process per node with
--isolated) driven by a bag over SHM-only DDS."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import child_pids, node_env, param_msg, popen_node, spin_until, stop, udp_sockets_held

import msg_adapters as ma
from vtt_ros import topics
from vtt_ros.bev import bev_preset
from vtt_ros.harness.player import BagPlayer, bag_topics, read_raw
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS
from vtt_ros.train.checkpoint import save_checkpoint

BAG = Path(__file__).resolve().parents[1] / "bags" / "lane_change"


@pytest.fixture(scope="module", params=["one-process", "isolated"])
def stack(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stack")
    ckpt = tmp / "tiny.pt"
    cfg = ModelConfig.from_bev_config(bev_preset("fast"), "tiny")
    save_checkpoint(ckpt, build_model(cfg), cfg, bev_preset("fast"), {"data_hash": "test"})
    log = open(tmp / "stack.log", "w")  # noqa: SIM115 - closed below
    mode = ["--isolated"] if request.param == "isolated" else []
    proc = popen_node([sys.executable, "-m", "vtt_ros.nodes.stack", *mode, "--ros-args",
                             "-p", "use_sim_time:=true", "-p", "trigger:=odometry", "-p", f"checkpoint:={ckpt}",
                             "-p", "num_threads:=1"],
                            env=node_env(), stdout=log, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("stack_driver", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    out = {"paths": {}, "grids": [], "twists": []}
    node.create_subscription(PathMsg, topics.TRAJECTORY.name,
                             lambda m: out["paths"].__setitem__(ma.stamp_to_ns(m.header.stamp), m), LATCHED_QOS)
    node.create_subscription(OccupancyGrid, topics.COST_MAPS[5].name, out["grids"].append, LATCHED_QOS)
    node.create_subscription(TwistStamped, topics.CMD_TWIST.name, out["twists"].append, STREAM_QOS)
    player = BagPlayer(node, bag_topics(BAG))
    wanted = {("bev_node", topics.ODOMETRY.name), ("planner_node", topics.BEV.name),
              ("controller_node", topics.TRAJECTORY.name)}

    def subscribed() -> bool:  # the nodes' parameter services appear before their subscriptions (model load)
        return wanted <= {(info.node_name, topic) for _name, topic in wanted
                          for info in node.get_subscriptions_info_by_topic(topic)}

    up = spin_until(ex, lambda: subscribed() or proc.poll() is not None, 60.0)
    assert up and proc.poll() is None, (tmp / "stack.log").read_text()
    spin_until(ex, lambda: False, 1.0)  # discovery of every topic
    yield proc, node, ex, player, out, tmp / "stack.log"
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    stop(proc)
    log.close()


def drive(player, ex, out, messages, timeout_s=20.0) -> list[int]:
    """Publish stamp groups in lock-step: wait for the plan of each odometry stamp before the next group."""
    planned = []
    for k, (topic, _type, t_ns, raw) in enumerate(messages):
        player.publish(topic, raw)
        if topic == topics.ROUTE.name:
            spin_until(ex, lambda: False, 2.0)
        last = k + 1 == len(messages) or messages[k + 1][2] != t_ns
        if last and any(m[0] == topics.ODOMETRY.name and m[2] == t_ns for m in messages[max(0, k - 8):k + 1]):
            assert spin_until(ex, lambda t=t_ns: t in out["paths"], timeout_s), f"no plan for {t_ns}"
            planned.append(t_ns)
    return planned


def test_bag_through_the_stack_gives_plans_cost_maps_and_commands(stack):
    proc, node, ex, player, out, log = stack
    messages = list(read_raw(BAG))[:6 * 40]  # the first ~4 s
    planned = drive(player, ex, out, messages)
    assert len(planned) >= 20
    path = out["paths"][planned[-1]]
    assert path.header.frame_id == "map" and len(path.poses) == 12
    assert spin_until(ex, lambda: bool(out["grids"]) and bool(out["twists"]), 10), log.read_text()
    grid = out["grids"][-1]
    assert grid.header.frame_id == "map" and grid.info.width * grid.info.height == len(grid.data)
    twist = out["twists"][-1]
    assert twist.header.frame_id == "base_link" and np.isfinite(twist.twist.linear.x)
    pids = [proc.pid] + child_pids(proc.pid)
    assert len(pids) == (4 if "--isolated" in proc.args else 1)
    assert all(udp_sockets_held(pid) == set() for pid in pids)


def test_parameter_change_through_the_service_changes_the_plan(stack):
    proc, node, ex, player, out, log = stack
    client = node.create_client(SetParameters, "/planner_node/set_parameters")
    assert client.wait_for_service(timeout_sec=10)
    future = client.call_async(SetParameters.Request(parameters=[param_msg("backend", "constant_velocity"),
                                                                 param_msg("safety.enabled", False)]))
    assert spin_until(ex, future.done, 20) and all(r.successful for r in future.result().results)
    messages = list(read_raw(BAG))[6 * 40:6 * 50]
    planned = drive(player, ex, out, messages)
    traj = ma.trajectory_from_path(out["paths"][planned[-1]])
    assert np.ptp(traj.speed_mps) < 1e-6  # constant velocity: the same speed at every pose
    assert proc.poll() is None


def test_stop_stops_every_node_process(stack):
    proc, *_rest = stack
    children = child_pids(proc.pid)
    assert stop(proc) == 0
    assert not any(Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text()
                   for pid in children)
