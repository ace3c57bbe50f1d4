"""Fault injection against real node processes over SHM-only DDS: a planner killed (-9) or frozen (SIGSTOP)
while controller_node runs, stamps and clocks that jump either way (bev_node + controller_node).

Targets (issue 15): the first braking command <= 250 ms after the last plan would have been due; tracking
again <= 2 s after plans resume; after a stamp / clock jump, frames and commands again <= 1 s after valid input
resumes. Brake latency and recovery are measured on the message stamps (the stand-in planner stamps a plan when
it publishes it, the controller a command when it computes it; one wall clock), so the test process's own
scheduling does not count, DDS delivery to the controller does. The bounds are the targets plus a slack for a
2-core machine shared with other jobs (load 5-7 seen); typical values are far below (brake ~0.15-0.2 s after
the plan was due, tracking ~0.1-0.3 s after the first new plan). Jump recovery is timed on arrival.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path as FsPath

import pytest
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry, Path
from ros_helpers import ClientNode, child_pids, node_env, popen_node, spin_until, start_node, stop
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from msg_adapters.control import command_from_msgs
from msg_adapters.diagnostics import ERROR, Health, diagnostics_to_health
from vtt_ros import examples, topics
from vtt_ros.harness.play import index_bag
from vtt_ros.nodes.common import LATCHED_QOS, STREAM_QOS, WARN_THROTTLE_S
from vtt_ros.nodes.stack import STOP_TIMEOUT_S as SUPERVISOR_STOP_S
from vtt_ros.scene import EgoState

F = ma.RclpyFactory()
ROOT = FsPath(__file__).resolve().parents[1]
PARAMS = ROOT / "params"
S = 1_000_000_000
SPEED_MPS = 10.0  # test/fault_planner.py
PLAN_PERIOD_S = 0.1  # test/fault_planner.py
BRAKE_MPS2 = 3.0  # params/controller.yaml brake_decel_mps2
MAX_ODOMETRY_AGE_S = 0.5  # params/controller.yaml max_odometry_age_s
BRAKE_LATENCY_S = 0.25 + 0.1  # target 0.25 s: first brake after the next plan was due (+ slack for load)
# target 2 s (0.1-0.3 s measured): tracking again after the first plan after the fault; slack for load: one CI run
# at full load took 3.05 s (a freshly started planner's first plans come slowly)
RECOVERY_S = 2.0 + 2.0
JUMP_RECOVERY_S = 1.0  # target: output again <= this after valid input resumes after a jump


@dataclass
class Command:
    received_s: float  # test-side monotonic arrival time
    stamp_ns: int
    accel_mps2: float
    speed_mps: float

    @property
    def braking(self) -> bool:
        return self.accel_mps2 == pytest.approx(-BRAKE_MPS2)


class Harness(ClientNode):
    """Plays localization (and a /clock with ``sim_time``), records plans, commands, BEV frames on arrival."""

    def __init__(self, sim_time: bool = False) -> None:
        super().__init__("fault_harness")
        n = self.node
        self.sim_time = sim_time
        self.clock_ns = 100 * S  # the simulated clock (sim_time only)
        self.odom_pub = n.create_publisher(Odometry, topics.ODOMETRY.name, STREAM_QOS)
        self.clock_pub = n.create_publisher(Clock, topics.CLOCK.name, STREAM_QOS)
        self.map_pub = n.create_publisher(MarkerArray, topics.MAP.name, LATCHED_QOS)
        self.plans: list[tuple[float, int]] = []  # (arrival s, stamp ns)
        self.commands: list[Command] = []
        self.frames: list[tuple[float, int]] = []
        self._twists: dict[tuple[int, int], TwistStamped] = {}
        n.create_subscription(Path, topics.TRAJECTORY.name, self._on_plan, STREAM_QOS)
        n.create_subscription(TwistStamped, topics.CMD_TWIST.name, self._on_twist, STREAM_QOS)
        n.create_subscription(JointState, topics.ACTUATION.name, self._on_actuation, STREAM_QOS)
        n.create_subscription(Image, topics.BEV.name, self._on_frame, STREAM_QOS)
        self.health: list[Health] = []  # controller_node's /diagnostics reports
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name,
                              lambda m: self.health.extend(h for h in diagnostics_to_health(m)
                                                           if h.name == "vtt_ros/controller_node"), 10)
        self.t0_ns = self.now_ns()
        self.odometry_on = True
        self.odometry_offset_ns = 0  # added to the odometry stamps (a bad stamp)
        self.odometry_bad = False  # publish odometry with a zero quaternion (refused by the nodes)
        self.last_good_odometry_ns = 0  # stamp of the newest odometry published with a valid pose
        n.create_timer(0.05, self._tick)

    def now_ns(self) -> int:
        return self.clock_ns if self.sim_time else self.node.get_clock().now().nanoseconds

    def _tick(self) -> None:
        if self.sim_time:
            self.clock_ns += 50_000_000
            self.clock_pub.publish(Clock(clock=_time_msg(self.clock_ns)))
        if self.odometry_on:
            stamp = self.now_ns()
            ego = EgoState(stamp + self.odometry_offset_ns, SPEED_MPS * (stamp - self.t0_ns) / S, 0.2, 0.0,
                           SPEED_MPS)
            msg = ma.ego_to_odometry(ego, F)
            if self.odometry_bad:
                msg.pose.pose.orientation.w = msg.pose.pose.orientation.z = 0.0
            else:
                self.last_good_odometry_ns = ego.stamp_ns
            self.odom_pub.publish(msg)

    def _on_plan(self, msg: Path) -> None:
        self.plans.append((time.monotonic(), ma.stamp_to_ns(msg.header.stamp)))

    def _on_twist(self, msg: TwistStamped) -> None:
        self._twists[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg

    def _on_actuation(self, msg: JointState) -> None:
        twist = self._twists.pop((msg.header.stamp.sec, msg.header.stamp.nanosec), None)
        if twist is not None:  # the twist goes out first; only commands with both halves count
            cmd = command_from_msgs(msg, twist)
            self.commands.append(Command(time.monotonic(), cmd.stamp_ns, cmd.accel_mps2, cmd.speed_mps))

    def _on_frame(self, msg: Image) -> None:
        self.frames.append((time.monotonic(), ma.stamp_to_ns(msg.header.stamp)))

    def spin(self, seconds: float) -> None:
        spin_until(self.executor, lambda: False, seconds)

    def wait_for(self, predicate, timeout_s: float) -> bool:
        return spin_until(self.executor, predicate, timeout_s)

    def tracking_since(self, t_s: float) -> Command | None:
        return next((c for c in self.commands if c.received_s >= t_s and not c.braking), None)


def _time_msg(ns: int) -> TimeMsg:
    return TimeMsg(sec=ns // S, nanosec=ns % S)


def start_planner(t0_ns: int, sim_time: bool = False) -> subprocess.Popen:
    env = node_env()
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    args = [sys.executable, str(ROOT / "test" / "fault_planner.py"), str(t0_ns), "--ros-args"]
    if sim_time:
        args += ["-p", "use_sim_time:=true"]
    return popen_node(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


@pytest.fixture(scope="module")
def controller(tmp_path_factory):
    log = tmp_path_factory.mktemp("faults") / "controller_node.log"
    proc = start_node("vtt_ros.nodes.controller_node", {}, log, PARAMS / "controller.yaml")
    harness = Harness()
    planner = start_planner(harness.t0_ns)
    try:
        # the harness must see the plans too (its own subscription may match the planner later than the
        # controller's does on a loaded machine), or the latency measures have no plan to start from
        ok = harness.wait_for(lambda: (sum(not c.braking for c in harness.commands) >= 10 and len(harness.plans) >= 5)
                              or proc.poll() is not None, 30.0)
        assert ok and proc.poll() is None, f"controller_node never tracked; log:\n{log.read_text()}"
        yield proc, harness, planner, log
    finally:
        try:
            harness.close()
        finally:  # the nodes go even if closing the harness fails
            stop(proc)
            if planner.poll() is None:
                planner.kill()


@dataclass
class Fault:
    """When a fault was injected: test-side monotonic s, and on the nodes' clock (the message stamps)."""

    at_s: float
    stamp_ns: int


def inject(harness: Harness, act) -> Fault:
    fault = Fault(time.monotonic(), harness.now_ns())
    act()
    return fault


def tracking_steadily(harness: Harness, n: int = 5) -> bool:
    """The last ``n`` commands all track: a fault injected now is the only reason for the next brake (a
    freshly started planner's first plans can come late enough on a loaded machine to brake briefly)."""
    return len(harness.commands) >= n and not any(c.braking for c in harness.commands[-n:])


def start_own_planner(controller) -> subprocess.Popen:
    """A fresh stand-in planner, returned once the controller tracks it steadily and the harness has received its
    plans. The fixture's planner is stopped first (the first test kills it; a test run alone would otherwise
    freeze one of two planners). The harness's own subscription can match a new planner seconds after the
    controller's does; a fault injected before then would be timed from the previous planner's last plan (CI
    measured 3-4 s "latencies" that way)."""
    _proc, harness, fixture_planner, _log = controller
    if fixture_planner.poll() is None:
        fixture_planner.kill()
        fixture_planner.wait()
    start_s = time.monotonic()
    planner = start_planner(harness.t0_ns)
    seen = harness.wait_for(lambda: harness.tracking_since(start_s) is not None
                            and sum(t > start_s for t, _ in harness.plans) >= 5, 30.0)
    if not (seen and harness.wait_for(lambda: tracking_steadily(harness), 10.0)):
        planner.kill()
        planner.wait()
        pytest.fail(f"no steady tracking of a new planner: {sum(t > start_s for t, _ in harness.plans)} of its "
                    "plans reached the harness in 30 s")
    return planner


def brake_latency_s(harness: Harness, fault: Fault) -> tuple[float, Command]:
    """(first brake after the fault) - (when the plan after the last one before the fault was due), on the
    stamps; and that brake. Both are picked by stamp, not by arrival here: the harness's own subscription can
    lag behind the controller's on a loaded machine, and a brake stamped before the fault is not the fault's."""
    last_plan_ns = max(stamp for _, stamp in harness.plans if stamp <= fault.stamp_ns)
    # a measure needs the plan just before the fault; an older one means the harness missed the planner's plans
    assert fault.stamp_ns - last_plan_ns <= 1.0 * S, \
        f"the harness's newest plan before the fault is {(fault.stamp_ns - last_plan_ns) / S:.2f} s old"
    brake = next(c for c in harness.commands if c.stamp_ns > max(last_plan_ns, fault.stamp_ns) and c.braking)
    return (brake.stamp_ns - last_plan_ns) / S - PLAN_PERIOD_S, brake


def recovery_s(harness: Harness, after_s: float) -> float:
    """Stamp of the first tracking command after the first plan that arrived after ``after_s``, minus that
    plan's stamp (waits for both)."""
    assert harness.wait_for(lambda: any(t > after_s for t, _ in harness.plans), 30.0), "no plan came again"
    first_plan_ns = next(stamp for t, stamp in harness.plans if t > after_s)

    def tracking() -> Command | None:
        return next((c for c in harness.commands if c.stamp_ns >= first_plan_ns and not c.braking), None)

    assert harness.wait_for(lambda: tracking() is not None, RECOVERY_S + 2.0), "no tracking after plans resumed"
    return (tracking().stamp_ns - first_plan_ns) / S


def assert_brake_ramps_down(harness: Harness, first: Command) -> None:
    """From the ``first`` brake on, every command brakes (no input came back meanwhile), and cmd_twist and
    actuation tell one story: the target speed falls at ~brake_decel_mps2."""
    since = sorted((c for c in harness.commands if c.stamp_ns >= first.stamp_ns), key=lambda c: c.stamp_ns)
    story = [(round((c.stamp_ns - first.stamp_ns) / S, 3), c.accel_mps2, round(c.speed_mps, 3)) for c in since]
    assert all(c.braking for c in since), f"tracked again while braking: (s, accel, speed) {story}"
    assert len(since) >= 5
    speeds = [c.speed_mps for c in since]
    assert all(b <= a + 1e-9 for a, b in zip(speeds, speeds[1:], strict=False)), f"(s, accel, speed) {story}"
    elapsed_s = (since[-1].stamp_ns - since[0].stamp_ns) / S
    assert speeds[0] - speeds[-1] == pytest.approx(min(speeds[0], BRAKE_MPS2 * elapsed_s), abs=0.5)


def test_killed_planner_brakes_at_once_and_a_new_planner_is_tracked_again(controller):
    proc, harness, planner, log = controller
    harness.spin(0.5)
    assert harness.wait_for(lambda: tracking_steadily(harness), 10.0), "no steady tracking before the fault"
    fault = inject(harness, lambda: planner.send_signal(signal.SIGKILL))
    planner.wait()
    harness.spin(1.2)
    latency_s, brake = brake_latency_s(harness, fault)
    assert latency_s <= BRAKE_LATENCY_S, f"first brake {latency_s * 1e3:.0f} ms after the plan was due"
    assert_brake_ramps_down(harness, brake)
    assert harness.tracking_since(brake.received_s + 0.05) is None  # stays stopped without plans
    said = [h for h in harness.health if h.level == ERROR and "plan deadline missed" in h.message]
    assert said and said[-1].values["mode"] == "brake" and float(said[-1].values["since_last_plan_s"]) > 0.25
    replacement = start_planner(harness.t0_ns)
    started_s = time.monotonic()
    try:
        assert recovery_s(harness, started_s) <= RECOVERY_S
    finally:
        replacement.kill()
        replacement.wait()
    text = log.read_text()
    assert "plan deadline missed" in text and proc.poll() is None
    # the same reason with other numbers is throttled: one line per WARN_THROTTLE_S of the outage, not one per
    # control cycle (the outage lasts until the replacement's first plan: 2-7 s, longer on a loaded machine)
    outage_s = (next(stamp for t, stamp in harness.plans if t > started_s) - brake.stamp_ns) / S
    lines = text.count("brake: plan deadline missed: no plan")
    assert 1 <= lines <= 1 + math.ceil(outage_s / WARN_THROTTLE_S), (lines, outage_s)


def test_frozen_planner_brakes_at_once_and_tracking_resumes_after_it_continues(controller):
    proc, harness, _planner, _log = controller
    planner = start_own_planner(controller)
    try:
        fault = inject(harness, lambda: planner.send_signal(signal.SIGSTOP))
        harness.spin(1.5)
        latency_s, brake = brake_latency_s(harness, fault)
        assert latency_s <= BRAKE_LATENCY_S, f"first brake {latency_s * 1e3:.0f} ms after the plan was due"
        assert_brake_ramps_down(harness, brake)
        resumed_s = time.monotonic()
        planner.send_signal(signal.SIGCONT)
        assert recovery_s(harness, resumed_s) <= RECOVERY_S
        assert proc.poll() is None
    finally:
        planner.send_signal(signal.SIGCONT)
        planner.kill()
        planner.wait()


def test_bad_odometry_brakes_with_the_target_speed_ramping_to_zero(controller):
    proc, harness, _planner, log = controller
    planner = start_own_planner(controller)
    try:
        inject(harness, lambda: setattr(harness, "odometry_bad", True))
        harness.spin(2.0)
        # refused odometry leaves the last valid one to age: the fault's brake comes once that one is stale.
        # A brake before then has another cause (on a loaded machine, a plan late past its deadline) and may
        # end when the next plan comes; from staleness on nothing valid comes, so every command must brake.
        stale_ns = harness.last_good_odometry_ns + int(MAX_ODOMETRY_AGE_S * S)
        brakes = [c for c in harness.commands if c.stamp_ns > stale_ns and c.braking]
        assert brakes, "no brake on refused odometry"
        assert_brake_ramps_down(harness, brakes[0])
        assert brakes[-1].speed_mps < SPEED_MPS - 3.0  # not the frozen 10 m/s of the last valid odometry
        harness.odometry_bad = False
        resumed_s = time.monotonic()
        assert harness.wait_for(lambda: harness.tracking_since(resumed_s) is not None, RECOVERY_S)
        assert "quaternion" in log.read_text() and proc.poll() is None
    finally:
        harness.odometry_bad = False
        planner.kill()
        planner.wait()


@pytest.fixture(scope="module")
def sim_stack(tmp_path_factory):
    """bev_node + controller_node + the stand-in planner, all on a /clock the harness drives."""
    tmp = tmp_path_factory.mktemp("jumps")
    sim = {"use_sim_time": "true"}
    bev = start_node("vtt_ros.nodes.bev_node", {**sim, "trigger": "odometry"}, tmp / "bev_node.log",
                     PARAMS / "bev.yaml")
    ctrl = start_node("vtt_ros.nodes.controller_node", sim, tmp / "controller_node.log", PARAMS / "controller.yaml")
    harness = Harness(sim_time=True)
    planner = start_planner(harness.t0_ns, sim_time=True)
    try:
        harness.map_pub.publish(ma.lane_map_to_markers(examples.intersection_map(), harness.now_ns(), F))
        up = harness.wait_for(lambda: len(harness.frames) >= 5 and sum(not c.braking for c in harness.commands) >= 5,
                              40.0)
        logs = "\n".join(p.read_text() for p in tmp.glob("*.log"))
        assert up and bev.poll() is None and ctrl.poll() is None, f"no frames / tracking; logs:\n{logs}"
        yield harness, bev, ctrl, tmp
    finally:
        try:
            harness.close()
        finally:  # the nodes go even if closing the harness fails
            for proc in (bev, ctrl):
                stop(proc)
            planner.kill()
            planner.wait()


def recovered_after(harness: Harness, resumed_s: float, lo_ns: int = 0, hi_ns: int = 2**62) -> tuple[float, float]:
    """(seconds to the first BEV frame, seconds to the first tracking command) after ``resumed_s``, both
    stamped on the new timeline (``lo_ns <= stamp < hi_ns``)."""
    def frame():
        return next((t for t, stamp in harness.frames if t >= resumed_s and lo_ns <= stamp < hi_ns), None)

    def tracking():
        return next((c.received_s for c in harness.commands if c.received_s >= resumed_s and not c.braking
                     and lo_ns <= c.stamp_ns < hi_ns), None)

    harness.wait_for(lambda: frame() is not None and tracking() is not None, 5.0)
    f, c = frame(), tracking()
    assert f is not None and c is not None, "no frame / no tracking after the jump"
    return f - resumed_s, c - resumed_s


def test_a_stamp_an_hour_ahead_is_refused_and_does_not_poison_the_nodes(sim_stack):
    harness, bev, ctrl, tmp = sim_stack
    harness.odometry_offset_ns = 3600 * S
    harness.spin(0.3)
    harness.odometry_offset_ns = 0
    resumed_s = time.monotonic()
    frame_s, track_s = recovered_after(harness, resumed_s, harness.now_ns())
    assert frame_s <= JUMP_RECOVERY_S and track_s <= JUMP_RECOVERY_S, (frame_s, track_s)
    assert bev.poll() is None and ctrl.poll() is None
    assert "ahead of the clock" in (tmp / "bev_node.log").read_text()
    assert "ahead of the clock" in (tmp / "controller_node.log").read_text()


def test_a_clock_that_jumps_back_resets_the_nodes_and_output_resumes(sim_stack):
    harness, bev, ctrl, tmp = sim_stack
    harness.spin(0.5)
    harness.clock_ns -= 60 * S  # the bag played again: clock and stamps a minute earlier
    harness.t0_ns -= 60 * S  # ... and the ego where it was then
    resumed_s = time.monotonic()
    frame_s, track_s = recovered_after(harness, resumed_s, hi_ns=harness.clock_ns + 30 * S)
    assert frame_s <= JUMP_RECOVERY_S and track_s <= JUMP_RECOVERY_S, (frame_s, track_s)
    harness.clock_ns += 120 * S  # and forward again, past the first timeline
    harness.t0_ns += 120 * S
    resumed_s = time.monotonic()
    frame_s, track_s = recovered_after(harness, resumed_s, harness.clock_ns)
    assert frame_s <= JUMP_RECOVERY_S and track_s <= JUMP_RECOVERY_S, (frame_s, track_s)
    assert bev.poll() is None and ctrl.poll() is None
    assert "the clock jumped" in (tmp / "controller_node.log").read_text()
    assert "time jump" in (tmp / "bev_node.log").read_text()


def _node_pid(stack_pid: int, name: str) -> int | None:
    """The pid of vtt-stack --isolated's child running ``vtt_ros.nodes.<name>``."""
    for pid in child_pids(stack_pid):
        try:
            if f"vtt_ros.nodes.{name}" in FsPath(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace"):
                return pid
        except OSError:
            continue
    return None


@pytest.fixture(scope="module")
def isolated_stack(tmp_path_factory):
    """vtt-stack --isolated on the wall clock with the constant-velocity backend (fast to start), fed by the
    harness's odometry and a map."""
    log_path = tmp_path_factory.mktemp("isolated") / "stack.log"
    log = open(log_path, "w")  # noqa: SIM115 - closed below
    proc = popen_node([sys.executable, "-m", "vtt_ros.nodes.stack", "--isolated", "--ros-args",
                             "-p", "backend:=constant_velocity", "-p", "max_odometry_age_s:=1.0"],
                            env=node_env(), stdout=log, stderr=subprocess.STDOUT)
    harness = Harness()
    try:
        harness.map_pub.publish(ma.lane_map_to_markers(examples.intersection_map(), harness.now_ns(), F))
        up = harness.wait_for(lambda: sum(not c.braking for c in harness.commands) >= 10 or proc.poll() is not None,
                              60.0)
        assert up and proc.poll() is None, f"the stack never tracked; log:\n{log_path.read_text()}"
        yield proc, harness, log_path
    finally:
        try:
            harness.close()
        finally:  # the stack goes even if closing the harness fails
            stop(proc, SUPERVISOR_STOP_S + 10.0)  # the supervisor's own kill of a hung node comes first: no orphans
            log.close()


def test_isolated_stack_respawns_a_killed_planner_and_brakes_meanwhile(isolated_stack):
    proc, harness, log_path = isolated_stack
    old_pid = _node_pid(proc.pid, "planner_node")
    controller_pid = _node_pid(proc.pid, "controller_node")
    assert old_pid and controller_pid
    # the fixture saw the controller track; the harness's own plan subscription may match a little later
    assert harness.wait_for(lambda: len(harness.plans) >= 5, 20.0), "the harness received no plans"
    harness.spin(0.5)
    fault = inject(harness, lambda: os.kill(old_pid, signal.SIGKILL))
    fault_s = fault.at_s
    assert harness.wait_for(lambda: _node_pid(proc.pid, "planner_node") not in (None, old_pid), 3.0), \
        "planner_node not restarted within 3 s"
    respawned_s = time.monotonic() - fault_s
    harness.spin(max(0.0, 1.0 - respawned_s))
    latency_s, _brake = brake_latency_s(harness, fault)
    assert latency_s <= BRAKE_LATENCY_S, f"first brake {latency_s * 1e3:.0f} ms after the plan was due"
    # the new process is up in < 0.5 s; its first plan comes once Python and rclpy have loaded (~2.5 s on 2
    # loaded cores with this backend, 10 s and more when CI shares the machine), so the bound here is looser
    assert harness.wait_for(lambda: any(t > fault_s + respawned_s for t, _ in harness.plans), 30.0), \
        f"no plan from the respawned planner within 30 s; log:\n{log_path.read_text()[-3000:]}"
    assert recovery_s(harness, fault_s + respawned_s) <= RECOVERY_S
    assert _node_pid(proc.pid, "controller_node") == controller_pid  # never taken down
    assert proc.poll() is None
    assert "planner_node exited with code -9; restarting" in log_path.read_text()


def test_isolated_stack_respawns_a_killed_controller_and_ctrl_c_stops_everything(isolated_stack):
    proc, harness, log_path = isolated_stack
    old_pid = _node_pid(proc.pid, "controller_node")
    os.kill(old_pid, signal.SIGKILL)
    killed_s = time.monotonic()
    assert harness.wait_for(lambda: _node_pid(proc.pid, "controller_node") not in (None, old_pid), 3.0)
    assert harness.wait_for(lambda: any(c.received_s > killed_s + 0.5 for c in harness.commands), 30.0)
    children = child_pids(proc.pid)
    assert stop(proc, SUPERVISOR_STOP_S + 10.0) == 0
    assert not any(FsPath(f"/proc/{pid}").exists() and "zombie" not in FsPath(f"/proc/{pid}/status").read_text()
                   for pid in children)


BAG = ROOT / "bags" / "lane_change"


def test_a_bag_played_twice_into_one_running_stack_gives_plans_both_times(tmp_path):
    """The second play starts the clock and every stamp over (a bag replayed again): the nodes reset instead
    of rejecting it as out-of-order, and plan again within JUMP_RECOVERY_S of its first odometry."""
    log_path = tmp_path / "stack.log"
    log = open(log_path, "w")  # noqa: SIM115 - closed below
    proc = popen_node([sys.executable, "-m", "vtt_ros.nodes.stack", "--ros-args", "-p", "use_sim_time:=true",
                             "-p", "backend:=constant_velocity"], env=node_env(), stdout=log, stderr=subprocess.STDOUT)
    harness = Harness()
    odometry: list[float] = []
    harness.odometry_on = False
    harness.node.create_subscription(Odometry, topics.ODOMETRY.name, lambda _m: odometry.append(time.monotonic()),
                                     STREAM_QOS)
    try:
        plays = []
        for _ in range(2):
            started_s = time.monotonic()
            player = popen_node([sys.executable, "-m", "vtt_ros.harness.play", str(BAG), "--quiet", "--clock",
                                       "--rate", "1", "--start-offset", "13", "--wait-for-subscribers", "40"],
                                      env=node_env(), stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
            harness.wait_for(lambda p=player: p.poll() is not None, 60.0)
            harness.spin(0.5)
            assert player.wait(5) == 0 and proc.poll() is None, log_path.read_text()
            first_odom_s = next(t for t in odometry if t >= started_s)
            plans = [(t, stamp) for t, stamp in harness.plans if t >= first_odom_s]
            tracking = [c for c in harness.commands if c.received_s >= first_odom_s and not c.braking]
            plays.append((first_odom_s, plans, tracking))
        for first_odom_s, plans, tracking in plays:
            assert len(plans) >= 10 and tracking, (len(plans), len(tracking), log_path.read_text()[-3000:])
            assert plans[0][0] - first_odom_s <= JUMP_RECOVERY_S
        assert len(plays[1][1]) >= 0.5 * len(plays[0][1])
        # the second play is planned from its start on (stamps of the bag's 13..15 s), not only once its stamps
        # pass the first play's last one
        early_ns = index_bag(BAG).start_ns + 15 * S
        assert any(stamp < early_ns for _, stamp in plays[1][1]), sorted(s for _, s in plays[1][1])[:3]
        assert {s for _, s in plays[0][1]} & {s for _, s in plays[1][1]}  # the same stamps planned again
    finally:
        harness.close()
        stop(proc)
        log.close()
