"""msg_adapters.control: TwistStamped + JointState for a ControlCommand, both message flavours, CDR interop."""

from __future__ import annotations

import math

import pytest
from msg_values import to_plain
from rclpy.serialization import deserialize_message, serialize_message

import msg_adapters as ma
from msg_adapters.control import command_from_msgs, command_to_actuation, command_to_twist
from msg_adapters.factory import deserialize_cdr, rclpy_class
from vtt_ros.control import ACTUATION_NAMES, ControlCommand

RCLPY = ma.RclpyFactory()
ROSBAGS = ma.rosbags_factory()
TYPESTORE = ma.jazzy_typestore()
CMD = ControlCommand(12 * 10**9 + 345, -1.25, 0.0625, 0.0224, 7.5, 0.168)


@pytest.mark.parametrize("factory", [RCLPY, ROSBAGS], ids=["rclpy", "rosbags"])
def test_round_trip_keeps_every_field_and_the_shared_header(factory):
    twist, actuation = command_to_twist(CMD, factory), command_to_actuation(CMD, factory)
    assert twist.header == actuation.header and twist.header.frame_id == "base_link"
    assert list(actuation.name) == list(ACTUATION_NAMES)
    assert len(actuation.velocity) == 0 and len(actuation.effort) == 0
    back = command_from_msgs(actuation, twist)
    for name in ("stamp_ns", "accel_mps2", "steering_rad", "curvature_1pm", "speed_mps", "yaw_rate_radps"):
        assert getattr(back, name) == pytest.approx(getattr(CMD, name)), name
    assert twist.twist.linear.y == twist.twist.angular.x == 0.0


@pytest.mark.parametrize("msgtype,build", [("geometry_msgs/msg/TwistStamped", command_to_twist),
                                          ("sensor_msgs/msg/JointState", command_to_actuation)])
def test_flavours_are_equal_and_cdr_interoperates(msgtype, build):
    from_rclpy, from_rosbags = build(CMD, RCLPY), build(CMD, ROSBAGS)
    assert to_plain(from_rclpy) == to_plain(from_rosbags)
    raw = TYPESTORE.serialize_cdr(from_rosbags, msgtype)
    assert to_plain(deserialize_message(bytes(raw), rclpy_class(msgtype))) == to_plain(from_rclpy)
    assert to_plain(deserialize_cdr(serialize_message(from_rclpy), msgtype)) == to_plain(from_rosbags)


def test_actuation_alone_reads_without_speed():
    cmd = command_from_msgs(command_to_actuation(CMD, RCLPY))
    assert cmd.accel_mps2 == pytest.approx(-1.25) and math.isnan(cmd.speed_mps)


def test_malformed_commands_are_rejected_with_reason():
    msg = command_to_actuation(CMD, RCLPY)
    msg.name = ["accel_mps2", "steering_angle_rad"]
    with pytest.raises(ma.AdapterError, match="names but"):
        command_from_msgs(msg)
    msg.position = [0.0, 0.0]
    with pytest.raises(ma.AdapterError, match="missing"):
        command_from_msgs(msg)
    nan = command_to_actuation(ControlCommand(0, math.nan, 0.0, 0.0, 0.0, 0.0), RCLPY)
    with pytest.raises(ma.AdapterError, match="NaN"):
        command_from_msgs(nan)
    other = command_to_twist(ControlCommand(1, 0.0, 0.0, 0.0, 0.0, 0.0), RCLPY)
    with pytest.raises(ma.AdapterError, match="stamp"):
        command_from_msgs(command_to_actuation(CMD, RCLPY), other)
