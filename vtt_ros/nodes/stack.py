"""vtt-stack: bev_node, planner_node and controller_node in one process (multi-threaded executor).

The executor is vtt_ros.nodes.executors.StackExecutor: rclpy's MultiThreadedExecutor without the busy
loop that made the one-process stack collapse at 20 Hz input (Jazzy's rclpy re-queues waiting callbacks).

--isolated runs them as three processes instead (what a launch file does): the nodes then no longer share
one Python interpreter lock and one executor's wake-ups, which costs the one-process stack latency and CPU on
two cores (bench/bench_stack_latency.py measures both). Ctrl-C / SIGTERM stops all three;
when one dies the others are stopped and its exit code is returned.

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
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter

DEFAULT_FILES = ("bev.yaml", "bev_fast.yaml", "planner.yaml", "controller.yaml")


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


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``argv`` (without the program name) -> (own arguments, ROS arguments): as rcl reads them, every
    ``--ros-args`` starts ROS arguments up to a ``--`` or the end (rclpy-free, so that --help stays fast)."""
    own, ros = [], []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif in_ros:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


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
    return parser


def build_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """Parse ``argv`` (with the program name); returns the options and the rcl arguments for the nodes (the
    params files first, then the user's ROS arguments, which therefore win)."""
    parser = build_parser()
    own, ros_args = split_ros_args(argv[1:])
    args = parser.parse_args(own)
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
        return run_isolated(node_names(args), rcl_args)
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


def run_isolated(names: list[str], rcl_args: list[str], stop_timeout_s: float = 10.0) -> int:
    """Start one ``python -m vtt_ros.nodes.<name>`` per node with the same ROS arguments; supervise them."""
    from vtt_ros.dds import confine_this_process

    confine_this_process()  # the children inherit the DDS profile
    children = [subprocess.Popen([sys.executable, "-m", f"vtt_ros.nodes.{name}", *rcl_args[1:]]) for name in names]
    stopping = False

    def request_stop(_signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    while not stopping and all(child.poll() is None for child in children):
        time.sleep(0.1)
    failed = [(name, child.returncode) for name, child in zip(names, children, strict=True)
              if child.returncode not in (None, 0)]
    for name, code in failed:
        print(f"vtt-stack: {name} exited with code {code}; stopping the others", file=sys.stderr)
    for child in children:
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    deadline = time.monotonic() + stop_timeout_s
    for child in children:
        try:
            child.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
    return failed[0][1] if failed else 0


if __name__ == "__main__":
    sys.exit(main())
