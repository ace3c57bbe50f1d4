"""One (planner, log) episode of ``vtt-replay`` in a process of its own: ``python -m vtt_ros.harness.episode TASK OUT``.

The evaluation (:mod:`vtt_ros.harness.evaluation`) starts one such process per episode, locally or inside a Ray
task (:mod:`vtt_ros.harness.fanout`), so that whatever kills an episode - libsumo's segmentation faults, a stack
that dies, an out-of-memory kill - ends only that process: the run records the episode as failed and goes on.
The process holds the harness node and, in world-sim, the log's SUMO world (libsumo runs one simulation per
process); the stack it starts is a further process. Each episode process reserves its own private ROS domain
(:func:`vtt_ros.harness.runner.harness_domain_id`) unless the task names one, under the SHM-only Fast DDS profile.

TASK is a pickled :class:`EpisodeTask`; OUT receives the pickled :class:`~vtt_ros.harness.runner.ReplayResult`
(written to a temporary name, then renamed: a result file is always complete), or, when the episode raised, a
pickled :class:`EpisodeError` and exit code 1. Imports no torch, matplotlib or metrics: the stack does the
planning, the parent process the scoring.
"""

from __future__ import annotations

import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

from vtt_ros.fanout import JobError, job_main, write_atomically  # noqa: F401 - write_atomically: its old home
from vtt_ros.scene import Route

MODES_WITH_SUMO = ("world-sim",)


@dataclass
class EpisodeTask:
    """Everything one episode process needs (picklable; paths are where the task runs: shared storage)."""

    planner: str
    mode: str  # open-loop | log-sim | world-sim
    log_path: Path
    bag_out: Path  # the output bag (replaced when it exists)
    stack_log: Path  # the stack's stdout / stderr
    options: dict = field(default_factory=dict)  # StackOptions fields
    max_seconds: float | None = None
    frames_in_flight: int = 2
    expect_cost_maps: bool | None = None
    wheelbase_m: float = 2.7
    sensor_range_m: float = 50.0
    timeout_factor: float = 1.0
    route: Route | None = None  # world-sim: the expert's stretch of the route (ends the episode)
    key: str = ""  # the task's configuration hash (results of a finished task are reused when it matches)

    @property
    def name(self) -> str:
        return f"{self.planner}/{self.log_path.name}"


EpisodeError = JobError  # why an episode process gave no result (the name it always had)


def run_episode(task: EpisodeTask) -> object:
    """Start the stack, run the episode, stop the stack; the :class:`ReplayResult`. Runs in this process."""
    from vtt_ros.harness.runner import (
        Harness,
        StackOptions,
        StackProcess,
        run_log_sim,
        run_open_loop,
        run_world_sim,
    )
    from vtt_ros.logs.reader import read_log

    options = StackOptions(**task.options)
    # the evaluation checked before the first attempt that this is our own earlier output (or absent); a retry
    # finds what the failed attempt left, possibly a bag without metadata.yaml
    shutil.rmtree(task.bag_out, ignore_errors=True)
    task.bag_out.parent.mkdir(parents=True, exist_ok=True)
    stack = StackProcess(options, task.stack_log)
    harness = Harness(task.bag_out, options.domain_id)
    try:
        harness.wait_ready(stack)
        if task.mode == "open-loop":
            return run_open_loop(harness, stack, task.log_path, task.max_seconds, task.frames_in_flight,
                                 expect_cost_maps=task.expect_cost_maps)
        log = read_log(task.log_path)
        if task.mode == "log-sim":
            return run_log_sim(harness, stack, log, task.wheelbase_m, task.max_seconds)
        return run_world_sim(harness, stack, log, task.wheelbase_m, task.sensor_range_m, task.max_seconds,
                             task.route, task.timeout_factor)
    finally:
        harness.close()
        stack.stop()


def main(argv: list[str] | None = None) -> int:
    from vtt_ros.logs.reader import LogError

    return job_main(run_episode, (LogError, FileNotFoundError, ValueError), argv)


if __name__ == "__main__":
    sys.exit(main())
