"""bev_node as a real process over the SHM-only DDS profile: output, no UDP, bad input, live parameters."""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from pathlib import Path as FsPath

import numpy as np
import pytest
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from ros_helpers import ClientNode, param_msg, spin_until, start_node, stop, udp_sockets_held
from sensor_msgs.msg import Image, JointState
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from vtt_ros import examples, topics
from vtt_ros.bev import bev_preset
from vtt_ros.bev.render import render_rgb
from vtt_ros.dds import PROFILE_ENV, SHM_ONLY_PROFILE
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS
from vtt_ros.scene import EgoState, LaneMap

F = ma.RclpyFactory()
DEFAULT_BEV = bev_preset("fast_limits")  # params/bev.yaml: the nodes' defaults (the shipped checkpoint's raster)


class Harness(ClientNode):
    """The test side: publishes the inputs, records the outputs."""

    def __init__(self) -> None:
        super().__init__("bev_test_harness")
        n = self.node
        self.map_pub = n.create_publisher(MarkerArray, topics.MAP.name, LATCHED_QOS)
        self.route_pub = n.create_publisher(Path, topics.ROUTE.name, LATCHED_QOS)
        self.objects_pub = n.create_publisher(MarkerArray, topics.OBJECTS.name, STREAM_QOS)
        self.lights_pub = n.create_publisher(MarkerArray, topics.LIGHTS.name, STREAM_QOS)
        self.odom_pub = n.create_publisher(Odometry, topics.ODOMETRY.name, STREAM_QOS)
        self.images: list[Image] = []
        self.states: list[JointState] = []
        n.create_subscription(Image, topics.BEV.name, self.images.append, STREAM_QOS)
        n.create_subscription(JointState, topics.BEV_STATES.name, self.states.append, STREAM_QOS)
        self.set_params = n.create_client(SetParameters, "/bev_node/set_parameters")
        self.set_params_atomic = n.create_client(SetParametersAtomically, "/bev_node/set_parameters_atomically")

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def publish_static(self) -> None:
        stamp = self.now_ns()
        self.map_pub.publish(ma.lane_map_to_markers(examples.intersection_map(), stamp, F))
        self.route_pub.publish(ma.route_to_path(examples.left_turn_route(stamp), F))

    def publish_frame(self, ego_override: Odometry | None = None) -> int:
        stamp = self.now_ns()
        self.objects_pub.publish(ma.objects_to_markers(examples.traffic(stamp, 0.0), F))
        self.lights_pub.publish(ma.lights_to_markers(examples.lights(stamp), F))
        odom = ego_override or ma.ego_to_odometry(examples.ego_approaching(stamp), F)
        self.odom_pub.publish(odom)
        return stamp

    def drive(self, frames_wanted: int, timeout_s: float = 20.0) -> list[int]:
        """Publish at ~10 Hz until ``frames_wanted`` new images arrived; returns the odometry stamps sent."""
        start = len(self.images)
        sent: list[int] = []
        deadline = time.monotonic() + timeout_s
        while len(self.images) - start < frames_wanted and time.monotonic() < deadline:
            sent.append(self.publish_frame())
            spin_until(self.executor, lambda: False, 0.1)
        return sent



@pytest.fixture(scope="module")
def running(tmp_path_factory):
    log = tmp_path_factory.mktemp("bev_node") / "bev_node.log"
    params_file = FsPath(__file__).resolve().parents[1] / "params" / "bev.yaml"
    proc = start_node("vtt_ros.nodes.bev_node", {"max_odometry_age_s": 5.0}, log, params_file)  # default trigger
    harness = Harness()
    try:
        harness.publish_static()
        assert harness.drive(2, timeout_s=30.0), "no odometry sent"
        assert len(harness.images) >= 2, f"bev_node produced no BEV; log:\n{log.read_text()}"
        yield proc, harness, log
    finally:
        harness.close()
        stop(proc)


def test_profile_is_the_shipped_shm_only_one():
    assert os.environ[PROFILE_ENV] == str(SHM_ONLY_PROFILE)
    text = SHM_ONLY_PROFILE.read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text and "<type>SHM</type>" in text


def test_node_holds_no_udp_socket_and_messages_still_arrive(running):
    proc, harness, _ = running
    assert proc.poll() is None
    assert udp_sockets_held(proc.pid) == set()
    assert udp_sockets_held(os.getpid()) == set()  # the receiving side is confined too
    assert len(harness.images) >= 2


def test_image_and_states_are_paired_and_shaped(running):
    _, harness, _ = running
    sent = harness.drive(3)
    image = harness.images[-1]
    stamp, raster = ma.bev_from_image(image)
    assert raster.shape == (13, 128, 128) and image.encoding == "8UC13" and image.header.frame_id == "base_link"
    assert stamp in sent  # stamp = the input odometry stamp
    by_stamp = {ma.states_from_msg(s)[0]: ma.states_from_msg(s)[1:] for s in harness.states}
    assert stamp in by_stamp
    values, pose = by_stamp[stamp]
    assert values[0] == pytest.approx(examples.ego_approaching().speed_mps)
    assert (pose.x_m, pose.y_m) == pytest.approx((examples.ego_approaching().x_m, examples.ego_approaching().y_m))
    channel = {name: raster[i] for i, name in enumerate(DEFAULT_BEV.channel_names)}
    assert channel["ego"].max() == 255 and channel["drivable_area"].max() == 255 and channel["goal"].max() == 255
    # every lane's limit (the example's 13.9 m/s) on the scale speed_limit_max_mps = 255, and the state
    (limit_mps,) = {lane.speed_limit_mps for lane in examples.intersection_map().lanes}
    assert channel["speed_limits"].max() == round(limit_mps / DEFAULT_BEV.speed_limit_max_mps * 255)
    assert len(values) == 8 and values[-1] == pytest.approx(limit_mps)
    # the states name the perception and light frames drawn (published with the same stamp as the odometry)
    states = next(s for s in harness.states if ma.stamp_to_ns(s.header.stamp) == stamp)
    assert ma.input_stamps_from_msg(states) == {"perception": stamp, "lights": stamp}


def test_every_odometry_stamp_yields_exactly_one_frame(running):
    """The default trigger at ~20 Hz: perception before its odometry, perception after it, and the next odometry
    overtaking a stamp whose perception never came: each stamp is drawn once, none is lost or drawn twice."""
    _, harness, _ = running
    spin_until(harness.executor, lambda: False, 0.3)

    def send(stamp: int, odometry_first: bool = False, perception: bool = True) -> None:
        odom = ma.ego_to_odometry(examples.ego_approaching(stamp), F)
        if odometry_first:
            harness.odom_pub.publish(odom)
        if perception:
            harness.objects_pub.publish(ma.objects_to_markers(examples.traffic(stamp, 0.0), F))
            harness.lights_pub.publish(ma.lights_to_markers(examples.lights(stamp), F))
        if not odometry_first:
            harness.odom_pub.publish(odom)

    sent: list[int] = []
    for _ in range(15):
        for odometry_first, perception in ((False, True), (True, True), (True, False), (True, True)):
            sent.append(harness.now_ns())
            send(sent[-1], odometry_first, perception)
            spin_until(harness.executor, lambda: False, 0.05 if perception else 0.02)

    def drawn() -> list[int]:
        return [ma.stamp_to_ns(i.header.stamp) for i in harness.images]

    spin_until(harness.executor, lambda: set(sent) <= set(drawn()), 10.0)
    counts = Counter(s for s in drawn() if s in set(sent))
    assert [s for s in sent if counts[s] != 1] == [], f"stamps not drawn exactly once: {len(sent) - len(counts)} " \
        f"lost, {sum(c > 1 for c in counts.values())} twice, of {len(sent)}"


def test_a_viewer_gets_the_bev_rendered_as_rgb8_for_the_same_stamp(running):
    _, harness, _ = running
    pictures: list[Image] = []
    harness.node.create_subscription(Image, topics.BEV_RGB.name, pictures.append, STREAM_QOS)
    spin_until(harness.executor, lambda: harness.node.count_publishers(topics.BEV_RGB.name) > 0, 5.0)
    spin_until(harness.executor, lambda: False, 1.0)  # discovery: bev_node must see the subscription
    harness.drive(3)
    spin_until(harness.executor, lambda: bool(pictures), 5.0)
    assert pictures, "no /planning/bev_rgb while subscribed"
    picture = pictures[-1]
    assert picture.encoding == "rgb8" and (picture.height, picture.width) == (128, 128)
    rasters = {ma.bev_from_image(i)[0]: ma.bev_from_image(i)[1] for i in harness.images}
    stamp = ma.stamp_to_ns(picture.header.stamp)
    assert stamp in rasters
    expected = render_rgb(rasters[stamp], DEFAULT_BEV)
    assert np.array_equal(np.asarray(picture.data, dtype=np.uint8).reshape(128, 128, 3), expected)


def test_bad_inputs_are_skipped_and_the_node_survives(running):
    proc, harness, log = running
    bad_nan = ma.ego_to_odometry(EgoState(harness.now_ns(), math.nan, 0.0, 0.0), F)
    bad_frame = ma.ego_to_odometry(examples.ego_approaching(harness.now_ns()), F)
    bad_frame.header.frame_id = "odom"
    old = ma.ego_to_odometry(examples.ego_approaching(1), F)  # far in the past: out of order
    for msg in (bad_nan, bad_frame, old):
        harness.odom_pub.publish(msg)
        spin_until(harness.executor, lambda: False, 0.2)
    harness.map_pub.publish(ma.lane_map_to_markers(LaneMap(), harness.now_ns(), F))  # empty map
    huge = ma.objects_to_markers(examples.traffic(harness.now_ns(), 0.0), F)
    huge.markers[1].scale.x = 1e9
    harness.objects_pub.publish(huge)
    harness.objects_pub.publish(MarkerArray())  # no stamp at all
    spin_until(harness.executor, lambda: False, 0.5)
    count = len(harness.images)
    harness.drive(2)
    assert proc.poll() is None and len(harness.images) >= count + 2  # still drawing, with the previous map
    text = log.read_text()
    for expected in ("NaN", "frame_id 'odom'", "out-of-order", "no lanes", "implausible size", "no stamp"):
        assert expected in text, f"no warning about {expected!r} in:\n{text}"


def test_invalid_parameter_is_rejected_with_reason(running):
    _, harness, _ = running
    result = harness.call(harness.set_params, SetParameters.Request(parameters=[param_msg("ego_row", 4000)]))
    assert not result.results[0].successful and "ego pixel" in result.results[0].reason
    result = harness.call(harness.set_params, SetParameters.Request(parameters=[param_msg("trigger", "sometimes")]))
    assert not result.results[0].successful


def test_geometry_change_at_run_time_takes_effect(running):
    _, harness, _ = running
    paper = {"height_px": 512, "width_px": 512, "resolution_m": 0.2, "ego_row": 362, "ego_col": 256,
             "goal_block_px": 8}
    request = SetParametersAtomically.Request(parameters=[param_msg(k, v) for k, v in paper.items()])
    assert harness.call(harness.set_params_atomic, request).result.successful
    harness.images.clear()
    harness.drive(2)
    assert harness.images and ma.bev_from_image(harness.images[-1])[1].shape == (13, 512, 512)


def test_trigger_switches_at_run_time_between_odometry_and_the_rate_timer(running):
    _, harness, _ = running

    def images_during(seconds: float) -> int:
        start = len(harness.images)
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:  # odometry at ~10 Hz
            harness.publish_frame()
            spin_until(harness.executor, lambda: False, 0.1)
        spin_until(harness.executor, lambda: False, 0.3)
        return len(harness.images) - start

    params = [param_msg("trigger", "timer"), param_msg("raster_rate_hz", 2.0)]
    assert all(r.successful for r in harness.call(harness.set_params, SetParameters.Request(parameters=params)).results)
    timed = images_during(3.0)
    assert 3 <= timed <= 8  # ~2 Hz, not one per odometry message (~30)
    params = [param_msg("trigger", "odometry")]
    assert harness.call(harness.set_params, SetParameters.Request(parameters=params)).results[0].successful
    assert images_during(2.0) >= 12  # one per odometry again
