"""Training samples come from the same preprocessing as bev_node: a node-drawn BEV equals the dataset's BEV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import spin_until, start_node, stop
from sensor_msgs.msg import Image, JointState

import msg_adapters as ma
from vtt_ros import topics
from vtt_ros.bev import STATE_NAMES, bev_preset
from vtt_ros.bev.rasterizer import speed_limit_values
from vtt_ros.harness.player import BagPlayer, bag_topics, read_raw
from vtt_ros.harness.runner import odometry_last_in_each_stamp
from vtt_ros.logs.reader import read_log
from vtt_ros.nodes.common import STREAM_QOS
from vtt_ros.train.samples import SampleSpec, build_samples, expert_future

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "signalised_left_turn"
FAST = bev_preset("fast")


@pytest.fixture(scope="module")
def log():
    return read_log(BAG)


@pytest.fixture(scope="module")
def samples(log):
    return build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, FAST, SampleSpec())


def test_sample_arrays_are_consistent(samples):
    n = len(samples["stamp_ns"])
    assert n > 5
    assert samples["bev"].shape == (n, FAST.num_channels, 128, 128) and samples["bev"].dtype == np.uint8
    assert samples["future"].shape == (n, 12, 4) and samples["future_occ"].shape == (n, 12, 128, 16)
    assert np.all(np.diff(samples["stamp_ns"]) == 500_000_000)  # one sample every 0.5 s


def test_expert_future_is_the_logged_odometry_in_the_ego_frame(log):
    now = log.ego[40]
    future = expert_future(log.ego, now.stamp_ns, SampleSpec())
    later = log.ego[45]  # 0.5 s later at 10 Hz
    dist = np.hypot(later.x_m - now.x_m, later.y_m - now.y_m)
    assert np.hypot(*future[0, :2]) == pytest.approx(dist, abs=1e-3)
    assert future[0, 0] > 0  # ahead of the car
    assert future[0, 3] == pytest.approx(later.speed_mps, abs=1e-4)
    assert expert_future(log.ego, log.ego[-10].stamp_ns, SampleSpec()) is None  # past the end


def test_future_occupancy_holds_other_objects(samples):
    occ = np.unpackbits(samples["future_occ"], axis=-1)[..., :128]
    assert occ.any()
    assert not occ[:, :, FAST.ego_row, FAST.ego_col].all()  # the ego itself is not an obstacle


@pytest.mark.parametrize("preset", ["fast", "fast_limits"])
def test_node_bev_equals_dataset_bev_for_the_same_bag_frame(log, preset, tmp_path):
    """BEV and every dynamic state, for the shipped inputs and with the speed-limit channel and state."""
    cfg = bev_preset(preset)
    samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, cfg, SampleSpec(),
                            state_names=STATE_NAMES)
    fast_file = ROOT / "params" / "bev_fast.yaml"
    node_params = {"trigger": "odometry", "use_sim_time": "true", "speed_limit_channel": str(cfg.speed_limit_channel)}
    proc = start_node("vtt_ros.nodes.bev_node", node_params, tmp_path / "bev.log", fast_file)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bag_feeder", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    images: dict[int, np.ndarray] = {}
    states: dict[int, np.ndarray] = {}
    node.create_subscription(Image, topics.BEV.name,
                             lambda m: images.__setitem__(*ma.bev_from_image(m)), STREAM_QOS)
    node.create_subscription(JointState, topics.BEV_STATES.name,
                             lambda m: states.__setitem__(*ma.states_from_msg(m)[:2]), STREAM_QOS)
    try:
        player = BagPlayer(node, bag_topics(BAG))
        # volatile messages sent before bev_node subscribed are lost: wait for the node (slow to start under load)
        assert spin_until(executor, lambda: node.count_subscribers(topics.ODOMETRY.name) > 0, 90.0), \
            f"bev_node did not subscribe; log:\n{(tmp_path / 'bev.log').read_text()}"
        messages = odometry_last_in_each_stamp(list(read_raw(BAG)))  # as the harness and the dataset order them
        for k, (topic, _msgtype, t_ns, raw) in enumerate(messages):
            player.publish(topic, raw)
            if topic == topics.ROUTE.name:
                spin_until(executor, lambda: False, 2.0)  # let the node connect and latch map + route
            last_of_stamp = k + 1 == len(messages) or messages[k + 1][2] != t_ns
            if last_of_stamp:  # lock-step: the node has consumed every message before the next stamp goes out
                assert spin_until(executor, lambda s=t_ns: s in images and s in states, 10.0), \
                    f"no BEV for {t_ns}; log:\n{(tmp_path / 'bev.log').read_text()}"
        assert samples["bev"].shape[1] == cfg.num_channels and samples["states"].shape[1] == len(STATE_NAMES)
        for i, stamp in enumerate(samples["stamp_ns"]):
            np.testing.assert_array_equal(images[int(stamp)], samples["bev"][i], err_msg=f"frame {stamp}")
            np.testing.assert_array_equal(states[int(stamp)], samples["states"][i], err_msg=f"states {stamp}")
        if cfg.speed_limit_channel:  # the state is a lane's limit, the channel holds the lanes' limits, scaled
            lane_limits = np.array(sorted({lane.speed_limit_mps for lane in log.lane_map.lanes}), np.float32)
            limit = samples["states"][:, STATE_NAMES.index("speed_limit_mps")]
            assert np.isin(limit, lane_limits).all() and limit[0] == lane_limits.max()  # starts on the road
            drawn = np.unique(samples["bev"][:, cfg.channel_index("speed_limits")])
            assert set(drawn.tolist()) <= {0, *speed_limit_values(lane_limits, cfg.speed_limit_max_mps).tolist()}
            assert drawn.max() == round(255 * lane_limits.max() / cfg.speed_limit_max_mps)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop(proc)
