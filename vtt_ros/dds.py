"""Keep DDS on this machine: the shipped SHM-only Fast DDS profile and the environment that selects it."""

from __future__ import annotations

import os
from pathlib import Path

PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
SHM_ONLY_PROFILE = Path(__file__).resolve().parent / "resources" / "fastdds_shm_only.xml"


def confined_env(env: dict[str, str] | None = None, override: bool = False) -> dict[str, str]:
    """A copy of ``env`` (default: os.environ) with the SHM-only profile and Fast DDS selected.

    A profile the user set already is respected unless ``override`` (tests and CI always override).
    """
    out = dict(os.environ if env is None else env)
    if override or not out.get(PROFILE_ENV):
        out[PROFILE_ENV] = str(SHM_ONLY_PROFILE)
    out.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return out


def confine_this_process() -> str:
    """Select the SHM-only profile for this process before rclpy creates a participant; returns the profile."""
    if not os.environ.get(PROFILE_ENV):
        os.environ[PROFILE_ENV] = str(SHM_ONLY_PROFILE)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return os.environ[PROFILE_ENV]
