"""Publish a rosbag2 log's recorded messages to the running stack, in bag order, with the topics' proper QoS.

Messages go out as the bag's CDR bytes (rclpy publishes serialized messages as they are), so the nodes see
exactly what was recorded and the harness spends no time converting.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader

from msg_adapters import jazzy_typestore
from msg_adapters.factory import rclpy_class
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS
from vtt_ros.topics import LATCHED_INPUT_NAMES, LOG_INPUTS

INPUT_TOPICS = tuple(t.name for t in LOG_INPUTS)


def read_raw(bag: Path, topics: tuple[str, ...] = INPUT_TOPICS) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield (topic, msgtype, bag_time_ns, raw CDR) for the selected topics, in bag order."""
    with AnyReader([Path(bag)], default_typestore=jazzy_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for connection, t_ns, raw in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, t_ns, bytes(raw)


class BagPlayer:
    """Publishers for a bag's input topics on ``node``; :meth:`publish` sends one recorded message."""

    def __init__(self, node: Node, topics: dict[str, str]) -> None:
        """``topics``: topic -> ROS type name (e.g. from :func:`bag_topics`)."""
        self.publishers = {
            topic: node.create_publisher(rclpy_class(msgtype), topic,
                                         LATCHED_QOS if topic in LATCHED_INPUT_NAMES else STREAM_QOS)
            for topic, msgtype in topics.items()}
        self._types = {topic: rclpy_class(msgtype) for topic, msgtype in topics.items()}
        self.published: dict[str, int] = dict.fromkeys(topics, 0)

    def publish(self, topic: str, raw: bytes) -> None:
        """Publish one recorded message (its CDR bytes)."""
        self.publishers[topic].publish(bytes(raw))
        self.published[topic] += 1

    def message(self, topic: str, raw: bytes) -> Any:
        """``raw`` as the topic's rclpy message (for callers that need the fields)."""
        return deserialize_message(raw, self._types[topic])


def bag_topics(bag: Path, topics: tuple[str, ...] = INPUT_TOPICS) -> dict[str, str]:
    """topic -> msgtype of the selected topics present in ``bag``."""
    with AnyReader([Path(bag)], default_typestore=jazzy_typestore()) as reader:
        return {c.topic: c.msgtype for c in reader.connections if c.topic in topics}
