"""vtt_ros.nodes.executors.StackExecutor: rclpy's multi-threaded executor without re-queueing waiting tasks."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from std_msgs.msg import Int32

from vtt_ros.nodes.executors import StackExecutor


class CountingPool:
    """Wraps an executor's thread pool and counts submissions."""

    def __init__(self, pool: object) -> None:
        self.pool, self.count = pool, 0

    def submit(self, fn: object, *args: object) -> object:
        self.count += 1
        return self.pool.submit(fn, *args)

    def shutdown(self, *args: object, **kwargs: object) -> None:
        self.pool.shutdown(*args, **kwargs)


def run_busy_node(executor_class: type, seconds: float = 0.6) -> tuple[int, dict[str, int]]:
    """One worker thread; a 10 ms timer whose callback takes 30 ms keeps it busy while a second timer's task
    waits in the pool queue. Returns (pool submissions, executed callbacks by timer)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("busy", context=ctx)
    group = ReentrantCallbackGroup()
    ran = {"slow": 0, "fast": 0}
    node.create_timer(0.01, lambda: (time.sleep(0.03), ran.__setitem__("slow", ran["slow"] + 1)), group)
    node.create_timer(0.01, lambda: ran.__setitem__("fast", ran["fast"] + 1), group)
    with pytest.warns(UserWarning, match="single thread"):
        executor = executor_class(num_threads=1, context=ctx)
    pool = CountingPool(executor._executor)
    executor._executor = pool
    executor.add_node(node)
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return pool.count, ran


def test_each_task_is_queued_once_while_the_worker_is_busy():
    submissions, ran = run_busy_node(StackExecutor)
    assert ran["slow"] >= 5 and ran["fast"] >= 5  # both timers keep running
    # every submission is a distinct task: at most the executed ones plus those still queued at the end
    assert submissions <= ran["slow"] + ran["fast"] + 3, (submissions, ran)


def test_rclpy_executor_re_queues_waiting_tasks_which_is_what_we_work_around():
    # documents the upstream behaviour (ros2/rclpy#1452); if a later rclpy fixes it, StackExecutor is moot
    submissions, ran = run_busy_node(MultiThreadedExecutor)
    if submissions <= ran["slow"] + ran["fast"] + 10:  # Jazzy 7.1.5 here: ~70 submissions for ~27 callbacks
        pytest.fail(f"rclpy no longer re-queues waiting tasks ({submissions} submissions for {ran}): "
                    "StackExecutor can go")


def test_stack_executor_delivers_messages_between_nodes():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    talker, listener = rclpy.create_node("talker", context=ctx), rclpy.create_node("listener", context=ctx)
    got: list[int] = []
    done = threading.Event()
    pub = talker.create_publisher(Int32, "/executor_test", 10)

    def on_message(msg: Int32) -> None:
        got.append(msg.data)
        if len(got) >= 20:
            done.set()

    listener.create_subscription(Int32, "/executor_test", on_message, 10)
    count = iter(range(1000))
    talker.create_timer(0.005, lambda: pub.publish(Int32(data=next(count))))
    executor = StackExecutor(num_threads=3, context=ctx)
    executor.add_node(talker)
    executor.add_node(listener)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        assert done.wait(10.0), got
    finally:
        executor.shutdown()
        spinner.join(5.0)
        talker.destroy_node()
        listener.destroy_node()
        rclpy.shutdown(context=ctx)
    assert got == sorted(got) and len(got) >= 20


@pytest.mark.parametrize("node_name", ["bev_node", "controller_node"])
def test_output_publishers_add_no_waitables_to_every_wake_up(node_name):
    # rclpy's default QoS-event handlers (2 per publisher) are re-entered by every executor wake-up; the nodes'
    # publishers go without them (vtt_ros.nodes.common.create_output_publisher), their subscriptions keep them
    import importlib

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    module = importlib.import_module(f"vtt_ros.nodes.{node_name}")
    node_class = next(v for k, v in vars(module).items() if k.endswith("Node") and k != "Node")
    node = node_class(context=ctx)
    try:
        ours = [p for p in node.publishers if p.topic_name.startswith(("/planning", "/control"))]
        assert ours and all(not p.event_handlers for p in ours)
        assert len(list(node.waitables)) <= 2 * len(list(node.subscriptions)) + 2  # + /rosout's
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_start_up_objects_are_frozen_out_of_the_collector():
    import gc

    from vtt_ros.nodes.common import freeze_startup_objects

    kept = [object() for _ in range(10)]
    try:
        freeze_startup_objects()
        assert gc.get_freeze_count() >= len(kept)  # not rescanned by later full collections
    finally:
        gc.unfreeze()
