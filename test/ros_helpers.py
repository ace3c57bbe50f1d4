"""Helpers for tests that run real rclpy nodes: node subprocesses under the SHM-only profile, UDP checks."""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue

from vtt_ros.dds import confined_env

_SOCKET_LINK = re.compile(r"socket:\[(\d+)\]")
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_test_run() -> None:
    """``preexec_fn`` for node subprocesses: the kernel kills the child when the test process goes, however it
    goes. A node left running after its test (a teardown that never ran) keeps publishing plans and commands in
    the test run's domain, and a later run that reserves the same domain would receive them (seen: a
    controller_node and a stand-in planner still alive 2 h after their test)."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def popen_node(args: list[str], **kwargs: Any) -> subprocess.Popen:
    """``subprocess.Popen`` of a node (or stack, or player) process that dies with the test process."""
    return subprocess.Popen(args, preexec_fn=die_with_test_run, **kwargs)  # noqa: PLW1509 - async-signal-safe call


def socket_inodes(pid: int) -> set[int]:
    """Inodes of all sockets the process holds open (from /proc/<pid>/fd)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            match = _SOCKET_LINK.match(os.readlink(fd))
        except OSError:
            continue
        if match:
            inodes.add(int(match.group(1)))
    return inodes


def udp_inodes(pid: int) -> set[int]:
    """Inodes of the UDP (v4 + v6) sockets in the process's network namespace."""
    inodes = set()
    for table in ("udp", "udp6", "udplite", "udplite6"):
        path = Path(f"/proc/{pid}/net/{table}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if len(fields) > 9:
                inodes.add(int(fields[9]))
    return inodes


def udp_sockets_held(pid: int) -> set[int]:
    """UDP sockets held by ``pid`` (empty set = no UDP traffic possible from it)."""
    return socket_inodes(pid) & udp_inodes(pid)


def child_pids(pid: int) -> list[int]:
    """Live direct children of ``pid`` (vtt-stack --isolated's node processes)."""
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                children.append(int(stat.parent.name))
        except (OSError, ValueError):
            continue
    return children


def node_env() -> dict[str, str]:
    """Environment for node subprocesses: always the shipped SHM-only profile and this test run's domain."""
    env = confined_env(override=True)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_node(module: str, params: dict[str, Any] | None = None, log_path: Path | None = None,
               params_file: Path | None = None) -> subprocess.Popen:
    """Start ``python -m module --ros-args [--params-file F] -p k:=v ...`` with stdout+stderr to ``log_path``."""
    args = [sys.executable, "-m", module, "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    for key, value in (params or {}).items():
        args += ["-p", f"{key}:={value}"]
    out = open(log_path, "w") if log_path else subprocess.DEVNULL  # noqa: SIM115 - closed with the process
    return popen_node(args, env=node_env(), stdout=out, stderr=subprocess.STDOUT)


def spin_until(executor: Any, predicate: Any, timeout_s: float) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or the timeout passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if predicate():
            return True
    return False


def stop(proc: subprocess.Popen, timeout_s: float = 10.0) -> int:
    """SIGINT (like Ctrl-C) then wait; kill if it hangs. Returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def param_msg(name: str, value: Any) -> ParameterMsg:
    """rcl_interfaces/Parameter for a bool / int / float / str value (for the set_parameters services)."""
    if isinstance(value, bool):
        pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, int):
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    elif isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterMsg(name=name, value=pv)


def read_params_file(path: Path) -> dict[str, Any]:
    """A ``/**: ros__parameters:`` YAML file as a flat dict with dotted names."""
    import yaml

    def flatten(tree: dict, prefix: str = "") -> dict:
        out = {}
        for key, value in tree.items():
            if isinstance(value, dict):
                out.update(flatten(value, f"{prefix}{key}."))
            else:
                out[f"{prefix}{key}"] = value
        return out

    return flatten(yaml.safe_load(Path(path).read_text())["/**"]["ros__parameters"])


class ClientNode:
    """A test-side rclpy node in its own context with its own executor (no global rclpy state)."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, client: Any, request: Any, timeout_s: float = 10.0) -> Any:
        """Call a service and spin until the answer is in."""
        assert client.wait_for_service(timeout_sec=timeout_s), f"{client.srv_name} not available"
        future = client.call_async(request)
        assert spin_until(self.executor, future.done, timeout_s)
        return future.result()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
