"""msg_adapters: the same functions on rclpy and rosbags messages, and CDR interoperability both ways."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from msg_values import to_plain
from rclpy.serialization import deserialize_message, serialize_message

import msg_adapters as ma
from msg_adapters.diagnostics import OK, WARN, Health, diagnostics_to_health, health_to_diagnostics
from msg_adapters.factory import deserialize_cdr, rclpy_class
from vtt_ros import examples
from vtt_ros.bev.costmap import EgoGrid
from vtt_ros.bev.states import POSE_NAMES, STATE_NAMES, EgoPose
from vtt_ros.scene import EgoState, Lane, LaneMap, ObjectsFrame, Trajectory

RCLPY = ma.RclpyFactory()
ROSBAGS = ma.rosbags_factory()
TYPESTORE = ma.jazzy_typestore()


def plain_dc(obj):
    """Dataclasses -> nested plain values (numpy arrays as lists) for == comparison."""
    if dataclasses.is_dataclass(obj):
        return {f.name: plain_dc(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [plain_dc(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def _map_markers(factory):
    return ma.lane_map_to_markers(examples.intersection_map(), 5 * 10**9 + 17, factory)


def _objects(factory):
    return ma.objects_to_markers(examples.traffic(3 * 10**9, 0.4), factory)


def _lights(factory):
    return ma.lights_to_markers(examples.lights(3 * 10**9), factory)


def _odometry(factory):
    return ma.ego_to_odometry(EgoState(123_456_789, 10.5, -3.25, 2.5, 7.75, -0.125), factory)


def _route(factory):
    return ma.route_to_path(examples.left_turn_route(42), factory)


def _trajectory(factory):
    t = np.arange(1, 13) * 0.5
    return ma.trajectory_to_path(Trajectory(10**9, t, np.stack([3 * t, 0.1 * t**2], 1), 0.05 * t, 3 + 0 * t), factory)


def _diagnostics(factory):
    reports = [Health("planner", WARN, "safety stop: off-road", {"vi_ms": "2.10"}), Health("bev", OK)]
    return health_to_diagnostics(reports, 11, factory)


def _occupancy(factory):
    grid = EgoGrid(8, 6, 0.8, 5.0, 3.0, EgoState(0, 3.0, 4.0, 0.5))
    values = np.arange(48, dtype=np.int8).reshape(8, 6) % 101
    values[0, 0] = -1
    return ma.grid_to_occupancy(values, grid, 77, factory)


def _image(factory):
    raster = np.random.default_rng(0).integers(0, 256, (12, 16, 8), dtype=np.uint8)
    return ma.bev_to_image(raster, 99, factory)


def _states(factory):
    return ma.states_to_msg(np.arange(len(STATE_NAMES), dtype=np.float32) * 0.5, EgoPose(1.5, -2.0, 0.25), 99,
                            factory)


def _clock(factory):
    return ma.clock_to_msg(7 * 10**9 + 5, factory)


BUILDERS = {
    "visualization_msgs/msg/MarkerArray:map": _map_markers,
    "visualization_msgs/msg/MarkerArray:objects": _objects,
    "visualization_msgs/msg/MarkerArray:lights": _lights,
    "nav_msgs/msg/Odometry": _odometry,
    "nav_msgs/msg/Path": _route,
    "nav_msgs/msg/Path:trajectory": _trajectory,
    "sensor_msgs/msg/Image": _image,
    "sensor_msgs/msg/JointState": _states,
    "rosgraph_msgs/msg/Clock": _clock,
    "diagnostic_msgs/msg/DiagnosticArray": _diagnostics,
    "nav_msgs/msg/OccupancyGrid": _occupancy,
}


@pytest.mark.parametrize("key", sorted(BUILDERS))
def test_both_factories_build_equal_messages(key):
    assert to_plain(BUILDERS[key](RCLPY)) == to_plain(BUILDERS[key](ROSBAGS))


@pytest.mark.parametrize("key", sorted(BUILDERS))
def test_rosbags_cdr_deserializes_in_rclpy(key):
    msgtype = key.split(":")[0]
    original = BUILDERS[key](ROSBAGS)
    raw = TYPESTORE.serialize_cdr(original, msgtype)
    decoded = deserialize_message(bytes(raw), rclpy_class(msgtype))
    assert to_plain(decoded) == to_plain(original)


@pytest.mark.parametrize("key", sorted(BUILDERS))
def test_rclpy_cdr_deserializes_in_rosbags(key):
    msgtype = key.split(":")[0]
    original = BUILDERS[key](RCLPY)
    decoded = deserialize_cdr(serialize_message(original), msgtype)
    assert to_plain(decoded) == to_plain(original)


READERS = {
    "visualization_msgs/msg/MarkerArray:map": lambda m: ma.lane_map_from_markers(m)[0],
    "visualization_msgs/msg/MarkerArray:objects": lambda m: ma.objects_from_markers(m)[0],
    "visualization_msgs/msg/MarkerArray:lights": ma.lights_from_markers,
    "nav_msgs/msg/Odometry": ma.ego_from_odometry,
    "nav_msgs/msg/Path": ma.route_from_path,
    "nav_msgs/msg/Path:trajectory": ma.trajectory_from_path,
    "sensor_msgs/msg/Image": ma.bev_from_image,
    "sensor_msgs/msg/JointState": ma.states_from_msg,
    "rosgraph_msgs/msg/Clock": ma.clock_from_msg,
    "diagnostic_msgs/msg/DiagnosticArray": diagnostics_to_health,
    "nav_msgs/msg/OccupancyGrid": ma.occupancy_to_array,
}


@pytest.mark.parametrize("key", sorted(READERS))
def test_adapters_read_both_flavours_identically(key):
    msgtype = key.split(":")[0]
    from_rclpy = READERS[key](BUILDERS[key](RCLPY))
    from_rosbags = READERS[key](BUILDERS[key](ROSBAGS))
    # and a message that went through CDR (what a bag reader or a subscriber really gets)
    from_wire = READERS[key](deserialize_cdr(serialize_message(BUILDERS[key](RCLPY)), msgtype))
    assert plain_dc(from_rclpy) == plain_dc(from_rosbags) == plain_dc(from_wire)


def test_map_round_trip_keeps_geometry_and_attributes():
    original = examples.intersection_map()
    back, warnings = ma.lane_map_from_markers(_map_markers(ROSBAGS))
    assert warnings == []
    assert plain_dc(back) == plain_dc(original)


def test_objects_round_trip():
    original = examples.traffic(3 * 10**9, 0.4)
    back, warnings = ma.objects_from_markers(_objects(RCLPY))
    assert warnings == []
    assert back.stamp_ns == original.stamp_ns
    for a, b in zip(back.objects, original.objects, strict=True):
        assert (a.track_id, a.object_class) == (b.track_id, b.object_class)
        assert math.isclose(a.yaw_rad, b.yaw_rad, abs_tol=1e-9)
        assert (a.x_m, a.y_m, a.length_m, a.width_m) == pytest.approx((b.x_m, b.y_m, b.length_m, b.width_m))
        assert a.speed_mps == pytest.approx(b.speed_mps, abs=1e-3)


def test_odometry_round_trip_and_quaternion():
    ego = EgoState(1, 1.0, 2.0, -3.0, 4.0, 0.5)
    back = ma.ego_from_odometry(_odometry_of(ego))
    assert back.yaw_rad == pytest.approx(-3.0)
    assert (back.x_m, back.y_m, back.speed_mps, back.yaw_rate_radps) == (1.0, 2.0, 4.0, 0.5)


def _odometry_of(ego):
    return ma.ego_to_odometry(ego, RCLPY)


def test_wrong_frames_are_rejected_with_reason():
    odom = _odometry(RCLPY)
    odom.header.frame_id = "odom"
    with pytest.raises(ma.AdapterError, match="frame_id 'odom'"):
        ma.ego_from_odometry(odom)
    odom.header.frame_id, odom.child_frame_id = "map", "imu"
    with pytest.raises(ma.AdapterError, match="child_frame_id"):
        ma.ego_from_odometry(odom)
    path = _route(RCLPY)
    path.header.frame_id = "earth"
    with pytest.raises(ma.AdapterError):
        ma.route_from_path(path)


def test_non_finite_values_are_rejected():
    odom = _odometry(RCLPY)
    odom.pose.pose.position.x = float("nan")
    with pytest.raises(ma.AdapterError, match="NaN"):
        ma.ego_from_odometry(odom)
    objects = _objects(RCLPY)
    objects.markers[1].pose.position.y = float("inf")
    frame, warnings = ma.objects_from_markers(objects)
    assert len(frame.objects) == len(examples.traffic(0, 0).objects) - 1
    assert any("non-finite" in w for w in warnings)


def test_malformed_map_markers_are_skipped_with_warnings():
    lane_map = LaneMap(lanes=[Lane(1, [[0, 0], [10, 0]])])
    msg = ma.lane_map_to_markers(lane_map, 0, RCLPY)
    bad = ma.lane_map_to_markers(LaneMap(lanes=[Lane(2, [[0, 0], [1, 0]])]), 0, RCLPY).markers[1]
    bad.ns, bad.id = "unknown_layer", 9
    single = ma.lane_map_to_markers(LaneMap(lanes=[Lane(3, [[0, 0], [1, 0]])]), 0, RCLPY).markers[1]
    single.points = single.points[:1]
    msg.markers.extend([bad, single])
    back, warnings = ma.lane_map_from_markers(msg)
    assert [lane.lane_id for lane in back.lanes] == [1]
    assert len(warnings) == 2


def test_image_with_inconsistent_size_is_rejected():
    img = _image(RCLPY)
    img.step = 5
    with pytest.raises(ma.AdapterError, match="step"):
        ma.bev_from_image(img)
    img = _image(RCLPY)
    img.encoding = "rgb8"
    with pytest.raises(ma.AdapterError, match="encoding"):
        ma.bev_from_image(img)


def test_states_are_paired_by_identical_header():
    img, states = _image(RCLPY), _states(RCLPY)
    assert to_plain(img.header) == to_plain(states.header)
    stamp, values, pose = ma.states_from_msg(states)
    assert (pose.x_m, pose.y_m, pose.yaw_rad) == (1.5, -2.0, 0.25)
    assert stamp == ma.bev_from_image(img)[0]
    assert values.tolist() == pytest.approx([0.5 * i for i in range(len(STATE_NAMES))])


def test_states_are_picked_by_name_and_a_missing_one_is_named():
    from vtt_ros.bev.states import LEGACY_STATE_NAMES

    msg = _states(RCLPY)
    assert "speed_limit_mps" in list(msg.name)
    _stamp, legacy, _pose = ma.states_from_msg(msg, LEGACY_STATE_NAMES)
    assert legacy.tolist() == pytest.approx([0.5 * i for i in range(7)])
    old = ma.states_to_msg(np.arange(7, dtype=np.float32), EgoPose(0.0, 0.0, 0.0), 5, RCLPY,
                           names=LEGACY_STATE_NAMES)  # as published before speed_limit_mps existed
    assert ma.states_from_msg(old, LEGACY_STATE_NAMES)[1].tolist() == list(range(7))
    with pytest.raises(ma.AdapterError, match=r"missing states \['speed_limit_mps'\]"):
        ma.states_from_msg(old)


def test_empty_objects_message_needs_a_stamp():
    empty = RCLPY.new("visualization_msgs/msg/MarkerArray")
    with pytest.raises(ma.AdapterError, match="stamp"):
        ma.objects_from_markers(empty)
    frame, _ = ma.objects_from_markers(ma.objects_to_markers(ObjectsFrame(5, []), RCLPY))
    assert frame.stamp_ns == 5 and frame.objects == []


def test_strict_rosbags_rejects_fastcdr_tail_and_lenient_reader_accepts_it():
    raw = serialize_message(_states(RCLPY))
    from rosbags.serde import SerdeError

    with pytest.raises(SerdeError):
        TYPESTORE.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
    assert list(deserialize_cdr(raw, "sensor_msgs/msg/JointState").name) == [*STATE_NAMES, *POSE_NAMES]


def test_trajectory_stamps_carry_speed_and_bad_paths_are_rejected():
    traj = ma.trajectory_from_path(_trajectory(RCLPY))
    assert traj.t_s.tolist() == pytest.approx([0.5 * k for k in range(1, 13)])
    expected = np.hypot(np.diff(3 * traj.t_s), np.diff(0.1 * traj.t_s**2)) / 0.5
    np.testing.assert_allclose(traj.speed_mps[:-1], expected, rtol=1e-9)
    path = _trajectory(RCLPY)
    path.poses[3].header.stamp = path.poses[2].header.stamp
    with pytest.raises(ma.AdapterError, match="increase"):
        ma.trajectory_from_path(path)
    path.poses = path.poses[:1]
    with pytest.raises(ma.AdapterError, match="poses"):
        ma.trajectory_from_path(path)
