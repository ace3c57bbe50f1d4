"""Record topics of the running stack into an output rosbag2 (mcap), raw CDR as received, with counts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer

from msg_adapters import jazzy_typestore
from msg_adapters.factory import rclpy_class
from vtt_ros.logs.writer import offered_qos
from vtt_ros.topics import LATCHED_INPUT_NAMES

RECORD_DEPTH = 1000


class BagRecorder:
    """Subscribes ``topics`` (topic -> (msgtype, QoS)) with raw callbacks and writes every message.

    The bag time of a message is the harness's simulated clock when it arrived (``clock_ns()``).
    """

    def __init__(self, node: Node, out_path: Path, topics: dict[str, tuple[str, QoSProfile]],
                 clock_ns: Any, written: dict[str, str] | None = None) -> None:
        """``topics`` are subscribed and recorded; ``written`` (topic -> msgtype) are only written by
        :meth:`write` (the harness's own inputs)."""
        self.writer = Writer(Path(out_path), version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.clock_ns = clock_ns
        self.counts: dict[str, int] = dict.fromkeys(topics, 0)
        self.last: dict[str, bytes] = {}
        self._connections = {}
        typestore = jazzy_typestore()
        for topic, msgtype in (written or {}).items():
            self._add_connection(topic, msgtype, topic in LATCHED_INPUT_NAMES, typestore)
            self.counts[topic] = 0
        for topic, (msgtype, qos) in topics.items():
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            self._add_connection(topic, msgtype, latched, typestore)
            # deep queue: a recorder must not drop a burst (the publisher's depth-1 latch is for late joiners)
            record_qos = QoSProfile(depth=RECORD_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=qos.durability)
            node.create_subscription(rclpy_class(msgtype), topic, self._callback(topic), record_qos, raw=True)

    def _add_connection(self, topic: str, msgtype: str, latched: bool, typestore: Any) -> None:
        self._connections[topic] = self.writer.add_connection(
            topic, msgtype, typestore=typestore, serialization_format="cdr",
            offered_qos_profiles=[offered_qos(latched)])

    def _callback(self, topic: str) -> Any:
        def on_message(raw: bytes) -> None:
            self.writer.write(self._connections[topic], int(self.clock_ns()), bytes(raw))
            self.counts[topic] += 1
            self.last[topic] = bytes(raw)
        return on_message

    def write(self, topic: str, stamp_ns: int, raw: bytes) -> None:
        """Write a message the harness itself published (inputs), so the output bag is self-contained."""
        self.writer.write(self._connections[topic], int(stamp_ns), raw)
        self.counts[topic] += 1

    def close(self) -> None:
        self.writer.close()
