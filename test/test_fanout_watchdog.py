"""The pool's stall watchdog (vtt_ros.fanout): a job that stops making progress is stopped, says where it hung
and is retried once; a slow job that keeps beating is left alone."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from vtt_ros import fanout

RUNNER = '''
import sys
import time
from dataclasses import dataclass

from vtt_ros.fanout import beat, job_main


@dataclass
class Job:
    name: str
    beats: int  # seconds of progress (a beat each second) before it hangs or ends
    hangs: bool


def hang_in_a_call_that_never_returns():
    time.sleep(3600)  # a C call, as Fast DDS's participant creation is


def run(job):
    for _ in range(job.beats):
        beat()
        time.sleep(1.05)
    if job.hangs:
        hang_in_a_call_that_never_returns()
    return {"done": job.name}  # a str would read as a crash reason


if __name__ == "__main__":
    sys.exit(job_main(run))
'''
STALL_S = 3.0


@pytest.fixture
def runner(tmp_path, monkeypatch):
    (tmp_path / "stall_runner.py").write_text(RUNNER)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # the job processes import it with python -m
    monkeypatch.syspath_prepend(str(tmp_path))  # and so does this one, to make its tasks
    import stall_runner

    yield stall_runner
    sys.modules.pop("stall_runner", None)


def test_a_stalled_job_is_stopped_with_its_stack_in_the_log_and_retried_a_beating_one_finishes(runner, tmp_path):
    pool = fanout.LocalPool(2, tmp_path / "jobs", "stall_runner", stall_timeout_s=STALL_S)
    slow = runner.Job("slow", beats=6, hangs=False)  # runs twice the stall timeout, beating all along
    hung = runner.Job("hung", beats=2, hangs=True)
    started = time.monotonic()
    outcomes = {o.task.name: o for o in fanout.run_tasks([slow, hung], pool, progress=False)}
    took_s = time.monotonic() - started
    assert outcomes["slow"].ok and outcomes["slow"].result == {"done": "slow"}
    failed = outcomes["hung"]
    assert not failed.ok and failed.attempts == 2 and not failed.input_error
    assert failed.reason.startswith("stalled: no progress for") and f"stall timeout {STALL_S:.0f} s" in failed.reason
    log = (tmp_path / "jobs" / "hung.log").read_text()
    dumps = log.split("(most recent call first)")[1:]  # faulthandler's dumps, one per attempt
    assert len(dumps) == 2 and all("in hang_in_a_call_that_never_returns" in d for d in dumps)
    assert took_s < 60  # two attempts of about 2 s + 3 s, not the hour of the hang
    assert not list((tmp_path / "jobs").glob("*.heartbeat"))


def test_without_a_stall_timeout_nothing_is_stopped(runner, tmp_path):
    pool = fanout.LocalPool(1, tmp_path / "jobs", "stall_runner")
    [outcome] = fanout.run_tasks([runner.Job("quiet", beats=0, hangs=False)], pool, progress=False)
    assert outcome.ok  # beat() is a no-op without the pool's heartbeat file; no watchdog: no stop
    assert fanout.stalled_for_s(Path(tmp_path / "missing"), 1.0) is None


def test_a_stalled_ray_task_is_stopped_and_retried(runner, tmp_path):
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(tmp_path)}})
    try:
        pool = fanout.RayPool("auto", "stall_runner", stall_timeout_s=STALL_S)
        [outcome] = fanout.run_tasks([runner.Job("hung", beats=1, hangs=True)], pool, progress=False)
    finally:
        ray.shutdown()
    assert not outcome.ok and outcome.attempts == 2 and outcome.reason.startswith("stalled: no progress for")
