"""vtt-stack: bev_node, planner_node and controller_node in one process (multi-threaded executor).

The executor is vtt_ros.nodes.executors.StackExecutor: rclpy's MultiThreadedExecutor without the busy
loop that made the one-process stack collapse at 20 Hz input (Jazzy's rclpy re-queues waiting callbacks).

--isolated runs them as three processes instead (what a launch file does): the nodes then no longer share
one Python interpreter lock and one executor's wake-ups, which costs the one-process stack latency and CPU on
two cores (bench/bench_stack_latency.py measures both). Ctrl-C / SIGTERM stops all three. A node that dies is
restarted like launch's respawn (controller_node first when several are down), after a delay that doubles
with each restart (--respawn-delay, at most MAX_RESPAWN_DELAY_S) and at most --respawn-max times
(the count starts over once a node stayed up RESPAWN_RESET_S); the other nodes keep running meanwhile - the
controller brakes on its plan deadline while the planner is down. A node past its limit stays down (the
controller never goes down because another node died); when that node is the controller, everything stops and
its exit code is returned, so that an outer supervisor notices. Otherwise the exit code is 0, or after Ctrl-C the
code of a node that stayed down.

Each node keeps its own parameters; the params files ("/**: ros__parameters:" form) apply to all three.
Default files: params/bev.yaml, params/bev_fast.yaml (the shipped checkpoint's raster), params/planner.yaml,
params/controller.yaml - from the installed share/vtt_ros/params or this checkout. Every node still runs alone
(bev_node, planner_node, controller_node; each --help lists its parameters).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter
from vtt_ros.nodes.node_help import split_ros_args

DEFAULT_FILES = ("bev.yaml", "bev_fast.yaml", "planner.yaml", "controller.yaml")
CONTROLLER = "controller_node"
MAX_RESPAWN_DELAY_S = 4.0  # the backoff stops doubling here
RESPAWN_RESET_S = 30.0  # a node up this long has its restart count and delay reset

STOP_TIMEOUT_S = 10.0  # Ctrl-C: how long the nodes get to stop before the supervisor kills them


def params_dir() -> Path:
    """share/vtt_ros/params of an installed package (colcon or pip), else the checkout's params/."""
    candidates = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            candidates.append(Path(get_package_share_directory("vtt_ros")) / "params")
        except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset (pip install)
            pass
    except ImportError:
        pass
    candidates += [Path(sys.prefix) / "share" / "vtt_ros" / "params", Path(__file__).resolve().parents[2] / "params"]
    for candidate in candidates:
        if all((candidate / name).is_file() for name in DEFAULT_FILES):
            return candidate
    raise FileNotFoundError(f"no vtt_ros params directory among {[str(c) for c in candidates]}")


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-stack, without the ROS arguments (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="vtt-stack", description=__doc__, formatter_class=HelpFormatter,
                                     epilog="ROS arguments follow --ros-args, e.g. --ros-args -p use_sim_time:=true "
                                            "(they apply to all three nodes).")
    parser.add_argument("--params-file", action="append", default=None,
                        help="params file(s) instead of the defaults (repeatable, later files win; default: "
                             + ", ".join(f"params/{name}" for name in DEFAULT_FILES) + ")")
    parser.add_argument("--no-controller", action="store_true", help="run bev_node and planner_node only")
    parser.add_argument("--executor", choices=["multi-threaded", "single-threaded"], default="multi-threaded",
                        help="executor of the one-process stack")
    parser.add_argument("--isolated", action="store_true",
                        help="one process per node (no shared interpreter lock; lower latency on few cores)")
    parser.add_argument("--respawn-max", type=int, default=5, metavar="N",
                        help="--isolated: restart a dead node at most N times in a row (0: never)")
    parser.add_argument("--respawn-delay", type=float, default=0.25, metavar="S",
                        help="--isolated: wait S seconds before the first restart, doubling each time")
    return parser


def build_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """Parse ``argv`` (with the program name); returns the options and the rcl arguments for the nodes (the
    params files first, then the user's ROS arguments, which therefore win)."""
    parser = build_parser()
    own, ros_args = split_ros_args(argv[1:])
    args = parser.parse_args(own)
    if args.respawn_max < 0 or args.respawn_delay < 0:
        parser.error("--respawn-max and --respawn-delay must be >= 0")
    files = args.params_file or [str(params_dir() / name) for name in DEFAULT_FILES]
    for name in files:
        if not Path(name).is_file():
            parser.error(f"params file not found: {name}")
    rcl_args = [argv[0], "--ros-args"] + [x for f in files for x in ("--params-file", f)] + ros_args
    return args, rcl_args


def node_names(args: argparse.Namespace) -> list[str]:
    return ["bev_node", "planner_node"] + ([] if args.no_controller else ["controller_node"])


def main(argv: list[str] | None = None) -> int:
    args, rcl_args = build_args(sys.argv if argv is None else argv)
    if args.isolated:
        return run_isolated(node_names(args), rcl_args, policy=RespawnPolicy(args.respawn_max, args.respawn_delay))
    return run_one_process(node_names(args), rcl_args, args.executor)


def run_one_process(names: list[str], rcl_args: list[str], executor_kind: str = "multi-threaded") -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from vtt_ros.dds import confine_this_process
    from vtt_ros.nodes.executors import StackExecutor

    confine_this_process()
    rclpy.init(args=rcl_args)
    from vtt_ros.nodes.bev_node import BevNode
    from vtt_ros.nodes.common import explain_undeclared_parameters, freeze_startup_objects
    from vtt_ros.nodes.controller_node import ControllerNode
    from vtt_ros.nodes.planner_node import PlannerNode

    classes = {"bev_node": BevNode, "planner_node": PlannerNode, "controller_node": ControllerNode}
    nodes = [classes[name]() for name in names]
    for node in nodes:
        explain_undeclared_parameters(node)
    freeze_startup_objects()
    # StackExecutor: rclpy's MultiThreadedExecutor without its busy loop (see vtt_ros/nodes/executors.py)
    executor = StackExecutor(num_threads=len(nodes) + 1) if executor_kind == "multi-threaded" else \
        SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


@dataclass(frozen=True)
class RespawnPolicy:
    """launch's respawn with a limit: ``max_restarts`` in a row, the first after ``delay_s``, doubling up to
    ``max_delay_s``; a node that stayed up ``reset_after_s`` starts counting again."""

    max_restarts: int = 5
    delay_s: float = 0.25
    max_delay_s: float = MAX_RESPAWN_DELAY_S
    reset_after_s: float = RESPAWN_RESET_S

    def delay(self, restarts: int) -> float:
        """Wait before restart number ``restarts + 1``."""
        return min(self.max_delay_s, self.delay_s * 2.0 ** restarts)


@dataclass
class _Child:
    name: str
    proc: subprocess.Popen | None = None
    started_at: float = 0.0
    restarts: int = 0  # in a row (reset after a stable run)
    restart_at: float | None = None  # when a dead node is due for its restart
    gave_up_code: int | None = None  # exit code of a node past its restart limit


@dataclass
class Supervisor:
    """Runs one process per node and restarts the dead ones (ROS-free; ``spawn`` starts a node's process).

    Call :meth:`poll` periodically and :meth:`stop` at the end."""

    names: list[str]
    spawn: Callable[[str], subprocess.Popen]
    policy: RespawnPolicy = field(default_factory=RespawnPolicy)
    log: Callable[[str], None] = lambda text: print(f"vtt-stack: {text}", file=sys.stderr, flush=True)
    clock: Callable[[], float] = time.monotonic
    children: dict[str, _Child] = field(default_factory=dict)

    def start(self) -> None:
        """Start every node, the controller first (it must be up whenever anything else is)."""
        for name in sorted(self.names, key=lambda n: n != CONTROLLER):
            self.children[name] = _Child(name)
            self._start(self.children[name])

    def _start(self, child: _Child) -> None:
        child.proc, child.started_at, child.restart_at = self.spawn(child.name), self.clock(), None

    def poll(self) -> int | None:
        """Notice deaths, restart the nodes that are due (controller first). Returns an exit code when the stack
        must stop (the controller is past its restart limit), else None."""
        now = self.clock()
        for child in self.children.values():
            code = None if child.proc is None else child.proc.poll()
            if code is None or child.restart_at is not None or child.gave_up_code is not None:
                continue
            if now - child.started_at >= self.policy.reset_after_s:
                child.restarts = 0
            if child.restarts >= self.policy.max_restarts:
                child.gave_up_code, child.proc = code, None
                self.log(f"{child.name} exited with code {code}; restarted {child.restarts} times, giving up")
                if child.name == CONTROLLER:
                    return code or 1
                continue
            delay = self.policy.delay(child.restarts)
            child.restart_at = now + delay
            self.log(f"{child.name} exited with code {code}; restarting in {delay:.2f} s "
                     f"({child.restarts + 1}/{self.policy.max_restarts})")
        due = [c for c in self.children.values() if c.restart_at is not None and c.restart_at <= now]
        for child in sorted(due, key=lambda c: c.name != CONTROLLER):
            child.restarts += 1
            self._start(child)
        return None

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """SIGINT to every running node (the controller last: it brakes while the others go), wait, kill the
        ones that hang. Returns the exit code of a node that was given up on, else 0."""
        running = [c.proc for c in sorted(self.children.values(), key=lambda c: c.name == CONTROLLER)
                   if c.proc is not None and c.proc.poll() is None]
        for proc in running:
            proc.send_signal(signal.SIGINT)
        deadline = self.clock() + timeout_s
        for proc in running:
            try:
                proc.wait(max(0.1, deadline - self.clock()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return next((c.gave_up_code for c in self.children.values() if c.gave_up_code), 0)


def run_isolated(names: list[str], rcl_args: list[str], stop_timeout_s: float = STOP_TIMEOUT_S,
                 policy: RespawnPolicy | None = None) -> int:
    """Start one ``python -m vtt_ros.nodes.<name>`` per node with the same ROS arguments; supervise them."""
    from vtt_ros.dds import confine_this_process

    confine_this_process()  # the children inherit the DDS profile

    def spawn(name: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", f"vtt_ros.nodes.{name}", *rcl_args[1:]])

    supervisor = Supervisor(names, spawn, policy or RespawnPolicy())
    stopping = False

    def request_stop(_signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    supervisor.start()
    code = None
    while not stopping and code is None:
        time.sleep(0.05)
        code = supervisor.poll()
    stopped_code = supervisor.stop(stop_timeout_s)
    return code if code is not None else stopped_code


if __name__ == "__main__":
    sys.exit(main())
