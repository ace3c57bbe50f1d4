"""``/clock`` (rosgraph_msgs/Clock)."""

from __future__ import annotations

from typing import Any

from msg_adapters.common import ns_to_stamp, stamp_to_ns
from msg_adapters.factory import MessageFactory


def clock_to_msg(stamp_ns: int, factory: MessageFactory) -> Any:
    """Simulated time -> rosgraph_msgs/Clock."""
    return factory.new("rosgraph_msgs/msg/Clock", clock=ns_to_stamp(factory, stamp_ns))


def clock_from_msg(msg: Any) -> int:
    """rosgraph_msgs/Clock -> integer nanoseconds."""
    return stamp_to_ns(msg.clock)
