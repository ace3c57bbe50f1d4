"""A pool of isolated job processes, local or on a Ray cluster: what ``vtt-replay`` (episodes), ``vtt-data
generate`` (maps) and ``vtt-dagger`` (rollouts) fan out on.

Every job runs in a process of its own (``python -m RUNNER TASK OUT``: RUNNER is a module whose ``main`` calls
:func:`job_main`), in a session (process group) of its own, so that the job and every process it started can be
stopped together, and so that a crash of one (libsumo's segmentation faults, a stack that dies, an out-of-memory
kill) ends only that job. libsumo runs one simulation per process and Ray reuses its worker processes: a Ray
task therefore starts the same fresh job process on its node. A failed or lost attempt is retried once, then
reported as a failed :class:`Outcome` with the reason; an input error (:class:`JobError` with ``retry=False``)
is not retried (it would fail the same way).

- :class:`LocalPool`: at most ``workers`` job processes at a time on this machine.
- :class:`RayPool`: one Ray task per job (``num_cpus`` each) on the cluster at ``address``; the result comes
  back through the object store. Inputs and outputs must be at the same paths on every node (shared storage).
  Ray is an optional extra (``pip install vtt_ros[ray]``).

Stall watchdog (``stall_timeout_s``, off by default): a job that calls :func:`beat` as it makes progress and then
goes ``stall_timeout_s`` without a beat is stopped and counts as a failed attempt (retried once). It catches what
no timeout inside the job can: a call that never returns, e.g. Fast DDS's start-up hang on stale shared memory
(eProsima/Fast-DDS#2003) inside participant creation. Before the stop the job writes the Python stack of every
thread to its log (faulthandler on SIGUSR1), so the log says where it hung.

A task is any picklable object with a unique ``name`` (str). Ctrl-C: the running jobs get SIGINT (they clean
up as a Ctrl-C of a sequential run does), then SIGKILL after ``STOP_GRACE_S``; Ray tasks are cancelled the same
way (``ray.cancel``, which raises KeyboardInterrupt inside the task). No job process outlives the run.

Low level on purpose: imports nothing of the project but :mod:`vtt_ros.dds` (the job's environment).
"""

from __future__ import annotations

import faulthandler
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from vtt_ros.dds import confined_env

ATTEMPTS = 2  # a failed job is retried once
HEARTBEAT_ENV = "VTT_FANOUT_HEARTBEAT"  # the file a job's beat() touches (set by the pool)
BEAT_PERIOD_S = 1.0  # beat() touches the file at most this often
STOP_GRACE_S = 20.0  # Ctrl-C: SIGINT, then SIGKILL after this (a ROS stack's own stop waits up to 15 s)
POLL_S = 0.2
RAY_INSTALL_HINT = "pip install 'vtt_ros[ray]' (or: pip install ray==<the version pinned in requirements.txt>)"


class FanoutError(RuntimeError):
    """The jobs cannot be fanned out as asked (e.g. --ray-address without Ray installed)."""


@dataclass
class JobError:
    """Why a job process gave no result (the exception it raised, and whether a retry could help)."""

    kind: str  # the exception's class name
    message: str
    retry: bool  # False: a bad input (the same again next time), True: a crash or a lost message


@dataclass
class Outcome:
    """What became of one job: its result or, failed, the reason."""

    task: Any
    result: object | None
    reason: str = ""
    attempts: int = 1
    input_error: bool = False  # failed on its input (a JobError with retry=False), not a crash

    @property
    def ok(self) -> bool:
        return self.result is not None


# --- the job process ---------------------------------------------------------------------------------------


def write_atomically(path: Path, payload: object) -> None:
    """Pickle ``payload`` to ``path`` through a temporary file (readers never see half a file)."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        pickle.dump(payload, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)


def _interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


_last_beat_s = 0.0


def beat() -> None:
    """Tell the pool's stall watchdog that this job makes progress (cheap: touches a file at most once per
    ``BEAT_PERIOD_S``; nothing outside a pool job)."""
    global _last_beat_s
    path = os.environ.get(HEARTBEAT_ENV)
    now = time.monotonic()
    if not path or now - _last_beat_s < BEAT_PERIOD_S:
        return
    _last_beat_s = now
    try:
        os.utime(path)
    except OSError:
        pass  # the pool removed it (the job is being stopped)


def stalled_for_s(heartbeat: Path, stall_timeout_s: float | None) -> float | None:
    """Seconds since the job's last beat when that exceeds ``stall_timeout_s`` (None: not stalled, or no
    watchdog)."""
    if not stall_timeout_s:
        return None
    try:
        age_s = time.time() - heartbeat.stat().st_mtime
    except OSError:
        return None
    return age_s if age_s > stall_timeout_s else None


def stop_stalled(proc: subprocess.Popen) -> None:
    """Have a stalled job write every thread's Python stack to its log, then stop its group."""
    try:
        os.kill(proc.pid, signal.SIGUSR1)  # faulthandler (job_main): works while the job is stuck in C code
        time.sleep(1.0)
    except ProcessLookupError:
        pass
    stop_group(proc.pid, signal.SIGTERM, 5.0)  # a job stuck in C code never runs its SIGTERM handler: SIGKILL
    proc.wait()


def stall_reason(age_s: float, stall_timeout_s: float) -> str:
    return (f"stalled: no progress for {age_s:.0f} s (stall timeout {stall_timeout_s:.0f} s), stopped; its log "
            "holds the Python stack of every thread at the stop")


def job_main(run: Callable[[Any], object], input_errors: tuple[type[BaseException], ...] = (),
             argv: list[str] | None = None) -> int:
    """The body of a job process ``python -m RUNNER TASK OUT``: unpickle TASK, ``run`` it, pickle the result
    (never None) to OUT; an exception is pickled as a :class:`JobError` (``input_errors``: not retried), exit 1.
    """
    faulthandler.enable()  # a segmentation fault (libsumo) leaves the Python stack in the job's log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # the stall watchdog asks where the job hangs
    # the pool stops a job with SIGINT (or SIGTERM): either raises here, so that the job cleans up, even when
    # this process inherited SIGINT ignored (a run started in the background)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    # ... or blocked: a Ray worker runs its tasks with SIGINT blocked, and a child inherits the mask (a stop
    # that came before this point is delivered here)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    task_path, out_path = (argv if argv is not None else sys.argv[1:])[:2]
    task = pickle.loads(Path(task_path).read_bytes())
    try:
        result = run(task)
    except input_errors as err:  # the input itself: a retry gives the same
        write_atomically(Path(out_path), JobError(type(err).__name__, str(err), retry=False))
        return 1
    except Exception as err:  # noqa: BLE001 - any other failure of the job is reported, never lost
        traceback.print_exc()
        write_atomically(Path(out_path), JobError(type(err).__name__, str(err), retry=True))
        return 1
    write_atomically(Path(out_path), result)
    return 0


# --- the pools ---------------------------------------------------------------------------------------------


def job_command(runner: str, task_file: Path, result_file: Path) -> list[str]:
    return [sys.executable, "-m", runner, str(task_file), str(result_file)]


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
    """A one-line reason for a job process that left no result (killed by a signal, or exited)."""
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


def _stem(task: Any) -> str:
    return task.name.replace("/", "__")


def _heartbeat_env(heartbeat: Path) -> dict[str, str]:
    heartbeat.touch()  # the job's first beat: its start
    return {**confined_env(), HEARTBEAT_ENV: str(heartbeat)}


class LocalPool:
    """At most ``workers`` processes ``python -m runner`` at a time; their output goes to
    ``work_dir/<task name>.log`` (appended over attempts). ``stall_timeout_s``: the stall watchdog (module
    docstring; None: none)."""

    def __init__(self, workers: int, work_dir: Path, runner: str, stall_timeout_s: float | None = None) -> None:
        self.workers = max(1, int(workers))
        self.work_dir = Path(work_dir)
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.runner = runner
        self.stall_timeout_s = stall_timeout_s
        self.running: dict[str, tuple[Any, subprocess.Popen, Path, Path]] = {}

    def has_room(self) -> bool:
        return len(self.running) < self.workers

    def log_file(self, task: Any) -> Path | None:
        return self.work_dir / f"{_stem(task)}.log"

    def submit(self, task: Any) -> None:
        task_file, result_file = self.work_dir / f"{_stem(task)}.task", self.work_dir / f"{_stem(task)}.result"
        log_file = self.log_file(task)
        task_file.write_bytes(pickle.dumps(task))
        result_file.unlink(missing_ok=True)
        env = _heartbeat_env(self._heartbeat(task))
        with open(log_file, "a") as log:
            proc = subprocess.Popen(job_command(self.runner, task_file, result_file), env=env,
                                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.running[task.name] = (task, proc, result_file, log_file)

    def _heartbeat(self, task: Any) -> Path:
        return self.work_dir / f"{_stem(task)}.heartbeat"

    def poll(self) -> list[tuple[Any, object]]:
        """Finished attempts: (task, result | JobError | crash reason str); a stalled job is stopped here."""
        finished = []
        for name, (task, proc, result_file, log_file) in list(self.running.items()):
            stalled_s = None
            if proc.poll() is None:
                stalled_s = stalled_for_s(self._heartbeat(task), self.stall_timeout_s)
                if stalled_s is None:
                    continue
                stop_stalled(proc)
            del self.running[name]
            stop_group(proc.pid, signal.SIGTERM, 5.0)  # what a crashed job left (e.g. a stack's processes)
            got = read_result(result_file) if stalled_s is None else None
            result_file.unlink(missing_ok=True)
            self._heartbeat(task).unlink(missing_ok=True)
            (self.work_dir / f"{_stem(task)}.task").unlink(missing_ok=True)
            if stalled_s is not None:
                got = stall_reason(stalled_s, self.stall_timeout_s)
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


def _interrupt_job(proc: subprocess.Popen) -> None:
    """Ctrl-C the job process ``proc`` (its group: SIGINT), give it ``STOP_GRACE_S`` to clean up, then stop what
    is left of its group. The job is reaped first: an exited but unreaped leader would keep its group alive."""
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:
        pass
    try:
        proc.wait(STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        pass
    stop_group(proc.pid, signal.SIGTERM, 5.0)


def _ray_job(runner: str, task_bytes: bytes, cwd: str | None = None,
             stall_timeout_s: float | None = None) -> tuple[int, bytes | None, str]:
    """The Ray task: run one job process on this node, in the driver's working directory ``cwd`` where this
    node has it (relative paths then mean the same on shared storage), under the stall watchdog; (exit code,
    pickled result or None, log tail: a stall's reason as its last line)."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN and threading.current_thread() is threading.main_thread():
        # A cluster started from a background job (a CI script's `cmd &`) hands SIGINT ignored down to its
        # workers, and ray.cancel's KeyboardInterrupt (_thread.interrupt_main) then does nothing: the job
        # process would run on after a Ctrl-C of the driver. Ray runs a task in the worker's main thread.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with tempfile.TemporaryDirectory(prefix="vtt_job_") as tmp:
        task_file, result_file, log_file = Path(tmp) / "task", Path(tmp) / "result", Path(tmp) / "log"
        heartbeat = Path(tmp) / "heartbeat"
        task_file.write_bytes(task_bytes)
        env = _heartbeat_env(heartbeat)
        with open(log_file, "w") as log:
            proc = subprocess.Popen(job_command(runner, task_file, result_file), env=env, stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True,
                                    cwd=cwd if cwd and os.path.isdir(cwd) else None)
        stalled_s = None
        try:
            # ray.cancel raises KeyboardInterrupt through _thread.interrupt_main, which interrupts no system
            # call: a blocking proc.wait() would see it only once the job had ended, so wait in short sleeps
            while (returncode := proc.poll()) is None:
                if (stalled_s := stalled_for_s(heartbeat, stall_timeout_s)) is not None:
                    stop_stalled(proc)
                    returncode = proc.returncode
                    break
                time.sleep(POLL_S)
        except BaseException:  # ray.cancel: KeyboardInterrupt here; stop the job as a Ctrl-C would
            _interrupt_job(proc)
            raise
        stop_group(proc.pid, signal.SIGTERM, 5.0)
        if stalled_s is not None:
            return returncode, None, log_tail(log_file) + "\n" + stall_reason(stalled_s, stall_timeout_s)
        result = result_file.read_bytes() if result_file.is_file() else None
        return returncode, result, log_tail(log_file)


def import_ray() -> object:
    try:
        import ray
    except ImportError:
        raise FanoutError(f"--ray-address needs Ray, an optional extra: {RAY_INSTALL_HINT}") from None
    return ray


class RayPool:
    """One Ray task per job on the cluster at ``address`` (``auto``: the one this machine belongs to, or the
    one already initialised in this process), ``num_cpus`` per task; each runs ``python -m runner``."""

    def __init__(self, address: str, runner: str, num_cpus: float = 1.0,
                 stall_timeout_s: float | None = None) -> None:
        self.ray = import_ray()
        self.runner = runner
        self.stall_timeout_s = stall_timeout_s
        self.cwd = os.getcwd()
        self.own_connection = not self.ray.is_initialized()
        if self.own_connection:
            # the jobs' own output goes to their logs; the driver prints only the progress bar
            self.ray.init(address=address, log_to_driver=False)
        self.remote = self.ray.remote(_ray_job).options(num_cpus=num_cpus, max_retries=0)
        self.running: dict[object, Any] = {}

    def has_room(self) -> bool:
        return True  # Ray queues the tasks until a node has the CPUs

    def log_file(self, task: Any) -> Path | None:
        return None  # on the node that ran it, gone; the reason carries the log's last error line

    def submit(self, task: Any) -> None:
        self.running[self.remote.remote(self.runner, pickle.dumps(task), self.cwd, self.stall_timeout_s)] = task

    def poll(self) -> list[tuple[Any, object]]:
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
            last_line = tail.rstrip().rsplit("\n", 1)[-1]
            reason = last_line if last_line.startswith("stalled:") else crash_reason(returncode, tail)
            finished.append((task, pickle.loads(result) if result is not None else reason))
        return finished

    def cancel_all(self) -> None:
        refs = list(self.running)
        for ref in refs:
            self.ray.cancel(ref)  # force=False: KeyboardInterrupt in the task, which stops its job process
        if refs:
            self.ray.wait(refs, num_returns=len(refs), timeout=STOP_GRACE_S + 10.0)
        self.running.clear()

    def close(self) -> None:
        if self.own_connection:
            self.ray.shutdown()


def make_pool(runner: str, work_dir: Path, workers: int = 1, ray_address: str | None = None,
              stall_timeout_s: float | None = None) -> LocalPool | RayPool:
    """A :class:`RayPool` when ``ray_address`` is given, else a :class:`LocalPool` of ``workers``."""
    if ray_address:
        return RayPool(ray_address, runner, stall_timeout_s=stall_timeout_s)
    return LocalPool(workers, work_dir, runner, stall_timeout_s)


# --- running the tasks -------------------------------------------------------------------------------------


def run_tasks(tasks: Iterable[Any], pool: LocalPool | RayPool, on_outcome: Callable[[Outcome], None] | None = None,
              desc: str = "jobs", prog: str = "vtt", detail: Callable[[Any], str] | None = None,
              unit: str = "run", progress: bool = True) -> list[Outcome]:
    """Run every task on ``pool`` (retrying a failed attempt once); outcomes in the order of ``tasks``.

    ``on_outcome`` is called in the calling process as each task finishes (to save it at once). A retry and a
    final failure are written above the progress bar as ``prog: <name> ...``, with ``detail(task)`` (default:
    the job's log file) after a failure. Ctrl-C cancels the running tasks, then raises KeyboardInterrupt.
    """
    tasks = list(tasks)
    pending = deque(tasks)
    attempts: dict[str, int] = {}
    outcomes: dict[str, Outcome] = {}
    try:
        with tqdm(total=len(tasks), desc=desc, unit=unit, disable=not progress) as bar:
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
                        tqdm.write(f"{prog}: {task.name} failed ({_reason(got)}); retrying once", file=sys.stderr)
                        pending.appendleft(task)
                        continue
                    outcomes[task.name] = outcome
                    if not outcome.ok:
                        where = detail(task) if detail is not None else f"log: {pool.log_file(task) or 'none'}"
                        tqdm.write(f"{prog}: {task.name} FAILED: {outcome.reason} ({where})", file=sys.stderr)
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
    if isinstance(got, JobError):
        return f"{got.kind}: {got.message}"
    return str(got)


def _outcome(task: Any, got: object, attempts: int) -> Outcome | None:
    """The final outcome of an attempt, or None when it failed and gets another try."""
    if not isinstance(got, (JobError, str)):
        return Outcome(task, got, attempts=attempts)
    retry = not isinstance(got, JobError) or got.retry
    if retry and attempts < ATTEMPTS:
        return None
    return Outcome(task, None, reason=_reason(got), attempts=attempts, input_error=not retry)
