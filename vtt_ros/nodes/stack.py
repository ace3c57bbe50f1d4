"""vtt-stack: bev_node, planner_node and controller_node in one process (multi-threaded executor).

Each node keeps its own parameters; the params files (``/**: ros__parameters:`` form) apply to all three.
Default files: params/bev.yaml, params/bev_fast.yaml (the shipped checkpoint's raster), params/planner.yaml,
params/controller.yaml - from the installed share/vtt_ros/params or this checkout. Every node still runs alone
(``bev_node``, ``planner_node``, ``controller_node``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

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


def build_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(prog="vtt-stack", description=__doc__.splitlines()[0],
                                     epilog="Extra ROS arguments follow --ros-args (e.g. -p use_sim_time:=true).")
    parser.add_argument("--params-file", action="append", default=None,
                        help="params file(s) instead of the defaults (repeatable, later files win)")
    parser.add_argument("--no-controller", action="store_true", help="run bev_node and planner_node only")
    args = parser.parse_args(remove_ros_args(argv)[1:])
    files = args.params_file or [str(params_dir() / name) for name in DEFAULT_FILES]
    for name in files:
        if not Path(name).is_file():
            parser.error(f"params file not found: {name}")
    ros_args = [a for a in argv[1:] if a not in remove_ros_args(argv)[1:]]
    if "--ros-args" in ros_args:
        ros_args.remove("--ros-args")
    rcl_args = [argv[0], "--ros-args"] + [x for f in files for x in ("--params-file", f)] + ros_args
    return args, rcl_args


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    from vtt_ros.dds import confine_this_process

    args, rcl_args = build_args(sys.argv if argv is None else argv)
    confine_this_process()
    rclpy.init(args=rcl_args)
    from vtt_ros.nodes.bev_node import BevNode
    from vtt_ros.nodes.controller_node import ControllerNode
    from vtt_ros.nodes.planner_node import PlannerNode

    nodes = [BevNode(), PlannerNode()] + ([] if args.no_controller else [ControllerNode()])
    executor = MultiThreadedExecutor(num_threads=len(nodes) + 1)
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


if __name__ == "__main__":
    sys.exit(main())
