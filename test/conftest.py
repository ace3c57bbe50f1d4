"""Test-wide setup: DDS confined to shared memory, a private ROS domain per test run."""

from __future__ import annotations

import os

import pytest

from vtt_ros.dds import PROFILE_ENV, SHM_ONLY_PROFILE, clean_stale_shm_and_say, reserve_private_domain

# Set before anything imports rclpy / creates a participant. Tests always use the shipped SHM-only profile,
# whatever the developer's shell says, and a reserved private domain so parallel runs on one machine do not
# cross-talk (random alone collided now and then).
os.environ[PROFILE_ENV] = str(SHM_ONLY_PROFILE)
os.environ["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
os.environ["ROS_DOMAIN_ID"] = str(reserve_private_domain(1, 100))
os.environ.pop("ROS_LOCALHOST_ONLY", None)
# what crashed runs left in /dev/shm can hang a new participant for good (Fast-DDS#2003): clean before any starts
clean_stale_shm_and_say("pytest")


@pytest.fixture
def single_torch_thread():
    """Tiny tensors: one intra-op thread is faster, and robust when other jobs share the 2 cores."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def onnx_cache_root(tmp_path_factory):
    """A module's own folder whose ``cache/`` is the ONNX artifact cache (``XDG_CACHE_HOME``) while it runs."""
    root = tmp_path_factory.mktemp("onnx")
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(root / "cache")
    yield root
    if old is None:
        os.environ.pop("XDG_CACHE_HOME")
    else:
        os.environ["XDG_CACHE_HOME"] = old
