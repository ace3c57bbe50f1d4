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


DOMAIN_LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp")) / "vtt_ros_domains"
_held_domain_locks: list[object] = []  # open lock files: a domain stays reserved while this process lives


def reserve_private_domain(low: int = 1, high: int = 100) -> int:
    """A ROS domain id in ``low..high`` that no other vtt_ros process on this machine has reserved.

    Replays, tests and benchmarks each take a private domain so that latched plans and maps of one never reach
    another. A random pick alone collides now and then when several run at once (seen: a replay received another
    replay's map); here each pick is claimed with an exclusive ``flock`` on a file in ``DOMAIN_LOCK_DIR``, held
    until the process exits (the kernel releases it even on a crash). Child processes get the id through
    ROS_DOMAIN_ID. Falls back to an unreserved random id if every domain in the range is taken.
    """
    import fcntl
    import random

    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(range(low, high + 1))
    random.SystemRandom().shuffle(candidates)
    for domain_id in candidates:
        lock = open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115 - held for the process lifetime
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _held_domain_locks.append(lock)
        return domain_id
    return candidates[0]


def domain_is_reserved(domain_id: int) -> bool:
    """True if some process holds the reservation of ``domain_id`` (see :func:`reserve_private_domain`)."""
    import fcntl

    path = DOMAIN_LOCK_DIR / f"{domain_id}.lock"
    if not path.exists():
        return False
    with open(path, "w") as probe:
        try:
            fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(probe, fcntl.LOCK_UN)
    return False
