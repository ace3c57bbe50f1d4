"""One map of ``vtt-data generate`` in a process of its own: ``python -m vtt_ros.logs.map_job TASK OUT``.

:func:`vtt_ros.logs.generate.run_jobs` starts one per map (locally or inside a Ray task, :mod:`vtt_ros.fanout`):
libsumo runs one simulation per process, and a crash of SUMO ends only this map. TASK is a pickled
:class:`~vtt_ros.logs.generate.MapJob`; OUT receives its manifest entries (a list of dicts), or a pickled
:class:`~vtt_ros.fanout.JobError` and exit code 1.

Test-only hook: with ``VTT_TEST_CRASH_MAP=<map id>`` in the environment this process kills itself with SIGSEGV
before recording that map (how the tests reproduce a libsumo crash); nothing else reads it.
"""

from __future__ import annotations

import os
import signal
import sys

from vtt_ros.fanout import job_main

CRASH_ENV = "VTT_TEST_CRASH_MAP"


def run(job: object) -> list[dict]:
    from vtt_ros.logs.generate import run_map_job

    if os.environ.get(CRASH_ENV) == job.map_id:
        os.kill(os.getpid(), signal.SIGSEGV)  # test-only: a crash that no Python clean-up survives
    return run_map_job(job)


def main(argv: list[str] | None = None) -> int:
    from vtt_ros.sim.sumo_env import SimError

    return job_main(run, (SimError, FileNotFoundError, ValueError), argv)


if __name__ == "__main__":
    sys.exit(main())
