"""Drive the real stack (a ``vtt-stack`` process) from a log, in simulated time, as fast as it answers.

- open-loop: publish the recorded inputs stamp by stamp (lock-step: the next stamp goes out when the plan of
  this one is in), record every output, return the plans.
- log-sim: the ego is simulated: each 0.1 s step publishes the log's perception / lights at that time and the
  simulated odometry, waits for the plan and for the controller's command for that plan (controller_node runs
  ``lockstep``: one command per plan, at the plan's stamp), and moves the ego with that command through the
  kinematic bicycle. Other agents replay the log.
- world-sim: the same loop, but other agents come from the log's SUMO world (restarted from its saved state),
  where the ego vehicle is moved to the simulated pose each step, so traffic reacts to it.

No wall-clock sleeps pace the replay; a missing answer within ``answer_timeout_s`` is a loss and fails loudly.

Deterministic: the same replay twice gives identical plans, commands and metrics. Every node's output depends
only on its inputs, never on arrival timing: within one stamp perception and lights go out before the odometry
that triggers the frame (bev_node draws when that stamp's perception is in, as the training samples are made);
planner_node plans each frame with the very perception and light frames bev_node drew it from (it waits for
them, ``input_sync_timeout_s``); the controller answers plans in lock-step instead of on a timer; and its solver
gets no wall-time limit (``solver.time_limit_s: 0``, ``solver.max_iter`` still bounds a solve), which under load
would cut solves short at different iterations.
"""

from __future__ import annotations

import functools
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import serialize_message

import msg_adapters as ma
from msg_adapters.control import command_from_msgs
from msg_adapters.diagnostics import diagnostics_to_health
from msg_adapters.factory import rclpy_class
from vtt_ros import topics
from vtt_ros.bev.costmap import grid_to_bev
from vtt_ros.control.bicycle import KinematicBicycle
from vtt_ros.dds import confine_this_process, confined_env, reserve_private_domain
from vtt_ros.fanout import beat
from vtt_ros.geometry import arc_lengths, project
from vtt_ros.harness.player import BagPlayer, read_raw
from vtt_ros.harness.recorder import BagRecorder
from vtt_ros.logs.reader import LogData
from vtt_ros.metrics.episode import ClosedLoopConfig
from vtt_ros.nodes.common import QOS_BY_ROLE, STREAM_QOS, freeze_startup_objects
from vtt_ros.scene import EgoState, ObjectsFrame, Route, TrafficLightsFrame, Trajectory, VehicleGeometry
from vtt_ros.units import NS_PER_S

SIM_STEP_NS = NS_PER_S // 10
PLANNER_STATUS = "vtt_ros/planner_node"  # planner_node's DiagnosticStatus name
ROUTE_DONE_M = ClosedLoopConfig.route_end_tolerance_m  # the route is done this close to its end
ROUTE_DONE_LATERAL_M = ClosedLoopConfig.route_lateral_m  # ... with the rear axle this close to the route
REPORT_QOS = QoSProfile(depth=100)  # volatile like /diagnostics itself, deep enough for pipelined frames
REPORT_WAIT_S = 5.0  # the planner's per-frame report follows its plan at once; this only bounds a lost one
# every node of the stack in replays (each takes the ones it declares): controller_node one command per plan at
# the plan's stamp with no wall-time limit on a solve; the harness waits for every frame (a lost one fails
# loudly), so no starvation stops; planner_node waits for the perception a frame was drawn from however loaded
# the machine is (only a lost message would cost this wait)
REPLAY_PARAMS = {"lockstep": "true", "solver.time_limit_s": "0.0", "liveness.frame_deadline_s": "0.0",
                 "input_sync_timeout_s": "20.0"}
RECORD_QOS = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
COST_TOPICS = [t.name for t in topics.GRIDS]
# topic -> (msgtype, QoS) of every stack output the harness records
OUTPUT_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    t.name: (t.msg_type, QOS_BY_ROLE[t.qos])
    for t in (topics.TRAJECTORY, *topics.GRIDS, topics.BEV_STATES, topics.CMD_TWIST, topics.ACTUATION,
              topics.PREDICTED_PATH, topics.DIAGNOSTICS_TOPIC)}
INPUT_TYPES = {t.name: t.msg_type for t in topics.LOG_INPUTS}


def private_domain_id() -> int:
    """A ROS domain in 1..100 (0 and 101+ are left to the user) reserved for this process on this machine."""
    return reserve_private_domain(1, 100)


@functools.cache
def harness_domain_id() -> int:
    """The one private domain of this harness process (harness node + the stacks it starts), so concurrent
    replays and other ROS programs on this machine never see each other's latched plans or nodes.

    Reserved on the first call (the first stack or harness node started), not at import: importing this module
    claims no domain lock.
    """
    return private_domain_id()


class ReplayLossError(RuntimeError):
    """The stack did not answer a published input (a lost message or a dead node)."""


@dataclass
class StackOptions:
    """How to start the stack under test."""

    backend: str = "vtt"
    checkpoint: str = ""
    params_files: list[str] = field(default_factory=list)
    num_threads: int = 1
    extra_params: dict[str, str] = field(default_factory=dict)
    domain_id: int | None = None  # None: this process's harness_domain_id()
    isolated: bool = False  # vtt-stack --isolated: one process per node
    executor: str = "multi-threaded"  # vtt-stack --executor (one-process stack)
    # planner_node's BEV queue: replays publish frames ahead and must lose none (None: the node's default, 1)
    input_queue_depth: int | None = 10


@dataclass
class ReplayResult:
    """What one replay produced (plans in ``map``; ego states of the ego as driven)."""

    plans: dict[int, Trajectory] = field(default_factory=dict)
    cost_maps: dict[int, np.ndarray] = field(default_factory=dict)  # open loop: stamp -> [12, h, w] in 0..1
    ego: list[EgoState] = field(default_factory=list)
    objects: list[ObjectsFrame] = field(default_factory=list)  # what the ego saw (closed loop)
    lights: list[TrafficLightsFrame] = field(default_factory=list)
    # plan stamp -> why a stop replaced the plan (None: the plan was the planner's own), from planner_node's
    # /diagnostics; frames of a planner that does not report are absent
    safe_stops: dict[int, str | None] = field(default_factory=dict)
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    sim_s: float = 0.0


class StackProcess:
    """A ``vtt-stack`` subprocess (use_sim_time, odometry-triggered BEV) under the SHM-only DDS profile, in the
    harness's ROS domain."""

    def __init__(self, options: StackOptions, log_path: Path) -> None:
        args = [sys.executable, "-m", "vtt_ros.nodes.stack", "--executor", options.executor]
        args += ["--isolated"] if options.isolated else []
        for params_file in options.params_files:
            args += ["--params-file", params_file]
        params = {"use_sim_time": "true", "trigger": "odometry", "backend": options.backend,
                  "num_threads": str(options.num_threads), **REPLAY_PARAMS, **options.extra_params}
        if options.checkpoint:
            params["checkpoint"] = options.checkpoint
        if options.input_queue_depth is not None:
            params["input_queue_depth"] = str(options.input_queue_depth)
        args += ["--ros-args"] + [x for k, v in params.items() for x in ("-p", f"{k}:={v}")]
        self.log_path = log_path
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        env = confined_env()
        env["ROS_DOMAIN_ID"] = str(harness_domain_id() if options.domain_id is None else options.domain_id)
        self.proc = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        if self.alive():
            self.proc.send_signal(2)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


class Harness:
    """The harness node: publishes inputs, records outputs into ``out_bag``, waits for the stack's answers."""

    def __init__(self, out_bag: Path, domain_id: int | None = None, answer_timeout_s: float = 20.0,
                 outputs: dict[str, tuple[str, QoSProfile]] | None = None) -> None:
        """``outputs``: the stack topics to subscribe and record (default: all of ``OUTPUT_TOPICS``); the plan
        and the actuation are always subscribed, the cost maps only when listed; ``domain_id`` None: this
        process's ``harness_domain_id()``."""
        confine_this_process()  # the same DDS profile as the stack process, or the user's own for both
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=harness_domain_id() if domain_id is None else domain_id)
        self.node = rclpy.create_node("vtt_replay_harness", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.answer_timeout_s = answer_timeout_s
        self.now_ns = 0
        self.plans: dict[int, Any] = {}
        self.plan_received_ns: dict[int, int] = {}  # plan stamp -> wall time it arrived (latency benchmarks)
        self.commands: dict[int, Any] = {}
        self.cost_maps: dict[int, dict[int, Any]] = {}  # stamp -> step index -> OccupancyGrid
        self.plan_reports: dict[int, str | None] = {}  # plan stamp -> safe-stop reason or None (planner diagnostics)
        self.diagnostics_received = 0  # /diagnostics messages this node's own subscription got (any node's)
        self.node.create_subscription(rclpy_class(topics.DIAGNOSTICS_TOPIC.msg_type), topics.DIAGNOSTICS_TOPIC.name,
                                      self._on_diagnostics, REPORT_QOS)
        # a deep queue: with frames in flight several plans can arrive between two spins (depth 1 would drop them)
        # the answers a replay waits for; wait_ready checks each has matched its publisher in the stack
        self.answer_subscriptions = [
            self.node.create_subscription(rclpy_class(topics.TRAJECTORY.msg_type), topics.TRAJECTORY.name,
                                          self._on_plan, RECORD_QOS),
            self.node.create_subscription(rclpy_class(topics.ACTUATION.msg_type), topics.ACTUATION.name,
                                          self._on_command, STREAM_QOS)]
        self.drawn_stamps: set[int] = set()  # stamps bev_node has drawn (its /planning/bev_states)
        self.answer_subscriptions.append(
            self.node.create_subscription(rclpy_class(topics.BEV_STATES.msg_type), topics.BEV_STATES.name,
                                          lambda m: self.drawn_stamps.add(ma.stamp_to_ns(m.header.stamp)),
                                          STREAM_QOS))
        outputs = OUTPUT_TOPICS if outputs is None else outputs
        for k, topic in enumerate(COST_TOPICS[:12]):
            if topic in outputs:
                self.node.create_subscription(rclpy_class(topics.COST_MAPS[k].msg_type), topic,
                                              lambda m, k=k: self._on_cost_map(k, m), RECORD_QOS)
        self.recorder = BagRecorder(self.node, out_bag, outputs, lambda: self.now_ns, INPUT_TYPES)
        self.player = BagPlayer(self.node, INPUT_TYPES)

    def _on_plan(self, msg: Any) -> None:
        stamp_ns = ma.stamp_to_ns(msg.header.stamp)
        self.plans[stamp_ns] = msg
        self.plan_received_ns.setdefault(stamp_ns, time.time_ns())

    def _on_diagnostics(self, msg: Any) -> None:
        self.diagnostics_received += 1
        for status in diagnostics_to_health(msg):
            stamp = status.values.get("plan_stamp_ns")
            if status.name == PLANNER_STATUS and stamp is not None:
                stopped = status.values.get("safe_stop") == "true"
                self.plan_reports[int(stamp)] = status.values.get("safe_stop_reason", "unknown") if stopped else None

    def plan_report(self, stamp_ns: int, stack: StackProcess) -> tuple[bool, str | None]:
        """(reported, safe-stop reason or None) for the plan of ``stamp_ns``; planner_node sends its diagnostics
        right after the plan, so a short wait suffices (a planner without per-frame reports: not reported)."""
        self.spin_until(lambda: stamp_ns in self.plan_reports or not stack.alive(), REPORT_WAIT_S)
        if stamp_ns not in self.plan_reports:
            return False, None
        return True, self.plan_reports.pop(stamp_ns)

    def _on_cost_map(self, step: int, msg: Any) -> None:
        self.cost_maps.setdefault(ma.stamp_to_ns(msg.header.stamp), {})[step] = msg

    def cost_maps_at(self, stamp_ns: int) -> np.ndarray | None:
        """The 12 cost maps of one plan as float 0..1 ``[12, h, w]`` in BEV layout, or None if not all arrived."""
        maps = self.cost_maps.pop(stamp_ns, {})
        if len(maps) < 12:
            return None
        return np.stack([grid_to_bev(ma.occupancy_to_array(maps[k])[1]).astype(np.float32) / 100.0
                         for k in range(12)])

    def _on_command(self, msg: Any) -> None:
        self.commands[ma.stamp_to_ns(msg.header.stamp)] = msg

    def spin_until(self, predicate: Any, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            beat()  # vtt-replay's stall watchdog: every wait of the harness passes here
            self.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
        return False

    def publish_raw(self, topic: str, stamp_ns: int, raw: bytes) -> None:
        """Publish a recorded message (CDR bytes) and write it to the output bag."""
        if topic == topics.CLOCK.name:
            self.now_ns = stamp_ns
        self.player.publish(topic, raw)
        self.recorder.write(topic, stamp_ns, raw)

    def publish_msg(self, topic: str, stamp_ns: int, msg: Any) -> None:
        self.publish_raw(topic, stamp_ns, bytes(serialize_message(msg)))

    def publish_clock(self, stamp_ns: int) -> None:
        self.publish_msg(topics.CLOCK.name, stamp_ns, ma.clock_to_msg(stamp_ns, ma.RclpyFactory()))

    def wait_plan(self, stamp_ns: int, stack: StackProcess) -> Any:
        if not self.spin_until(lambda: stamp_ns in self.plans or not stack.alive(), self.answer_timeout_s) \
                or stamp_ns not in self.plans:
            raise ReplayLossError(f"no /planning/trajectory for stamp {stamp_ns} within {self.answer_timeout_s} s "
                                  f"(stack {'alive' if stack.alive() else 'DEAD'}; log: {stack.log_path})")
        return self.plans[stamp_ns]

    def wait_drawn(self, stamp_ns: int, stack: StackProcess) -> None:
        """Wait until bev_node has published the BEV states of ``stamp_ns``."""
        if not self.spin_until(lambda: stamp_ns in self.drawn_stamps or not stack.alive(), self.answer_timeout_s) \
                or stamp_ns not in self.drawn_stamps:
            raise ReplayLossError(f"no /planning/bev_states for stamp {stamp_ns} within {self.answer_timeout_s} s "
                                  f"(stack {'alive' if stack.alive() else 'DEAD'}; log: {stack.log_path})")

    def wait_command(self, after_ns: int, stack: StackProcess) -> Any:
        def ready() -> bool:
            return any(s >= after_ns for s in self.commands) or not stack.alive()
        if not self.spin_until(ready, self.answer_timeout_s) or not any(s >= after_ns for s in self.commands):
            raise ReplayLossError(f"no /control/actuation after {after_ns} ns (log: {stack.log_path})")
        return self.commands[min(s for s in self.commands if s >= after_ns)]

    def wait_command_for(self, plan_stamp_ns: int, stack: StackProcess) -> Any:
        """The lockstep controller's command for the plan of ``plan_stamp_ns`` (stamped with it)."""
        if not self.spin_until(lambda: plan_stamp_ns in self.commands or not stack.alive(), self.answer_timeout_s) \
                or plan_stamp_ns not in self.commands:
            raise ReplayLossError(f"no /control/actuation for the plan of {plan_stamp_ns} within "
                                  f"{self.answer_timeout_s} s (is controller_node running with lockstep:=true? "
                                  f"log: {stack.log_path})")
        return self.commands[plan_stamp_ns]

    def wait_ready(self, stack: StackProcess, timeout_s: float = 90.0) -> None:
        """The stack is up when every node has subscribed its input (the planner loads its checkpoint first)."""
        wanted = {("bev_node", topics.ODOMETRY.name), ("planner_node", topics.BEV.name),
                  ("controller_node", topics.TRAJECTORY.name)}

        def subscribed() -> bool:
            found = {(info.node_name, topic) for _node, topic in wanted
                     for info in self.node.get_subscriptions_info_by_topic(topic)}
            return wanted <= found

        def matched() -> bool:
            # Seeing a node's subscription in the graph is not yet a matched reader/writer pair: a first plan
            # published before the harness's own subscription matched the planner's writer is lost (a volatile
            # topic), and the replay then waits answer_timeout_s for it (seen once in CI, isolated stack).
            odometry = self.player.publishers.get(topics.ODOMETRY.name)
            return (all(sub.get_publisher_count() > 0 for sub in self.answer_subscriptions)
                    and (odometry is None or odometry.get_subscription_count() > 0))

        if not self.spin_until(lambda: (subscribed() and matched()) or not stack.alive(), timeout_s) \
                or not stack.alive():
            unmatched = [sub.topic_name for sub in self.answer_subscriptions if sub.get_publisher_count() == 0]
            detail = f"; no publisher matched for {', '.join(unmatched)}" if unmatched and stack.alive() else ""
            raise ReplayLossError(f"the stack did not start within {timeout_s} s{detail} (log: {stack.log_path})")
        self.spin_until(lambda: False, 0.5)  # let discovery of the remaining topics settle
        freeze_startup_objects()  # no 100 ms collector pauses in the harness while it plays frames

    def close(self) -> None:
        self.recorder.close()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_open_loop(harness: Harness, stack: StackProcess, bag: Path, max_s: float | None = None,
                  frames_in_flight: int = 1, expect_cost_maps: bool | None = None) -> ReplayResult:
    """Publish the bag's inputs and collect one plan per odometry stamp (the first ``max_s``).

    ``frames_in_flight = 1``: lock-step (the next stamp goes out when the plan of this one is in).
    ``frames_in_flight = n > 1``: pipelined - the next stamp goes out as soon as bev_node has drawn this one
    (its /planning/bev_states arrived, so inputs of different stamps never mix in one BEV), with at most ``n``
    frames waiting for their plan; bev_node and the harness then work while planner_node infers, so the
    replay runs at the pace of the slower side (the planner at the paper config; bev_node + harness at the
    default one). The plans are the same: every frame is still planned on its own inputs.
    ``expect_cost_maps``: the backend publishes cost maps (wait for them with each plan); None: unknown.
    """
    start = time.monotonic()
    messages = odometry_last_in_each_stamp(list(read_raw(bag)))
    if max_s is not None and messages:
        end_ns = messages[0][2] + int(max_s * NS_PER_S)
        messages = [m for m in messages if m[2] <= end_ns]
    result = ReplayResult()
    odometry_stamps: list[int] = []
    waiting: list[int] = []  # published odometry stamps whose plan has not been collected
    for k, (topic, _msgtype, t_ns, raw) in enumerate(messages):
        harness.publish_raw(topic, t_ns, raw)
        result.published[topic] = result.published.get(topic, 0) + 1
        if topic == topics.ODOMETRY.name:
            odometry_stamps.append(t_ns)
        if topic == topics.ROUTE.name:
            harness.spin_until(lambda: False, 0.5)  # latched map + route reach the nodes before the first frame
        last_of_stamp = k + 1 == len(messages) or messages[k + 1][2] != t_ns
        if last_of_stamp and odometry_stamps and odometry_stamps[-1] == t_ns:
            waiting.append(t_ns)
            if frames_in_flight > 1:
                harness.wait_drawn(t_ns, stack)
            while len(waiting) >= frames_in_flight:
                _collect_plan(harness, stack, result, waiting.pop(0), expect_cost_maps)
    while waiting:
        _collect_plan(harness, stack, result, waiting.pop(0), expect_cost_maps)
    result.wall_s = time.monotonic() - start
    result.sim_s = (odometry_stamps[-1] - odometry_stamps[0]) / NS_PER_S if len(odometry_stamps) > 1 else 0.0
    result.recorded = dict(harness.recorder.counts)
    check_no_loss(harness, result, len(odometry_stamps))
    return result


def odometry_last_in_each_stamp(messages: list[tuple[str, str, int, bytes]]) -> list[tuple[str, str, int, bytes]]:
    """Bag messages in stamp order with each stamp's odometry after its perception and lights (a stable sort).

    A bag records the topics of one stamp in any order. bev_node draws a frame when its odometry arrives and the
    perception of that stamp is in; before the first perception message it cannot know one will come and draws
    at once. Sending odometry last makes every frame, the first included, see its own perception.
    """
    return sorted(messages, key=lambda m: (m[2], m[0] == topics.ODOMETRY.name))


def _collect_plan(harness: Harness, stack: StackProcess, result: ReplayResult, t_ns: int,
                  expect_cost_maps: bool | None) -> None:
    result.plans[t_ns] = ma.trajectory_from_path(harness.wait_plan(t_ns, stack))
    _collect_report(harness, stack, result, t_ns)
    if expect_cost_maps:  # published right after the plan: wait for all 12, however loaded the machine is
        harness.spin_until(lambda: len(harness.cost_maps.get(t_ns, {})) == 12 or not stack.alive(),
                           harness.answer_timeout_s)
    elif expect_cost_maps is None and (harness.cost_maps or result.cost_maps or len(result.plans) == 1):
        harness.spin_until(lambda: len(harness.cost_maps.get(t_ns, {})) == 12, 0.5)  # unknown backend: a guess
    maps = harness.cost_maps_at(t_ns)
    if maps is not None:
        result.cost_maps[t_ns] = maps


def _collect_report(harness: Harness, stack: StackProcess, result: ReplayResult, t_ns: int) -> None:
    reported, reason = harness.plan_report(t_ns, stack)
    if reported:
        result.safe_stops[t_ns] = reason


def check_no_loss(harness: Harness, result: ReplayResult, frames: int,
                  per_frame: tuple[str, ...] = (topics.TRAJECTORY.name, topics.BEV_STATES.name)) -> None:
    """Every frame must have produced a recorded message on each ``per_frame`` topic (plan and BEV states; the
    command too in closed loop); raise ReplayLossError otherwise. The recorder's subscriptions are spun until
    they have caught up with what the harness's own subscriptions already saw."""
    counts = harness.recorder.counts
    harness.spin_until(lambda: all(counts[t] >= frames for t in per_frame), 5.0)
    if topics.DIAGNOSTICS_TOPIC.name in counts:
        # the bag gets every report the harness saw, the last frame's too (bounded: the recorder's queue is the
        # standard depth 10, so a burst it missed must not hold every episode up)
        harness.spin_until(lambda: counts[topics.DIAGNOSTICS_TOPIC.name] >= harness.diagnostics_received, 1.0)
    result.recorded = dict(counts)
    missing = {t: frames - result.recorded[t] for t in per_frame if result.recorded[t] < frames}
    if missing:
        raise ReplayLossError(f"{frames} frames published but recorded fewer outputs: {missing}")


def run_log_sim(harness: Harness, stack: StackProcess, log: LogData, wheelbase_m: float,
                max_s: float | None = None) -> ReplayResult:
    """Closed loop: the simulated ego follows the stack's commands; other agents replay from the log."""
    objects = {f.stamp_ns: f for f in log.objects}
    lights = {f.stamp_ns: f for f in log.lights}
    world = _LogWorld(objects, lights)
    stamps = _limit([e.stamp_ns for e in log.ego], max_s)
    return _closed_loop(harness, stack, log, wheelbase_m, log.ego[0], stamps, world)


def _limit(stamps: list[int], max_s: float | None) -> list[int]:
    return stamps if max_s is None else [t for t in stamps if t - stamps[0] <= max_s * NS_PER_S]


def run_world_sim(harness: Harness, stack: StackProcess, log: LogData, wheelbase_m: float,
                  sensor_range_m: float = 60.0, max_s: float | None = None, route: Route | None = None,
                  timeout_factor: float = 1.0) -> ReplayResult:
    """Closed loop in the log's SUMO world: the ego is moved each step from the controller output, other agents
    react to it (IDM, lane changes); their frames are published and kept in ``result.objects`` / ``lights``.

    The episode ends when the ego has completed ``route`` (the expert's stretch; within ``ROUTE_DONE_M`` of its
    end) or at a timeout of ``timeout_factor`` x the expert's time (CARLA / nuPlan style: a slower planner may
    run past the log's end, since the SUMO world goes on). ``max_s`` caps the expert's time first."""
    from vtt_ros.sim.world_sim import WorldSim  # libsumo: one simulation per process

    sim = WorldSim(log.path, log.world, sensor_range_m=sensor_range_m)
    try:
        t0, ego0 = sim.reset(track_reference=log.objects[0] if log.objects else None)
        expert_steps = len(_limit([t0 + k * SIM_STEP_NS for k in range(len(log.ego))], max_s))
        steps = max(expert_steps, int(np.ceil(expert_steps * timeout_factor)))
        stamps = [t0 + k * SIM_STEP_NS for k in range(steps)]
        return _closed_loop(harness, stack, log, wheelbase_m, ego0, stamps, _SumoWorld(sim),
                            _route_done(route) if route is not None else None)
    finally:
        sim.close()


class _LogWorld:
    """Other agents replayed from the log (non-reactive)."""

    def __init__(self, objects: dict, lights: dict) -> None:
        self.objects, self.lights = objects, lights

    def frames_at(self, stamp_ns: int, ego: EgoState) -> tuple[Any, Any]:
        return self.objects.get(stamp_ns), self.lights.get(stamp_ns)


class _SumoWorld:
    """Other agents from SUMO, reacting to the ego placed at its simulated pose each step."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self.started = False

    def frames_at(self, stamp_ns: int, ego: EgoState) -> tuple[Any, Any]:
        if not self.started:
            self.started = True
            return self.sim.frames()
        return self.sim.step(ego)


def _route_done(route: Route) -> Any:
    """A predicate on the ego: has it reached the end of ``route`` (rear axle within ROUTE_DONE_M of the end)?"""
    length_m = float(arc_lengths(route.points)[-1])

    def done(ego: EgoState) -> bool:
        s_m, offset_m = project(np.array([[ego.x_m, ego.y_m]]), route.points)
        return bool(s_m[0] >= length_m - ROUTE_DONE_M and offset_m[0] <= ROUTE_DONE_LATERAL_M)

    return done


def _closed_loop(harness: Harness, stack: StackProcess, log: LogData, wheelbase_m: float, ego: EgoState,
                 stamps: list[int], world: Any, done: Any = None) -> ReplayResult:
    factory = ma.RclpyFactory()
    bicycle = KinematicBicycle(VehicleGeometry(wheelbase_m=wheelbase_m))
    start = time.monotonic()
    result = ReplayResult()
    t0 = stamps[0]
    harness.publish_clock(t0)
    harness.publish_msg(topics.MAP.name, t0, ma.lane_map_to_markers(log.lane_map, t0, factory))
    if log.route is not None:
        harness.publish_msg(topics.ROUTE.name, t0, ma.route_to_path(log.route, factory))
    harness.spin_until(lambda: False, 0.5)
    for t in stamps:
        ego = EgoState(t, ego.x_m, ego.y_m, ego.yaw_rad, ego.speed_mps, ego.yaw_rate_radps)
        result.ego.append(ego)
        objects, lights = world.frames_at(t, ego)
        harness.publish_clock(t)
        if objects is not None:
            objects = replace(objects, stamp_ns=t)
            result.objects.append(objects)
            harness.publish_msg(topics.OBJECTS.name, t, ma.objects_to_markers(objects, factory))
        if lights is not None:
            lights = replace(lights, stamp_ns=t)
            result.lights.append(lights)
            harness.publish_msg(topics.LIGHTS.name, t, ma.lights_to_markers(lights, factory))
        harness.publish_msg(topics.ODOMETRY.name, t, ma.ego_to_odometry(ego, factory))
        result.plans[t] = ma.trajectory_from_path(harness.wait_plan(t, stack))
        _collect_report(harness, stack, result, t)
        command = command_from_msgs(harness.wait_command_for(t, stack))  # lockstep: the command for plan t
        ego = bicycle.step(ego, command.accel_mps2, command.steering_rad, SIM_STEP_NS / NS_PER_S)
        if done is not None and done(ego):
            break
    result.wall_s = time.monotonic() - start
    result.sim_s = (result.ego[-1].stamp_ns - t0) / NS_PER_S
    check_no_loss(harness, result, len(result.ego), (topics.TRAJECTORY.name, topics.BEV_STATES.name,
                                                 topics.ACTUATION.name))
    return result
