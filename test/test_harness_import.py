"""Importing the harness starts nothing: its private ROS domain is reserved when a harness / stack starts."""

from __future__ import annotations

import subprocess
import sys

from vtt_ros.dds import domain_is_reserved

# Child: import the harness modules, list its open files under the domain-lock folder, then reserve the domain
# (twice: one domain per process) and wait, so that the parent can see the lock held.
CHILD = """
import os, sys
import vtt_ros.harness.cli, vtt_ros.harness.runner as runner
from vtt_ros.dds import DOMAIN_LOCK_DIR
def locks():
    fds = [os.path.join("/proc/self/fd", fd) for fd in os.listdir("/proc/self/fd")]
    return [p for p in (os.path.realpath(fd) for fd in fds) if p.startswith(str(DOMAIN_LOCK_DIR.resolve()))]
print(len(locks()))
first, again = runner.harness_domain_id(), runner.harness_domain_id()
print(first, again, len(locks()))
sys.stdout.flush()
sys.stdin.read()
"""


def test_importing_the_harness_reserves_no_domain_until_it_starts():
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        held_after_import = int(child.stdout.readline())
        first, again, held_after_start = (int(x) for x in child.stdout.readline().split())
        assert held_after_import == 0
        assert first == again and held_after_start == 1  # one private domain per harness process
        assert domain_is_reserved(first)
        child.communicate("")
        assert not domain_is_reserved(first)
    finally:
        child.kill()
        child.wait()
