"""Background traffic demand: vehicle types (IDM, sublane lane changing) and randomTrips routes. ROS-free."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from vtt_ros.sim.sumo_env import SimError, random_trips_script, sumo_home

BACKGROUND_TYPE = "bg"

_VTYPES_XML = """<?xml version="1.0" encoding="UTF-8"?>
<additional>
    <vTypeDistribution id="bg">
        <vType id="bg_car" vClass="passenger" length="4.6" width="1.8" minGap="2.5" accel="2.6" decel="4.0"
               emergencyDecel="8.0" maxSpeed="30" speedFactor="normc(1.0,0.1,0.7,1.3)" carFollowModel="IDM"
               laneChangeModel="SL2015" lcSublane="1.0" maxSpeedLat="1.0" probability="0.85"/>
        <vType id="bg_truck" vClass="truck" length="8.0" width="2.4" height="3.2" minGap="3.0" accel="1.3"
               decel="3.5" emergencyDecel="7.0" maxSpeed="25" carFollowModel="IDM" laneChangeModel="SL2015"
               maxSpeedLat="0.8" probability="0.10"/>
        <vType id="bg_bus" vClass="bus" length="12.0" width="2.5" height="3.0" minGap="3.0" accel="1.2"
               decel="3.5" emergencyDecel="7.0" maxSpeed="20" carFollowModel="IDM" laneChangeModel="SL2015"
               maxSpeedLat="0.8" probability="0.05"/>
    </vTypeDistribution>
</additional>
"""


def write_vehicle_types(path: Path) -> Path:
    """Write the background vehicle-type distribution (``type="bg"``) as a SUMO additional file."""
    path = Path(path)
    path.write_text(_VTYPES_XML)
    return path


def generate_trips(net_path: Path, out_path: Path, vtypes_path: Path, seed: int, end_s: float,
                   period_s: float) -> Path:
    """randomTrips demand of background vehicles departing every ``period_s`` seconds until ``end_s``.

    The generator's comment header (it carries a wall-clock date) is stripped so equal seeds give equal files.
    """
    sumo_home()
    cmd = [sys.executable, str(random_trips_script()), "-n", str(net_path), "-o", str(out_path),
           "--seed", str(int(seed)), "-b", "0", "-e", f"{end_s:.1f}", "-p", f"{period_s:.3f}",
           "-r", str(Path(out_path).with_suffix(".validated.tmp")), "--fringe-factor", "5",
           "--min-distance", "100", "--validate", "--remove-loops",
           "-a", str(vtypes_path),
           "--trip-attributes", f'type="{BACKGROUND_TYPE}" departLane="best" departSpeed="max"']
    result = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if result.returncode != 0 or not Path(out_path).exists():
        raise SimError(f"randomTrips failed: {(result.stderr or result.stdout).strip()[-800:]}")
    text = re.sub(r"<!--.*?-->", "", Path(out_path).read_text(), flags=re.S)
    Path(out_path).write_text(text)
    Path(out_path).with_suffix(".validated.tmp").unlink(missing_ok=True)
    return Path(out_path)


def generate_pedestrians(net_path: Path, out_path: Path, seed: int, end_s: float, period_s: float) -> Path:
    """randomTrips walking persons (ids ``ped*``) on a net with sidewalks, one every ``period_s`` seconds."""
    sumo_home()
    cmd = [sys.executable, str(random_trips_script()), "-n", str(net_path), "-o", str(out_path),
           "--seed", str(int(seed) + 1), "-b", "0", "-e", f"{end_s:.1f}", "-p", f"{period_s:.3f}",
           "--pedestrians", "--prefix", "ped", "--min-distance", "50", "--max-distance", "600",
           "-r", str(Path(out_path).with_suffix(".validated.tmp"))]
    result = subprocess.run(cmd, capture_output=True, text=True, check=False)
    Path(out_path).with_suffix(".validated.tmp").unlink(missing_ok=True)
    if result.returncode != 0 or not Path(out_path).exists():
        raise SimError(f"randomTrips (pedestrians) failed: {(result.stderr or result.stdout).strip()[-800:]}")
    Path(out_path).write_text(re.sub(r"<!--.*?-->", "", Path(out_path).read_text(), flags=re.S))
    return Path(out_path)
