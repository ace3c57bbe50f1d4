"""A stand-in planner process for the fault-injection tests: publishes a straight 10 m/s plan on
/planning/trajectory at 10 Hz, on the node clock (``use_sim_time`` follows /clock). Killing or stopping this
process is what a dead or frozen planner_node looks like to controller_node.

    python test/fault_planner.py T0_NS [--ros-args ...]   (T0_NS: when the ego was at x = 0, see the tests)
"""

from __future__ import annotations

import sys

import numpy as np
import rclpy
from nav_msgs.msg import Path
from rclpy.executors import ExternalShutdownException

import msg_adapters as ma
from vtt_ros import topics
from vtt_ros.dds import confine_this_process
from vtt_ros.nodes.common import STREAM_QOS
from vtt_ros.scene import Trajectory

SPEED_MPS = 10.0
PERIOD_S = 0.1


def straight_plan(stamp_ns: int, t0_ns: int) -> Trajectory:
    """12 poses every 0.5 s along y = 0 at SPEED_MPS, from where the ego is at ``stamp_ns``."""
    t_s = 0.5 * np.arange(1, 13)
    x0 = SPEED_MPS * (stamp_ns - t0_ns) / 1e9
    xy = np.column_stack([x0 + SPEED_MPS * t_s, np.zeros(12)])
    return Trajectory(stamp_ns, t_s, xy, np.zeros(12), np.full(12, SPEED_MPS))


def main() -> None:
    t0_ns = int(sys.argv[1])
    confine_this_process()
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("fault_planner")
    pub = node.create_publisher(Path, topics.TRAJECTORY.name, STREAM_QOS)
    factory = ma.RclpyFactory()

    def tick() -> None:
        now = node.get_clock().now().nanoseconds
        if now > 0:
            pub.publish(ma.trajectory_to_path(straight_plan(now, t0_ns), factory))

    node.create_timer(PERIOD_S, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
