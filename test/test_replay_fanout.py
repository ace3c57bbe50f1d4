"""vtt-replay's fan-out: episodes in processes of their own (--workers), on a local Ray cluster (--ray-address),
the same per-episode metrics as a sequential run, a crashing episode retried then reported, resume, Ctrl-C."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from vtt_ros.harness import fanout
from vtt_ros.harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
LOGS = ("lane_change", "signalised_left_turn")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("fanout")
    for name in (*LOGS, "maps"):
        shutil.copytree(BAGS / name, root / "logs" / name)
    return root


def _args(logs: Path, out: Path, *extra: str) -> list[str]:
    return [str(logs / "logs"), "--mode", "log-sim", "--out", str(out), "--planners", "constant_velocity",
            "--max-seconds", "2", "--no-figures", *extra]


def _episodes(out: Path) -> list[dict]:
    """metrics.json's per-episode rows without the wall-clock figures (those differ run to run by nature)."""
    return json.loads((out / "metrics.json").read_text())["constant_velocity"]["episodes"]


@pytest.fixture(scope="module")
def sequential(logs):
    out = logs / "sequential"
    assert main(_args(logs, out)) == 0
    return _episodes(out)


def test_two_workers_give_the_per_episode_metrics_of_a_sequential_run(logs, sequential):
    out = logs / "two_workers"
    assert main(_args(logs, out, "--workers", "2")) == 0
    assert [e["name"] for e in sequential] == list(LOGS)
    assert _episodes(out) == sequential
    states = [json.loads(p.read_text()) for p in sorted((out / "episodes").glob("*.json"))]
    assert [s["status"] for s in states] == ["done", "done"]  # written as each episode finished
    assert json.loads((out / "metrics.json").read_text())["failed_episodes"] == []


def test_a_local_ray_cluster_gives_the_per_episode_metrics_of_a_sequential_run(logs, sequential):
    import ray  # the dev install (make test) has the extra

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = logs / "ray"
        assert main(_args(logs, out, "--ray-address", "auto")) == 0
    finally:
        ray.shutdown()
    assert _episodes(out) == sequential
    assert all((out / "bags" / "constant_velocity" / name / "metadata.yaml").is_file() for name in LOGS)


def test_without_ray_the_ray_address_says_how_to_install_the_extra(logs, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails, as without the extra
    with pytest.raises(SystemExit):
        main(_args(logs, logs / "no_ray", "--ray-address", "auto"))
    assert "pip install 'vtt_ros[ray]'" in capsys.readouterr().err
    with pytest.raises(fanout.FanoutError, match=r"vtt_ros\[ray\]"):
        fanout.RayPool("auto")


def _signal_when_started(monkeypatch, log_name: str, sig: signal.Signals, groups: list[int],
                         beats: list[float] | None = None) -> None:
    """Every attempt of ``log_name``'s episode gets ``sig`` once its stack has started; the process groups of
    those attempts are appended to ``groups``, and (``beats``) the other episodes' heartbeat times to ``beats``.
    SIGSEGV: a libsumo-like crash, no Python clean-up runs. SIGSTOP: a hang, as inside a C call that never
    returns."""
    submit = fanout.LocalPool.submit

    def signalling_submit(self, task):
        submit(self, task)
        proc, heartbeat = self.running[task.name][1], self._heartbeat(task)
        if task.log_path.name != log_name:
            if beats is not None:
                threading.Thread(target=_watch_heartbeat, args=(proc, heartbeat, beats), daemon=True).start()
            return
        groups.append(proc.pid)

        def send():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not (task.stack_log.is_file() and task.stack_log.stat().st_size):
                time.sleep(0.1)
            time.sleep(1.0)
            proc.send_signal(sig)

        threading.Thread(target=send, daemon=True).start()

    monkeypatch.setattr(fanout.LocalPool, "submit", signalling_submit)


def _watch_heartbeat(proc: subprocess.Popen, heartbeat: Path, beats: list[float]) -> None:
    while proc.poll() is None:
        with contextlib.suppress(OSError):
            beats.append(heartbeat.stat().st_mtime)
        time.sleep(0.2)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_crashing_episode_is_retried_then_reported_the_others_kept_and_a_rerun_resumes(logs, sequential,
                                                                                         monkeypatch, capsys):
    out = logs / "crash"
    groups: list[int] = []
    with monkeypatch.context() as patch:
        _signal_when_started(patch, "lane_change", signal.SIGSEGV, groups)
        assert main(_args(logs, out, "--workers", "2")) == 1
    assert "1 episode(s) failed" in capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    [failed] = metrics["failed_episodes"]
    assert failed["planner"] == "constant_velocity" and failed["log"].endswith("lane_change")
    assert failed["attempts"] == 2 and "SIGSEGV" in failed["reason"]
    assert [e["name"] for e in metrics["constant_velocity"]["episodes"]] == ["signalised_left_turn"]
    assert metrics["constant_velocity"]["episodes"] == sequential[1:]
    assert "Failed episodes" in (out / "summary.md").read_text()
    assert len(groups) == 2 and not any(_group_alive(g) for g in groups)  # no stack outlived its episode
    done = out / "episodes" / "constant_velocity__signalised_left_turn.pkl"
    saved_at = done.stat().st_mtime_ns

    assert main(_args(logs, out, "--workers", "2")) == 0  # resumes: only the failed episode runs again
    assert done.stat().st_mtime_ns == saved_at
    assert _episodes(out) == sequential
    assert json.loads((out / "metrics.json").read_text())["failed_episodes"] == []


def test_a_hung_episode_is_stopped_by_the_stall_watchdog_retried_then_reported(logs, sequential, monkeypatch,
                                                                                capsys):
    out = logs / "stalled"
    groups: list[int] = []
    beats: list[float] = []
    with monkeypatch.context() as patch:
        _signal_when_started(patch, "lane_change", signal.SIGSTOP, groups, beats)
        assert main(_args(logs, out, "--workers", "2", "--stall-timeout-s", "12")) == 1
    err = capsys.readouterr().err
    assert "lane_change failed (stalled: no progress for" in err and "retrying once" in err
    [failed] = json.loads((out / "metrics.json").read_text())["failed_episodes"]
    assert failed["log"].endswith("lane_change") and failed["attempts"] == 2
    assert failed["reason"].startswith("stalled: no progress for")
    assert _episodes(out) == sequential[1:]  # the other episode ran, beating, and was not stopped
    assert len(set(beats)) >= 3  # its harness beat as it went (the first touch is the pool's own)
    assert len(groups) == 2 and not any(_group_alive(g) for g in groups)  # nor did a frozen episode's stack live on


def test_a_bad_stall_timeout_is_refused(logs, capsys):
    with pytest.raises(SystemExit):
        main(_args(logs, logs / "bad_stall", "--stall-timeout-s", "-1"))
    assert "--stall-timeout-s must be >= 0" in capsys.readouterr().err


def _stack_pids(stack_log: Path) -> list[int]:
    """Processes whose stdout is ``stack_log`` (the stack started for that episode)."""
    pids = []
    for fd in Path("/proc").glob("[0-9]*/fd/1"):
        try:
            if Path(os.readlink(fd)) == stack_log:
                pids.append(int(fd.parts[2]))
        except OSError:
            continue
    return pids


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "sigterm"])
def test_ctrl_c_stops_the_running_episodes_and_their_stacks(logs, sig):
    out = logs / f"interrupted_{sig.name}"
    proc = subprocess.Popen([sys.executable, "-m", "vtt_ros.harness.cli", *_args(logs, out, "--workers", "2")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # Ctrl-C works even where pytest runs in the background (SIGINT ignored, inherited)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    stack_log = out / f"stack_constant_velocity_{LOGS[0]}.log"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _stack_pids(stack_log.resolve()):
        time.sleep(0.2)
    stacks = _stack_pids(stack_log.resolve())
    assert stacks, "the episode's stack did not start"
    proc.send_signal(sig)
    _stdout, stderr = proc.communicate(timeout=90)
    assert proc.returncode == 130 and "the same command resumes" in stderr
    assert not _stack_pids(stack_log.resolve())
    assert not any(Path(f"/proc/{pid}").exists() for pid in stacks)
