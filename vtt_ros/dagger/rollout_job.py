"""One rollout of ``vtt-dagger`` in a process of its own: ``python -m vtt_ros.dagger.rollout_job TASK OUT``.

:func:`vtt_ros.dagger.rounds.collect_round` starts one per log (locally or inside a Ray task,
:mod:`vtt_ros.fanout`): libsumo runs one world per process, and a crash ends only this rollout. TASK is a
pickled :class:`~vtt_ros.dagger.rounds.RolloutTask`; OUT receives :func:`~vtt_ros.dagger.rounds.run_rollout`'s
result, or a pickled :class:`~vtt_ros.fanout.JobError` and exit code 1.
"""

from __future__ import annotations

import sys

from vtt_ros.fanout import job_main


def main(argv: list[str] | None = None) -> int:
    from vtt_ros.dagger.rounds import run_rollout
    from vtt_ros.logs.reader import LogError
    from vtt_ros.train.checkpoint import CheckpointError

    return job_main(run_rollout, (LogError, CheckpointError, FileNotFoundError, ValueError), argv)


if __name__ == "__main__":
    sys.exit(main())
