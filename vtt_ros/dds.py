"""Keep DDS on this machine: the shipped SHM-only Fast DDS profile and the environment that selects it."""

from __future__ import annotations

import contextlib
import os
import re
from dataclasses import dataclass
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


# --- stale Fast DDS shared memory ---------------------------------------------------------------------------
# Fast DDS's SHM transport keeps its ports and segments in /dev/shm. Each has a lock file (``<name>_el`` or
# ``<name>_sl``) that its owner holds an flock on while it lives; the kernel releases the flock when the owner
# dies, however it dies. A process that died uncleanly (a killed episode, a crashed test) leaves the files behind;
# hundreds of them accumulate, and a new participant can then hang for good inside its port set-up
# (eProsima/Fast-DDS#1144, #2003: seen here, an episode stuck 12 min). This is the rule of Fast DDS's own
# ``fastdds shm clean`` (not shipped with the PyPI wheels): a lock file nobody holds marks a dead owner.
SHM_DIR = Path("/dev/shm")
_SEGMENT_LOCK = re.compile(r"^(fastrtps|fastdds)_[0-9a-z]{16}_(el|sl)$")
_PORT_LOCK = re.compile(r"^(fastrtps|fastdds)_port\d{1,5}_(el|sl)$")


@dataclass(frozen=True)
class ShmCleanup:
    """What :func:`clean_stale_shm` found: stale ports / segments removed, and those in use (kept)."""

    ports_removed: int = 0
    segments_removed: int = 0
    in_use: int = 0

    @property
    def removed(self) -> int:
        return self.ports_removed + self.segments_removed


def _lock_is_held(path: Path) -> bool:
    """True when some process holds an flock on ``path`` (a probe that would block means it is in use)."""
    import fcntl

    try:
        with open(path, "ab") as probe:
            fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return True  # unreadable (another user's, or gone): never remove what cannot be checked
    return False


def _remove(*paths: Path) -> None:
    for path in paths:
        with contextlib.suppress(OSError):
            path.unlink()


def clean_stale_shm(shm_dir: Path = SHM_DIR) -> ShmCleanup:
    """Remove the Fast DDS shared-memory ports and segments whose lock file nobody holds (their owner is gone,
    see above); files of live participants, and every other file, stay.

    A port without any lock file (only writers opened it) stays too, as with Fast DDS's tool: whether some
    process still maps it cannot be told safely (/proc/<pid>/maps of other users' processes is unreadable).
    The stall watchdog of vtt-replay (:mod:`vtt_ros.fanout`) catches a hang that such a port still causes."""
    try:
        names = sorted(p.name for p in shm_dir.iterdir())
    except OSError:
        return ShmCleanup()
    return ShmCleanup(*_clean_locked(shm_dir, names))


def _clean_locked(shm_dir: Path, names: list[str]) -> tuple[int, int, int]:
    """The lock-file rule: (ports removed, segments removed, in use). A port or segment is stale when none of
    its lock files (``_el``, ``_sl``) is held."""
    locks: dict[str, list[Path]] = {}
    for name in names:
        if _PORT_LOCK.match(name) or _SEGMENT_LOCK.match(name):
            locks.setdefault(name[:-3], []).append(shm_dir / name)  # owner: the port or segment itself
    ports = segments = in_use = 0
    for owner, files in locks.items():
        if any(_lock_is_held(lock) for lock in files):
            in_use += 1
            continue
        if "_port" in owner:
            _remove(shm_dir / owner, shm_dir / f"sem.{owner}_mutex", *files)
            ports += 1
        else:
            _remove(shm_dir / owner, *files)
            segments += 1
    return ports, segments, in_use


def clean_stale_shm_and_say(prog: str, shm_dir: Path = SHM_DIR) -> ShmCleanup:
    """:func:`clean_stale_shm`, saying on stderr what it removed (nothing when there was nothing stale).

    Run it before this program starts participants of its own: a participant being created at this moment
    could lose its new lock file to the probe (Fast DDS's tool has the same window)."""
    import sys

    cleanup = clean_stale_shm(shm_dir)
    if cleanup.removed:
        print(f"{prog}: removed {cleanup.ports_removed} stale Fast DDS shared-memory ports and "
              f"{cleanup.segments_removed} segments from {shm_dir} (their processes died without closing them; "
              f"{cleanup.in_use} in use kept)", file=sys.stderr)
    return cleanup


if __name__ == "__main__":  # python -m vtt_ros.dds: the same clean by hand (like `fastdds shm clean`)
    found = clean_stale_shm_and_say("vtt_ros.dds")
    print(f"{found.removed} stale ports / segments removed, {found.in_use} in use")
