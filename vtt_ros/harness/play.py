"""``vtt-play BAG``: play a rosbag2 log into a running stack - this project's ``ros2 bag play``.

The bag's messages go out as their recorded CDR bytes, each topic with the QoS it was recorded with
(``offered_qos_profiles`` in the bag's metadata: a transient-local map or route stays latched for late
subscribers), paced by the bag's timestamps at ``--rate``. ``--clock`` publishes the playback time on ``/clock``
(``rosgraph_msgs/Clock``) at ``--clock-hz`` and right before every message, so nodes started with
``use_sim_time:=true`` see each message at its own stamp; the bag's own ``/clock`` is then not replayed.

A progress line goes to stderr. Ctrl-C stops cleanly. Start the stack with ``use_sim_time:=true`` and play with
``--clock``: without a simulated clock the nodes compare the bag's old stamps with the wall clock and report
``odometry is stale``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from vtt_ros import topics
from vtt_ros.cli_format import HelpFormatter

CLOCK_TOPIC = topics.CLOCK.name
DEFAULT_CLOCK_HZ = 40.0  # ros2 bag play's default --clock rate
PROGRESS_PERIOD_S = 0.25


class PlayError(ValueError):
    """The bag or the options cannot be played (clear message for the command line)."""


@dataclass(frozen=True)
class TopicQos:
    """The QoS a topic was recorded with (rclpy-free, from the bag's metadata)."""

    depth: int = 10
    reliable: bool = True
    transient_local: bool = False


@dataclass
class BagIndex:
    """What is in a bag: topic -> (type, recorded QoS), start / end stamps in ns, message count."""

    path: Path
    topics: dict[str, tuple[str, TopicQos]] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0


def parse_remaps(remaps: Sequence[str]) -> dict[str, str]:
    """``["FROM:=TO", ...]`` -> {FROM: TO}; raises PlayError on a malformed rule."""
    out = {}
    for rule in remaps:
        source, sep, target = rule.partition(":=")
        if not sep or not source.startswith("/") or not target.startswith("/"):
            raise PlayError(f"--remap needs FROM:=TO with absolute topic names (e.g. /odom:=/localization/odometry),"
                            f" not '{rule}'")
        out[source] = target
    return out


def _qos_from_metadata(profiles: Any) -> TopicQos:
    """rosbags' ``offered_qos_profiles`` (a list of Qos, possibly empty) -> TopicQos (defaults if unknown)."""
    if not profiles:
        return TopicQos()
    qos = profiles[0]
    def name(policy: Any) -> str:
        return getattr(policy, "name", str(policy)).upper()

    depth = int(getattr(qos, "depth", 10) or 10)
    return TopicQos(depth=max(1, depth), reliable=name(qos.reliability) != "BEST_EFFORT",
                    transient_local=name(qos.durability) == "TRANSIENT_LOCAL")


def index_bag(path: Path | str) -> BagIndex:
    """Read a bag's connections and time range (no messages are deserialised)."""
    from rosbags.highlevel import AnyReader

    from msg_adapters import jazzy_typestore

    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise PlayError(f"not a rosbag2 bag (no metadata.yaml): {path}")
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            topics = {c.topic: (c.msgtype, _qos_from_metadata(getattr(c.ext, "offered_qos_profiles", None)))
                      for c in reader.connections}
            return BagIndex(path, topics, reader.start_time, reader.end_time, reader.message_count)
    except Exception as err:  # rosbags raises several reader error types
        raise PlayError(f"cannot read bag {path}: {err}") from err


def select_topics(index: BagIndex, wanted: Sequence[str] | None, clock: bool) -> list[str]:
    """The bag topics to play: ``wanted`` (all if None; unknown names are an error), without the bag's
    ``/clock`` when the player publishes its own."""
    if wanted:
        unknown = sorted(set(wanted) - set(index.topics))
        if unknown:
            raise PlayError(f"topics not in the bag: {unknown} (the bag has {sorted(index.topics)})")
    chosen = list(wanted) if wanted else sorted(index.topics)
    return [t for t in chosen if not (clock and t == CLOCK_TOPIC)]


def wall_offset_s(bag_ns: int, first_ns: int, rate: float) -> float:
    """Seconds after the start of a pass at which the message stamped ``bag_ns`` is due."""
    return max(0.0, (bag_ns - first_ns) / 1e9 / rate)


def read_messages(index: BagIndex, topics: Sequence[str], start_ns: int) -> Iterator[tuple[str, int, bytes]]:
    """(topic, bag_time_ns, raw CDR) in bag order from ``start_ns``; transient-local messages recorded before
    ``start_ns`` (a map, a route) are yielded first, stamped ``start_ns``, so ``--start-offset`` keeps them."""
    from rosbags.highlevel import AnyReader

    from msg_adapters import jazzy_typestore

    with AnyReader([index.path], default_typestore=jazzy_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        latched_before: dict[str, bytes] = {}
        started = False
        for connection, t_ns, raw in reader.messages(connections=connections):
            if t_ns < start_ns:
                if index.topics[connection.topic][1].transient_local:
                    latched_before[connection.topic] = bytes(raw)
                continue
            if not started:
                started = True
                for topic, data in latched_before.items():
                    yield topic, start_ns, data
            yield connection.topic, t_ns, bytes(raw)
        if not started:
            for topic, data in latched_before.items():
                yield topic, start_ns, data


class Progress:
    """One status line on stderr, rewritten in place on a terminal, a line every few seconds otherwise."""

    def __init__(self, index: BagIndex, rate: float, stream: TextIO = sys.stderr) -> None:
        self.index, self.rate, self.stream = index, rate, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last = 0.0

    def update(self, bag_ns: int, sent: int, loop: int, force: bool = False) -> None:
        now = time.monotonic()
        period = PROGRESS_PERIOD_S if self.tty else 5.0
        if not force and now - self._last < period:
            return
        self._last = now
        done = (bag_ns - self.index.start_ns) / 1e9
        total = (self.index.end_ns - self.index.start_ns) / 1e9
        text = (f"[vtt-play] {done:6.2f} / {total:.2f} s  x{self.rate:g}  {sent} messages"
                + (f"  pass {loop}" if loop > 1 else ""))
        self.stream.write(("\r" + text) if self.tty else text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _rclpy_qos(qos: TopicQos) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local
                      else DurabilityPolicy.VOLATILE)


class Player:
    """Publishers for the chosen topics on one rclpy node; :meth:`play` runs one pass over the bag."""

    def __init__(self, node: Any, index: BagIndex, topics: Sequence[str], remaps: dict[str, str], rate: float,
                 clock_hz: float | None) -> None:
        from msg_adapters.factory import rclpy_class

        self.node, self.index, self.topics, self.rate = node, index, list(topics), rate
        self.clock_period_s = 1.0 / clock_hz if clock_hz else None
        self.publishers = {t: node.create_publisher(rclpy_class(index.topics[t][0]), remaps.get(t, t),
                                                    _rclpy_qos(index.topics[t][1])) for t in self.topics}
        self.clock_pub = node.create_publisher(rclpy_class("rosgraph_msgs/msg/Clock"), CLOCK_TOPIC, 10) \
            if clock_hz else None
        self.sent = 0

    def publish_clock(self, bag_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.clock_pub.publish(msg)

    def play(self, start_ns: int, progress: Progress | None, loop: int = 1) -> None:
        """Publish every message of one pass from ``start_ns``, paced by wall time."""
        wall_start = time.monotonic()
        next_clock_s = 0.0
        for topic, t_ns, raw in read_messages(self.index, self.topics, start_ns):
            due_s = wall_offset_s(t_ns, start_ns, self.rate)
            while True:  # wait for the message, ticking the clock meanwhile
                elapsed_s = time.monotonic() - wall_start
                if self.clock_pub is not None and next_clock_s <= min(elapsed_s, due_s):
                    self.publish_clock(start_ns + int(next_clock_s * self.rate * 1e9))
                    next_clock_s += self.clock_period_s
                    continue
                if elapsed_s >= due_s:
                    break
                wake_s = min(due_s, next_clock_s) if self.clock_pub is not None else due_s
                time.sleep(max(0.0, min(wake_s - elapsed_s, 0.05)))
            if self.clock_pub is not None:
                self.publish_clock(t_ns)  # the nodes see the message at its own stamp
            self.publishers[topic].publish(raw)
            self.sent += 1
            if progress is not None:
                progress.update(t_ns, self.sent, loop)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vtt-play", formatter_class=HelpFormatter,
        description="Play a rosbag2 bag into a running stack (like ros2 bag play): recorded QoS, bag pacing, "
                    "optional /clock.\nStart the nodes with use_sim_time:=true and play with --clock: without a "
                    "simulated clock the nodes\ncompare the bag's old stamps with the wall clock and report "
                    "'odometry is stale'.")
    parser.add_argument("bag", type=Path, help="rosbag2 folder (with metadata.yaml)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (2 = twice as fast)")
    parser.add_argument("--loop", action="store_true", help="play again from the start until Ctrl-C")
    parser.add_argument("--clock", action="store_true",
                        help="publish the playback time on /clock (the bag's own /clock is then not replayed)")
    parser.add_argument("--clock-hz", type=float, default=DEFAULT_CLOCK_HZ,
                        help="with --clock: /clock rate between messages, Hz")
    parser.add_argument("--start-offset", type=float, default=0.0,
                        help="start this many seconds into the bag (latched topics recorded earlier still go out)")
    parser.add_argument("--topics", nargs="+", default=None, help="play only these topics (default: all)")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                        help="publish topic FROM as TO (repeatable)")
    parser.add_argument("--delay", type=float, default=0.5,
                        help="wait this long after creating the publishers (discovery), s")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="before playing, wait up to S seconds until every played topic has a subscriber")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    return parser


def check_args(args: argparse.Namespace, index: BagIndex) -> None:
    if not args.rate > 0:
        raise PlayError(f"--rate must be > 0, not {args.rate}")
    if args.clock and not args.clock_hz > 0:
        raise PlayError(f"--clock-hz must be > 0, not {args.clock_hz}")
    if args.start_offset < 0 or args.start_offset * 1e9 > index.end_ns - index.start_ns:
        raise PlayError(f"--start-offset must be within the bag's "
                        f"{(index.end_ns - index.start_ns) / 1e9:.2f} s, not {args.start_offset}")
    if args.delay < 0:
        raise PlayError(f"--delay must be >= 0, not {args.delay}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        index = index_bag(args.bag)
        check_args(args, index)
        topics = select_topics(index, args.topics, args.clock)
        remaps = parse_remaps(args.remap)
    except PlayError as err:
        print(f"vtt-play: error: {err}", file=sys.stderr)
        return 2
    return _run(args, index, topics, remaps)


def _wait_for_subscribers(node: Any, topics: list[str], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        missing = [t for t in topics if node.count_subscribers(t) == 0]
        if not missing:
            return
        time.sleep(0.05)
    print(f"vtt-play: no subscriber after {timeout_s:g} s on {missing}; playing anyway", file=sys.stderr)


def _run(args: argparse.Namespace, index: BagIndex, topics: list[str], remaps: dict[str, str]) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from vtt_ros.dds import confine_this_process

    confine_this_process()  # the shipped SHM-only profile unless the user chose one
    # Ctrl-C as a plain KeyboardInterrupt: rclpy's own handler shuts the context down at once, and a publish in
    # flight then fails with "publisher's context is invalid" (exit 1) before the interrupt reaches the loop
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # ... and even when started with SIGINT ignored (a background job of a script inherits that): Ctrl-C and a
    # SIGTERM both stop the playback cleanly
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    node = rclpy.create_node("vtt_play")
    progress = None if args.quiet else Progress(index, args.rate)
    start_ns = index.start_ns + int(args.start_offset * 1e9)
    try:
        player = Player(node, index, topics, remaps, args.rate, args.clock_hz if args.clock else None)
        time.sleep(args.delay)
        if args.wait_for_subscribers > 0:
            _wait_for_subscribers(node, [remaps.get(t, t) for t in topics], args.wait_for_subscribers)
        loop = 1
        while True:
            player.play(start_ns, progress, loop)
            if not args.loop:
                break
            loop += 1
        if progress is not None:
            progress.update(index.end_ns, player.sent, loop, force=True)
        time.sleep(0.2)  # let the last messages leave before the participant goes
    except KeyboardInterrupt:
        pass
    finally:
        if progress is not None:
            progress.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
