"""Fan the episodes of ``vtt-replay`` out over worker processes: a local pool or an existing Ray cluster.

The pool itself is :mod:`vtt_ros.fanout` (shared with ``vtt-data generate`` and ``vtt-dagger``); here it runs
episode processes (``python -m vtt_ros.harness.episode``, see :mod:`vtt_ros.harness.episode`): every episode in
a process (group) of its own, with its stack, so that a crash of one (libsumo's segmentation faults, a stack
that dies) ends only that episode; a failed or lost attempt is retried once, then reported as a failed
:class:`Outcome` with the reason; an input error (a bad log) is not retried.

- :class:`LocalPool`: at most ``workers`` episode processes at a time on this machine.
- :class:`RayPool`: one Ray task per episode on the cluster at ``address``. The logs, the checkpoint, params
  files and ``--out`` must be at the same paths on every node (shared storage): the output bags are written
  there. Ray is an optional extra (``pip install vtt_ros[ray]``).

Ctrl-C: the running episodes get SIGINT (they stop their stacks, as a Ctrl-C of a sequential run does), then
SIGKILL after ``STOP_GRACE_S``; Ray tasks are cancelled the same way. No stack process outlives the run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from vtt_ros import fanout as pool_
from vtt_ros.fanout import (  # noqa: F401 - the names this module always had
    ATTEMPTS,
    POLL_S,
    RAY_INSTALL_HINT,
    STOP_GRACE_S,
    FanoutError,
    Outcome,
    crash_reason,
    import_ray,
    log_tail,
    read_result,
    stop_group,
)
from vtt_ros.harness.episode import EpisodeTask

EPISODE_RUNNER = "vtt_ros.harness.episode"


def episode_command(task_file: Path, result_file: Path) -> list[str]:
    return pool_.job_command(EPISODE_RUNNER, task_file, result_file)


class LocalPool(pool_.LocalPool):
    """At most ``workers`` episode processes at a time; their output goes to ``work_dir/<planner>__<log>.log``."""

    def __init__(self, workers: int, work_dir: Path, stall_timeout_s: float | None = None) -> None:
        super().__init__(workers, work_dir, EPISODE_RUNNER, stall_timeout_s)


class RayPool(pool_.RayPool):
    """One Ray task per episode on the cluster at ``address``, ``num_cpus`` per task."""

    def __init__(self, address: str, num_cpus: float = 1.0, stall_timeout_s: float | None = None) -> None:
        super().__init__(address, EPISODE_RUNNER, num_cpus, stall_timeout_s)


def run_tasks(tasks: Iterable[EpisodeTask], pool: LocalPool | RayPool,
              on_outcome: Callable[[Outcome], None] | None = None, desc: str = "episodes") -> list[Outcome]:
    """Run every episode on ``pool`` (retrying a failed attempt once); outcomes in the order of ``tasks``.

    ``on_outcome`` is called in the calling process as each episode finishes (to save it at once).
    Ctrl-C cancels the running tasks, then raises KeyboardInterrupt.
    """
    return pool_.run_tasks(tasks, pool, on_outcome, desc=desc, prog="vtt-replay",
                           detail=lambda task: f"log: {task.log_path}")
