"""The test helpers' own promise: a node process started by a test dies with the test process."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent

# a stand-in test process: starts a long-lived child through popen_node, prints its pid, then waits
PARENT = """
import sys, time
sys.path.insert(0, sys.argv[1])
from ros_helpers import popen_node
child = popen_node([sys.executable, "-c", "import time; time.sleep(120)"])
print(child.pid, flush=True)
time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "zombie" not in state


def test_a_node_started_by_a_test_dies_when_the_test_process_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(TEST_DIR)], stdout=subprocess.PIPE, text=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert _alive(child_pid)
        os.kill(parent.pid, signal.SIGKILL)  # no teardown, no finally: only the kernel can clean up
        parent.wait()
        deadline = time.monotonic() + 10.0
        while _alive(child_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child_pid), "the node outlived its test process"
    finally:
        if parent.poll() is None:
            parent.kill()
