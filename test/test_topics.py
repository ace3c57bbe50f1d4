"""vtt_ros.topics: the public topic interface (names users remap / record), unique names, known roles."""

from vtt_ros import topics


def test_names_are_the_documented_interface():
    assert topics.ODOMETRY.name == "/localization/odometry" and topics.MAP.name == "/map/lanes"
    assert topics.TRAJECTORY.name == "/planning/trajectory" and topics.ACTUATION.name == "/control/actuation"
    assert [t.name for t in topics.COST_MAPS][::11] == ["/planning/cost_map_00", "/planning/cost_map_11"]
    assert topics.LATCHED_INPUT_NAMES == {"/map/lanes", "/planning/route"}


def test_every_topic_named_once_with_a_known_role():
    every = [v for v in vars(topics).values() if isinstance(v, topics.Topic)] + list(topics.COST_MAPS)
    assert len({t.name for t in every}) == len(every) == 6 + 3 + 1 + 12 + 2 + 2 + 3
    assert {t.qos for t in every} == {topics.LATCHED, topics.STREAM, topics.DIAGNOSTICS}
    assert all(t.msg_type.count("/msg/") == 1 for t in every)


def test_every_role_has_a_profile():
    from rclpy.qos import DurabilityPolicy

    from vtt_ros.nodes.common import QOS_BY_ROLE, qos_of

    assert set(QOS_BY_ROLE) == {topics.LATCHED, topics.STREAM, topics.DIAGNOSTICS}
    assert qos_of(topics.MAP).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos_of(topics.ODOMETRY).durability == DurabilityPolicy.VOLATILE
