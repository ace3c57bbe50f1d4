"""Fan the episodes of ``vtt-replay`` out over worker processes: a local pool or an existing Ray cluster.

Every episode runs in a process of its own (``python -m vtt_ros.harness.episode``, see
:mod:`vtt_ros.harness.episode`), in a session (process group) of its own, so that the episode, its stack and
every node process of that stack can be stopped together, and so that a crash of one (libsumo's segmentation
faults, a stack that dies) ends only that episode. A failed or lost attempt is retried once, then reported as a
failed :class:`Outcome` with the reason; an input error (a bad log) is not retried (it would fail the same way).

- :class:`LocalPool`: at most ``workers`` episode processes at a time on this machine.
- :class:`RayPool`: one Ray task per episode (``num_cpus`` each) on the cluster at ``address``; the task starts
  the same episode process on its node and hands the result back through the object store. The logs, the
  checkpoint, params files and ``--out`` must be at the same paths on every node (shared storage): the output
  bags are written there. Ray is an optional extra (``pip install vtt_ros[ray]``).

Ctrl-C: the running episodes get SIGINT (they stop their stacks, as a Ctrl-C of a sequential run does), then
SIGKILL after ``STOP_GRACE_S``; Ray tasks are cancelled the same way (``ray.cancel``, which raises
KeyboardInterrupt inside the task). No stack process outlives the run.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from vtt_ros.dds import confined_env
from vtt_ros.harness.episode import EpisodeError, EpisodeTask

ATTEMPTS = 2  # a failed episode is retried once
STOP_GRACE_S = 20.0  # Ctrl-C: SIGINT, then SIGKILL after this (the stack's own stop waits up to 15 s)
POLL_S = 0.2
RAY_INSTALL_HINT = "pip install 'vtt_ros[ray]' (or: pip install ray==<the version pinned in requirements.txt>)"


class FanoutError(RuntimeError):
    """The episodes cannot be fanned out as asked (e.g. --ray-address without Ray installed)."""


@dataclass
class Outcome:
    """What became of one episode: its result (a ReplayResult) or, failed, the reason."""

    task: EpisodeTask
    result: object | None
    reason: str = ""
    attempts: int = 1

    @property
    def ok(self) -> bool:
        return self.result is not None


def episode_command(task_file: Path, result_file: Path) -> list[str]:
    return [sys.executable, "-m", "vtt_ros.harness.episode", str(task_file), str(result_file)]


def stop_group(pgid: int, sig: int = signal.SIGKILL, grace_s: float = 0.0) -> None:
    """Send ``sig`` to the process group ``pgid``; wait up to ``grace_s`` for it to be gone, then SIGKILL."""
    deadline = time.monotonic() + grace_s
    try:
        os.killpg(pgid, sig)
        while time.monotonic() < deadline:
            time.sleep(0.1)
            os.killpg(pgid, 0)  # ProcessLookupError once every member has exited
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def crash_reason(returncode: int, log_tail: str) -> str:
    """A one-line reason for an episode process that left no result (killed by a signal, or exited)."""
    if returncode < 0:
        try:
            what = f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            what = f"killed by signal {-returncode}"
    else:
        what = f"exited with code {returncode} and no result"
    lines = [line.strip() for line in log_tail.splitlines() if line.strip()]
    fatal = [line for line in lines if "Fatal Python error" in line or "Error" in line]
    return what + (f" ({(fatal or lines)[-1][:300]})" if lines else "")


def read_result(result_file: Path) -> object | None:
    if not result_file.is_file():
        return None
    return pickle.loads(result_file.read_bytes())


def log_tail(path: Path, size: int = 4096) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(max(0, path.stat().st_size - size))
            return f.read().decode(errors="replace")
    except OSError:
        return ""


class LocalPool:
    """At most ``workers`` episode processes at a time; their output goes to ``work_dir/<planner>__<log>.log``."""

    def __init__(self, workers: int, work_dir: Path) -> None:
        self.workers = max(1, int(workers))
        self.work_dir = Path(work_dir)
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.running: dict[str, tuple[EpisodeTask, subprocess.Popen, Path, Path]] = {}

    def has_room(self) -> bool:
        return len(self.running) < self.workers

    def submit(self, task: EpisodeTask) -> None:
        stem = task.name.replace("/", "__")
        task_file, result_file = self.work_dir / f"{stem}.task", self.work_dir / f"{stem}.result"
        log_file = self.work_dir / f"{stem}.log"
        task_file.write_bytes(pickle.dumps(task))
        result_file.unlink(missing_ok=True)
        with open(log_file, "a") as log:
            proc = subprocess.Popen(episode_command(task_file, result_file), env=confined_env(), stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self.running[task.name] = (task, proc, result_file, log_file)

    def poll(self) -> list[tuple[EpisodeTask, object]]:
        """Finished attempts: (task, ReplayResult | EpisodeError | crash reason str)."""
        finished = []
        for name, (task, proc, result_file, log_file) in list(self.running.items()):
            if proc.poll() is None:
                continue
            del self.running[name]
            stop_group(proc.pid, signal.SIGTERM, 5.0)  # what a crashed episode left (its stack's processes)
            got = read_result(result_file)
            result_file.unlink(missing_ok=True)
            (self.work_dir / f"{task.name.replace('/', '__')}.task").unlink(missing_ok=True)
            finished.append((task, got if got is not None else crash_reason(proc.returncode, log_tail(log_file))))
        return finished

    def cancel_all(self) -> None:
        for _task, proc, _result, _log in self.running.values():
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for _task, proc, _result, _log in self.running.values():
            try:
                proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                pass
            stop_group(proc.pid, signal.SIGTERM, 5.0)
        self.running.clear()

    def close(self) -> None:
        pass


def _ray_episode(task_bytes: bytes) -> tuple[int, bytes | None, str]:
    """The Ray task: run one episode process on this node; (exit code, pickled result or None, log tail)."""
    with tempfile.TemporaryDirectory(prefix="vtt_episode_") as tmp:
        task_file, result_file, log_file = Path(tmp) / "task", Path(tmp) / "result", Path(tmp) / "log"
        task_file.write_bytes(task_bytes)
        with open(log_file, "w") as log:
            proc = subprocess.Popen(episode_command(task_file, result_file), env=confined_env(), stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        try:
            returncode = proc.wait()
        except BaseException:  # ray.cancel: KeyboardInterrupt here; stop the episode as a Ctrl-C would
            stop_group(proc.pid, signal.SIGINT, STOP_GRACE_S)
            raise
        stop_group(proc.pid, signal.SIGTERM, 5.0)
        result = result_file.read_bytes() if result_file.is_file() else None
        return returncode, result, log_tail(log_file)


def import_ray() -> object:
    try:
        import ray
    except ImportError:
        raise FanoutError(f"--ray-address needs Ray, an optional extra: {RAY_INSTALL_HINT}") from None
    return ray


class RayPool:
    """One Ray task per episode on the cluster at ``address`` (``auto``: the one this machine belongs to, or
    the one already initialised in this process), ``num_cpus`` per task."""

    def __init__(self, address: str, num_cpus: float = 1.0) -> None:
        self.ray = import_ray()
        self.own_connection = not self.ray.is_initialized()
        if self.own_connection:
            # the episodes' own output goes to their logs; the driver prints only the progress bar
            self.ray.init(address=address, log_to_driver=False)
        self.remote = self.ray.remote(_ray_episode).options(num_cpus=num_cpus, max_retries=0)
        self.running: dict[object, EpisodeTask] = {}

    def has_room(self) -> bool:
        return True  # Ray queues the tasks until a node has the CPUs

    def submit(self, task: EpisodeTask) -> None:
        self.running[self.remote.remote(pickle.dumps(task))] = task

    def poll(self) -> list[tuple[EpisodeTask, object]]:
        if not self.running:
            return []
        ready, _ = self.ray.wait(list(self.running), num_returns=len(self.running), timeout=POLL_S)
        finished = []
        for ref in ready:
            task = self.running.pop(ref)
            try:
                returncode, result, tail = self.ray.get(ref)
            except self.ray.exceptions.RayError as err:  # the task or its node was lost
                finished.append((task, f"Ray task lost: {type(err).__name__}: {str(err).splitlines()[0][:300]}"))
                continue
            finished.append((task, pickle.loads(result) if result is not None else crash_reason(returncode, tail)))
        return finished

    def cancel_all(self) -> None:
        refs = list(self.running)
        for ref in refs:
            self.ray.cancel(ref)  # force=False: KeyboardInterrupt in the task, which stops its episode process
        if refs:
            self.ray.wait(refs, num_returns=len(refs), timeout=STOP_GRACE_S + 10.0)
        self.running.clear()

    def close(self) -> None:
        if self.own_connection:
            self.ray.shutdown()


def run_tasks(tasks: Iterable[EpisodeTask], pool: LocalPool | RayPool,
              on_outcome: Callable[[Outcome], None] | None = None, desc: str = "episodes") -> list[Outcome]:
    """Run every task on ``pool`` (retrying a failed attempt once); outcomes in the order of ``tasks``.

    ``on_outcome`` is called in the calling process as each episode finishes (to save it at once).
    Ctrl-C cancels the running tasks, then raises KeyboardInterrupt.
    """
    tasks = list(tasks)
    pending = deque(tasks)
    attempts: dict[str, int] = {}
    outcomes: dict[str, Outcome] = {}
    try:
        with tqdm(total=len(tasks), desc=desc, unit="run") as bar:
            while pending or pool.running:
                while pending and pool.has_room():
                    task = pending.popleft()
                    attempts[task.name] = attempts.get(task.name, 0) + 1
                    pool.submit(task)
                finished = pool.poll()
                if not finished:
                    time.sleep(POLL_S)
                for task, got in finished:
                    outcome = _outcome(task, got, attempts[task.name])
                    if outcome is None:
                        bar.write(f"vtt-replay: {task.name} failed ({_reason(got)}); retrying once")
                        pending.appendleft(task)
                        continue
                    outcomes[task.name] = outcome
                    if not outcome.ok:
                        bar.write(f"vtt-replay: {task.name} FAILED: {outcome.reason} (log: {task.log_path})")
                    if on_outcome is not None:
                        on_outcome(outcome)
                    bar.update()
    except KeyboardInterrupt:
        pool.cancel_all()
        raise
    finally:
        pool.close()
    return [outcomes[t.name] for t in tasks]


def _reason(got: object) -> str:
    if isinstance(got, EpisodeError):
        return f"{got.kind}: {got.message}"
    return str(got)


def _outcome(task: EpisodeTask, got: object, attempts: int) -> Outcome | None:
    """The final outcome of an attempt, or None when it failed and gets another try."""
    if not isinstance(got, (EpisodeError, str)):
        return Outcome(task, got, attempts=attempts)
    retry = not isinstance(got, EpisodeError) or got.retry
    if retry and attempts < ATTEMPTS:
        return None
    return Outcome(task, None, reason=_reason(got), attempts=attempts)
