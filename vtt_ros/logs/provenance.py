"""Which generator made a data set: the vtt_ros and SUMO versions and a hash of the code that records logs.

The same ``vtt-data generate`` command gives the same logs only with the same generator: a change to the SUMO
worlds, the expert re-solve or the log writer changes the data under the same seed (seen: a 20-map set written
before the traffic-variety change could not be rebuilt later). So the manifest records
:func:`generator_version`, a resumed run re-records maps that another generator made, and a comparison of two
data sets can tell "other data" from "other generator".
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
from pathlib import Path

_PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # holds vtt_ros/ and msg_adapters/
# the sources that decide what a log holds: worlds and traffic, the expert, geometry, the message conversion
# and the bag writer (not the CLI, the cache or training)
GENERATOR_SOURCES = ("vtt_ros/sim", "vtt_ros/traj", "vtt_ros/geometry", "msg_adapters", "vtt_ros/logs/generate.py",
                     "vtt_ros/logs/map_job.py", "vtt_ros/logs/writer.py", "vtt_ros/logs/fast_factory.py",
                     "vtt_ros/scene.py", "vtt_ros/units.py", "vtt_ros/topics.py")


def generator_source_files(root: Path = _PACKAGE_ROOT) -> list[Path]:
    """The existing ``.py`` files of :data:`GENERATOR_SOURCES` under ``root``, sorted by relative path."""
    files: list[Path] = []
    for name in GENERATOR_SOURCES:
        path = root / name
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path] if path.is_file() else []
    return sorted(files, key=lambda p: p.relative_to(root).as_posix())


def generator_code_hash(root: Path = _PACKAGE_ROOT) -> str:
    """sha256 (first 16 hex digits) over the relative path and bytes of every generator source file."""
    digest = hashlib.sha256()
    for path in generator_source_files(root):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def _this_generator() -> tuple[tuple[str, str], ...]:
    # once per process: the code that runs is the code loaded at start, and every saved map and the manifest
    # ask for it
    return (("vtt_ros", _version("vtt_ros")), ("sumo", _version("eclipse-sumo")), ("code", generator_code_hash()))


def generator_version() -> dict[str, str]:
    """{"vtt_ros": package version, "sumo": eclipse-sumo version, "code": :func:`generator_code_hash`} of this
    process (hashed on the first call)."""
    return dict(_this_generator())


def describe_generator(record: dict[str, str] | None) -> str:
    """One line for logs and errors: ``vtt_ros 0.1.0, SUMO 1.28.0, code 1a2b...`` (None: not recorded)."""
    if not record:
        return "not recorded (made before vtt_ros recorded its generator)"
    return f"vtt_ros {record.get('vtt_ros', '?')}, SUMO {record.get('sumo', '?')}, code {record.get('code', '?')}"
