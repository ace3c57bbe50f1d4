"""Small helpers shared by the rclpy node shells: QoS profiles (per vtt_ros.topics role), guarded callbacks, main()."""

from __future__ import annotations

import difflib
import functools
import gc
import re
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rclpy.clock import JumpHandle, JumpThreshold
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from vtt_ros import topics
from vtt_ros.units import NS_PER_S

# Latched inputs/outputs (map, route, cost maps): one message, kept for late joiners (like nav2's map).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Streams (perception, odometry, BEV): reliable so that bag replay loses nothing, small queue so that a slow
# consumer sees the newest data rather than a backlog.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# /diagnostics: rclpy's default profile at depth 10 (reliable, volatile), as every ROS node publishes it.
DIAGNOSTICS_QOS = QoSProfile(depth=10)
# vtt_ros.topics names each topic's QoS role; this maps the role to its profile.
QOS_BY_ROLE = {topics.LATCHED: LATCHED_QOS, topics.STREAM: STREAM_QOS, topics.DIAGNOSTICS: DIAGNOSTICS_QOS}



def qos_of(topic: topics.Topic) -> QoSProfile:
    """The QoS profile of ``topic``'s role."""
    return QOS_BY_ROLE[topic.qos]


WARN_THROTTLE_S = 2.0


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
THROTTLE_KEY_CHARS = 100


def throttle_key(text: str) -> str:
    """The kind of a message: its text with every number replaced by ``#`` (the same warning with other numbers
    - an age, a stamp, a count - is the same kind), cut to THROTTLE_KEY_CHARS characters."""
    return _NUMBER.sub("#", text)[:THROTTLE_KEY_CHARS]


class WarningThrottle:
    """Log each kind of warning at most once per ``period_s`` (rclpy's throttle is per call site, which would
    let one noisy problem hide all others). The kind is ``throttle_key(kind or text)``: numbers never make a
    new kind, also not in an explicit ``kind``."""

    def __init__(self, node: Node, period_s: float = WARN_THROTTLE_S) -> None:
        self.node = node
        self.period_ns = int(period_s * NS_PER_S)
        self._last_ns: dict[str, int] = {}

    def __call__(self, text: str | None, kind: str | None = None) -> None:
        if not text:
            return
        key = throttle_key(kind or text)
        now = time.monotonic_ns()
        if now - self._last_ns.get(key, -self.period_ns) >= self.period_ns:
            self._last_ns[key] = now
            self.node.get_logger().warning(text)


def guarded(callback: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a node callback so that an unexpected exception is logged instead of killing the node."""

    @functools.wraps(callback)
    def wrapper(self: Node, *args: Any) -> Any:
        try:
            return callback(self, *args)
        except Exception as err:  # noqa: BLE001 - a node must survive any bad input
            self.get_logger().error(f"{callback.__name__} failed: {type(err).__name__}: {err}",
                                    throttle_duration_sec=WARN_THROTTLE_S)
            return None

    return wrapper


def on_clock_jump(node: Node, threshold_s: float, callback: Callable[[Any], None]) -> JumpHandle:
    """Call ``callback(jump)`` when the node's ROS clock jumps by more than ``threshold_s`` either way, or changes
    source (use_sim_time: the first /clock, a bag played again or looped). Keep the returned handle alive."""
    jump_ns = int(threshold_s * NS_PER_S)
    return node.get_clock().create_jump_callback(
        JumpThreshold(min_forward=Duration(nanoseconds=jump_ns), min_backward=Duration(nanoseconds=-jump_ns),
                      on_clock_change=True), post_callback=callback)


def create_output_publisher(node: Node, msg_type: type, topic: str, qos: QoSProfile | int) -> Publisher:
    """``node.create_publisher`` without rclpy's default QoS-event handlers (incompatible QoS / type).

    Each handler is a waitable that every executor wake-up re-enters, re-adds and re-polls in Python: the
    planner's 17 publishers alone brought 34 of them, and wait-set bookkeeping was ~40 % of the one-process
    stack's interpreter time at 20 Hz input (py-spy --gil). A mismatched subscriber (e.g. RViz asking for
    another durability) still reports the incompatibility on its side; the nodes' subscriptions keep theirs."""
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def freeze_startup_objects() -> None:
    """Exempt everything alive after start-up (modules, torch, the model, the node) from the cyclic garbage
    collector: ``gc.collect()`` then ``gc.freeze()``.

    Without it the collector's full (generation 2) passes walk the ~200k objects that torch and rclpy leave
    behind, and they stop a node for 60-250 ms every few seconds (measured at 20 Hz input: runs of
    3-7 consecutive frames skipped). Objects created later are still collected; only the start-up set is
    never rescanned. Call again after replacing a large part of the heap (the planner's model)."""
    gc.collect()
    gc.freeze()


class UndeclaredParameterError(ParameterNotDeclaredException):
    """A set request names a parameter the node does not have: the reason says which, suggests the nearest
    declared names and where the list is. A ParameterNotDeclaredException, so rclpy's parameter services answer
    it as a refusal with this text as the reason (rclpy's own message lists the names as ``[]``: it passes on a
    generator that ``any()`` has already consumed)."""

    def __init__(self, node_name: str, unknown: list[str], declared: list[str]) -> None:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, declared, n=3, cutoff=0.6)
            hints.append(f"'{name}'" + (f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""))
        Exception.__init__(self, f"{node_name} has no parameter {', '.join(hints)}; `{node_name} --help` lists "
                                 "its parameters with defaults and ranges")
        self.unknown = unknown


def explain_undeclared_parameters(node: Node) -> None:
    """Make ``node`` refuse a set of an undeclared parameter with :class:`UndeclaredParameterError` (its name,
    the nearest declared names, where to look) instead of rclpy's ``Invalid access to undeclared
    parameter(s): []``. Replaces the node's own ``_check_undeclared_parameters`` (rclpy 7.1's check, which the
    parameter services reach through ``set_parameters_atomically``); nodes allowing undeclared parameters keep
    rclpy's behaviour."""
    original = node._check_undeclared_parameters

    def check(self: Node, parameter_list: list) -> None:
        unknown = [p.name for p in parameter_list if getattr(p, "name", None) not in self._parameters]
        if unknown and not self._allow_undeclared_parameters:
            raise UndeclaredParameterError(self.get_name(), unknown, sorted(self._parameters))
        original(parameter_list)

    node._check_undeclared_parameters = types.MethodType(check, node)


def _help_rows(node_factory: Callable[[], Node]) -> list[dict[str, str]] | None:
    """The ``--help`` rows of the ``PARAMETERS`` table of the module that defines the node class (every node shell
    declares its parameters there, vtt_ros.nodes.params); None without one."""
    from vtt_ros.nodes.params import help_rows

    table = getattr(sys.modules.get(getattr(node_factory, "__module__", ""), None), "PARAMETERS", None)
    return help_rows(table) if table else None


def run_node(node_factory: Callable[[], Node], args: list[str] | None = None, description: str = "") -> None:
    """Jazzy-style main: parse --help, confine DDS, init, spin until Ctrl-C / shutdown, always clean up."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    from vtt_ros.dds import confine_this_process
    from vtt_ros.nodes.node_help import build_parser

    argv = sys.argv if args is None else args
    # the console scripts answer --help before importing the node (vtt_ros.nodes.node_help); this is the same help
    # from the live table, for ``python -m vtt_ros.nodes.<node>``
    parser = build_parser(Path(argv[0]).name.removesuffix(".py"), description, _help_rows(node_factory))
    parser.parse_args(remove_ros_args(argv)[1:])
    confine_this_process()
    rclpy.init(args=argv)
    node = node_factory()
    explain_undeclared_parameters(node)
    freeze_startup_objects()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
