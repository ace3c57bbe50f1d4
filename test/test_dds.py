"""Private ROS domains: each vtt_ros process reserves its own, so concurrent replays / tests never cross-talk;
stale Fast DDS shared memory (what dead processes left in /dev/shm) is removed, that of live ones never."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from ros_helpers import popen_node

from vtt_ros.dds import SHM_DIR, clean_stale_shm, clean_stale_shm_and_say, domain_is_reserved, reserve_private_domain

CHILD = "from vtt_ros.dds import reserve_private_domain; import sys; print(reserve_private_domain(150, 152)); " \
        "sys.stdout.flush(); sys.stdin.read()"


def test_processes_get_different_domains_and_an_exit_frees_one():
    mine = reserve_private_domain(150, 152)
    assert domain_is_reserved(mine)
    children = [subprocess.Popen([sys.executable, "-c", CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True) for _ in range(2)]
    try:
        taken = [int(child.stdout.readline()) for child in children]
        assert sorted([mine, *taken]) == [150, 151, 152]  # three processes, three domains
        children[0].communicate("")  # that process exits: its domain is free again
        assert not domain_is_reserved(taken[0])
        assert domain_is_reserved(taken[1])
    finally:
        for child in children:
            child.kill()
            child.wait()


# --- stale Fast DDS shared memory ---------------------------------------------------------------------------

HOLD_LOCK = "import fcntl, sys; f = open(sys.argv[1], 'ab'); fcntl.flock(f, fcntl.LOCK_EX); print('held', " \
            "flush=True); sys.stdin.read()"


def _hold(path: Path) -> subprocess.Popen:
    """A process that holds an flock on ``path`` (as a live participant holds its lock files) until killed."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_only_ports_and_segments_whose_lock_nobody_holds_are_removed(tmp_path):
    files = ["fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el",  # dead owner: stale
             "fastrtps_fedcba9876543210", "fastrtps_fedcba9876543210_el",  # live owner
             "fastrtps_port7410", "fastrtps_port7410_el", "sem.fastrtps_port7410_mutex",  # dead listener
             "fastrtps_port7411", "fastrtps_port7411_el", "fastrtps_port7411_sl",  # one live shared listener
             "sem.fastrtps_port7411_mutex",
             "fastrtps_port7412", "sem.fastrtps_port7412_mutex",  # no lock file at all: cannot tell, kept
             "fastdds_port7413", "fastdds_port7413_el",  # Fast DDS 3 names, dead
             "notes_el", "fastrtps_port7410_el.bak"]  # not Fast DDS's
    for name in files:
        (tmp_path / name).write_bytes(b"")
    holders = [_hold(tmp_path / "fastrtps_fedcba9876543210_el"), _hold(tmp_path / "fastrtps_port7411_sl")]
    try:
        found = clean_stale_shm(tmp_path)
        assert (found.ports_removed, found.segments_removed, found.in_use) == (2, 1, 2)
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            ["fastrtps_fedcba9876543210", "fastrtps_fedcba9876543210_el", "fastrtps_port7411",
             "fastrtps_port7411_el", "fastrtps_port7411_sl", "sem.fastrtps_port7411_mutex", "fastrtps_port7412",
             "sem.fastrtps_port7412_mutex", "notes_el", "fastrtps_port7410_el.bak"])
        holders[0].kill()  # the owner dies uncleanly: the kernel drops its lock, its segment is now stale
        holders[0].wait()
        again = clean_stale_shm(tmp_path)
        assert (again.segments_removed, again.in_use) == (1, 1)
        assert not (tmp_path / "fastrtps_fedcba9876543210").exists()
    finally:
        for proc in holders:
            proc.kill()
            proc.wait()


PARTICIPANT = "import rclpy, sys; from std_msgs.msg import String; rclpy.init(); node = rclpy.create_node(" \
              "'shm_probe'); node.create_publisher(String, 'shm_probe', 10); node.create_subscription(String, " \
              "'shm_probe', print, 10); print('up', flush=True); sys.stdin.read()"


def test_a_live_participants_files_stay_and_a_killed_ones_are_removed():
    before = set(os.listdir(SHM_DIR))
    proc = popen_node([sys.executable, "-c", PARTICIPANT], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "up"
        time.sleep(1.0)
        own = {n for n in set(os.listdir(SHM_DIR)) - before if n.endswith(("_el", "_sl"))}
        assert own, "the participant made no Fast DDS lock files: is the SHM-only profile in use?"
        found = clean_stale_shm_and_say("test")
        assert found.in_use >= 1 and own <= set(os.listdir(SHM_DIR))  # a live participant loses nothing
    finally:
        proc.kill()  # as an out-of-memory kill or a SIGKILL after a stop's grace would
        proc.wait()
    clean_stale_shm()
    assert not own & set(os.listdir(SHM_DIR))  # its ports and segments went with its locks
