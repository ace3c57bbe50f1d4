"""The multi-threaded executor of the one-process vtt-stack: rclpy's, minus a busy loop.

rclpy's ``MultiThreadedExecutor`` (Jazzy 7.1.x) keeps yielding a callback that it has submitted to its thread
pool but that no worker has started yet (``_wait_for_ready_callbacks`` re-yields every task that is "not
executing and not done"), and ``_spin_once_impl`` submits it again. While one worker is busy, the spin thread
therefore loops without waiting, holds the interpreter lock and floods the pool queue with copies of the same
task, starving the workers it is waiting for. Fixed upstream after Jazzy's release (ros2/rclpy#1452, #1547);
on two cores it made the one-process stack fall to ~2 Hz at 20 Hz input (bench/bench_stack_latency.py).

``StackExecutor`` submits each task once: when the wait yields a task that is still queued, it waits (without
the interpreter lock) until a worker picks it up instead of queueing it again.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    MultiThreadedExecutor,
    ShutdownException,
    TimeoutException,
)

QUEUED_WAIT_S = 0.005  # how long the spin thread waits for a worker to start a task it already queued


class StackExecutor(MultiThreadedExecutor):
    """``MultiThreadedExecutor`` that never queues a task twice (same constructor, same behaviour otherwise).

    ``submissions`` counts the tasks handed to the thread pool (for tests and diagnostics).
    """

    def __init__(self, num_threads: int | None = None, **kwargs: object) -> None:
        super().__init__(num_threads, **kwargs)
        self._queued: dict[object, threading.Event] = {}  # task -> set once a worker has started it
        self._queued_lock = threading.Lock()
        self.submissions = 0

    def _spin_once_impl(self, timeout_sec: float | None = None,
                        wait_condition: Callable[[], bool] = lambda: False) -> None:
        try:
            handler, _entity, _node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException, ConditionReachedException):
            return
        with self._queued_lock:
            started = self._queued.get(handler)
        if started is not None:  # yielded again before a worker took it: let the worker have the lock
            started.wait(QUEUED_WAIT_S)
            return
        started = threading.Event()
        with self._queued_lock:
            self._queued[handler] = started

        def run() -> None:
            started.set()
            try:
                handler()
            finally:
                with self._queued_lock:
                    self._queued.pop(handler, None)

        self.submissions += 1
        self._executor.submit(run)
        self._futures.append(handler)
        for future in self._futures[:]:  # as rclpy: drop finished tasks, raise their exceptions
            if future.done():
                self._futures.remove(future)
                future.result()
