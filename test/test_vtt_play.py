"""vtt-play: the project's ``ros2 bag play`` (QoS from the bag, /clock, rate, loop, remap, offset, errors)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from ros_helpers import node_env
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from vtt_ros.harness.play import (
    PlayError,
    index_bag,
    main,
    parse_remaps,
    read_messages,
    select_topics,
    wall_offset_s,
)

BAG = Path(__file__).resolve().parents[1] / "bags" / "car_following"
NS = 1_000_000_000


# -- ROS-free parts ---------------------------------------------------------------------------------------------

def test_the_bag_index_has_the_recorded_qos():
    index = index_bag(BAG)
    assert index.topics["/map/lanes"][1].transient_local
    assert not index.topics["/localization/odometry"][1].transient_local
    assert index.topics["/localization/odometry"][0] == "nav_msgs/msg/Odometry"
    assert index.end_ns > index.start_ns and index.message_count > 100


def test_remap_rules_are_parsed_and_bad_ones_refused():
    assert parse_remaps(["/a:=/b", "/c/d:=/e"]) == {"/a": "/b", "/c/d": "/e"}
    for bad in ["/a=/b", "a:=/b", "/a:=b", ""]:
        with pytest.raises(PlayError, match="FROM:=TO"):
            parse_remaps([bad])


def test_topic_selection_drops_the_bags_clock_when_the_player_publishes_one():
    index = index_bag(BAG)
    assert "/clock" in select_topics(index, None, clock=False)
    assert "/clock" not in select_topics(index, None, clock=True)
    assert select_topics(index, ["/map/lanes"], clock=True) == ["/map/lanes"]
    with pytest.raises(PlayError, match="not in the bag"):
        select_topics(index, ["/no/such"], clock=False)


def test_messages_are_due_at_their_stamp_divided_by_the_rate():
    assert wall_offset_s(3 * NS, NS, 1.0) == pytest.approx(2.0)
    assert wall_offset_s(3 * NS, NS, 4.0) == pytest.approx(0.5)
    assert wall_offset_s(0, NS, 1.0) == 0.0  # a latched message from before the start goes out at once


def test_a_start_offset_keeps_the_latched_map_and_skips_earlier_odometry():
    index = index_bag(BAG)
    start_ns = index.start_ns + 5 * NS
    messages = list(read_messages(index, ["/map/lanes", "/localization/odometry"], start_ns))
    assert messages[0][0] == "/map/lanes" and messages[0][1] == start_ns
    odometry = [t for topic, t, _raw in messages if topic == "/localization/odometry"]
    assert odometry and min(odometry) >= start_ns
    assert [t for _topic, t, _raw in messages] == sorted(t for _topic, t, _raw in messages)


@pytest.mark.parametrize("argv, message", [
    (["/no/such/bag"], "no metadata.yaml"),
    ([str(BAG), "--rate", "0"], "--rate must be > 0"),
    ([str(BAG), "--start-offset", "99"], "--start-offset must be within"),
    ([str(BAG), "--topics", "/nope"], "not in the bag"),
    ([str(BAG), "--remap", "odom"], "FROM:=TO"),
])
def test_bad_arguments_are_refused_with_a_reason(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


# -- played into a subscriber ------------------------------------------------------------------------------------

@pytest.fixture
def listener():
    """An rclpy node in this process that records what arrives on the given topics (receipt wall time)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("vtt_play_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: dict[str, list[tuple[float, object]]] = {}

    def listen(topic: str, msg_type: type, qos: QoSProfile | int = 2000) -> None:
        received[topic] = []
        node.create_subscription(msg_type, topic, lambda m: received[topic].append((time.monotonic(), m)), qos)

    def spin(seconds: float, until=lambda: False) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            executor.spin_once(timeout_sec=0.02)

    yield node, listen, spin, received
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


def _play(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "vtt_ros.harness.play", str(BAG), "--quiet", *args],
                            env=node_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def test_playback_offers_the_recorded_qos_publishes_clock_and_keeps_the_rate(listener):
    node, listen, spin, received = listener
    listen("/localization/odometry", Odometry)
    listen("/clock", Clock)
    listen("/map/lanes", MarkerArray, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))  # latched
    player = _play("--rate", "8", "--clock", "--start-offset", "2", "--topics", "/localization/odometry",
                   "/map/lanes", "--wait-for-subscribers", "20")
    spin(20.0, until=lambda: player.poll() is not None)
    spin(0.5)
    assert player.wait(5) == 0, player.stdout.read()
    odometry = received["/localization/odometry"]
    assert len(odometry) > 100 and len(received["/map/lanes"]) == 1
    stamps = [_stamp_ns(m) for _t, m in odometry]
    assert stamps == sorted(stamps)
    index = index_bag(BAG)
    assert min(stamps) >= index.start_ns + 2 * NS
    bag_span_s = (max(stamps) - min(stamps)) / NS
    wall_span_s = odometry[-1][0] - odometry[0][0]
    # x8: about bag_span / 8 (noise-tolerant bounds for a loaded machine: faster than real time, not instantaneous)
    assert bag_span_s / 16 < wall_span_s < bag_span_s / 1.5
    clocks = [c.clock.sec * NS + c.clock.nanosec for _t, c in received["/clock"]]
    assert clocks == sorted(clocks) and len(clocks) > len(stamps) / 2
    # the clock reaches every odometry stamp no later than the odometry itself arrives
    assert set(stamps) <= set(clocks)


def test_publishers_carry_the_bags_durability(listener):
    node, _listen, spin, _received = listener
    player = _play("--rate", "0.5", "--delay", "0.2")
    try:
        def infos(topic):
            return node.get_publishers_info_by_topic(topic)
        spin(15.0, until=lambda: infos("/map/lanes") and infos("/localization/odometry"))
        lanes, odometry = infos("/map/lanes"), infos("/localization/odometry")
        assert lanes[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert odometry[0].qos_profile.durability == DurabilityPolicy.VOLATILE
    finally:
        player.send_signal(signal.SIGINT)
        assert player.wait(10) == 0


def test_loop_plays_again_from_the_start_and_remap_renames_the_topic(listener):
    _node, listen, spin, received = listener
    listen("/odom", Odometry)
    listen("/localization/odometry", Odometry)
    player = _play("--rate", "20", "--loop", "--start-offset", "12", "--topics", "/localization/odometry",
                   "--remap", "/localization/odometry:=/odom", "--wait-for-subscribers", "20")
    try:
        def went_back() -> bool:
            stamps = [_stamp_ns(m) for _t, m in received["/odom"]]
            return any(b < a for a, b in zip(stamps, stamps[1:], strict=False))
        spin(30.0, until=went_back)
        assert went_back(), "no second pass"
        assert received["/localization/odometry"] == []
    finally:
        player.send_signal(signal.SIGINT)
        assert player.wait(10) == 0  # Ctrl-C stops cleanly
