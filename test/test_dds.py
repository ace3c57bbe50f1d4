"""Private ROS domains: each vtt_ros process reserves its own, so concurrent replays / tests never cross-talk."""

from __future__ import annotations

import subprocess
import sys

from vtt_ros.dds import domain_is_reserved, reserve_private_domain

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
