"""Locate the SUMO installation (the eclipse-sumo wheel) and its tools; ROS-free."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path


class SimError(RuntimeError):
    """A world cannot be built or simulated (bad input file, undrivable route, SUMO failure)."""


def sumo_home() -> Path:
    """SUMO_HOME from the ``sumo`` wheel (sets the environment variable for sumolib / libsumo too)."""
    if "SUMO_HOME" not in os.environ:
        import sumo

        os.environ["SUMO_HOME"] = str(sumo.SUMO_HOME)
    return Path(os.environ["SUMO_HOME"])


def sumo_binary(name: str) -> str:
    """Absolute path of a SUMO executable such as ``netgenerate`` or ``netconvert``."""
    candidate = sumo_home() / "bin" / name
    if candidate.exists():
        return str(candidate)
    found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    if found is None:
        raise SimError(f"SUMO executable '{name}' not found (is eclipse-sumo installed?)")
    return found


def random_trips_script() -> Path:
    """Path of SUMO's ``tools/randomTrips.py``."""
    path = sumo_home() / "tools" / "randomTrips.py"
    if not path.exists():
        raise SimError(f"randomTrips.py not found under {path.parent}")
    return path
