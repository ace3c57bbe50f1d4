"""Background traffic demand: vehicle types (IDM / Krauss, sublane lane changing) and randomTrips routes.

ROS-free. Two kinds of vehicle-type files:

- :func:`write_vehicle_types` without ``mix``: the fixed three-type distribution (sample logs, older data).
- with a :class:`TrafficMix`: a ``vTypeDistribution`` of many types drawn from the mix's seed -- per type
  car-following model (IDM, or Krauss with driver imperfection ``sigma``), ``tau``, ``accel`` / ``decel``,
  ``minGap``, lane-change assertiveness and eagerness, and a per-vehicle ``speedFactor`` distribution
  (``normc(mean, dev, min, max)``: every vehicle draws its own factor at insertion); cars, trucks, buses and
  bicycles. The same seed gives the same file.
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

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


@dataclass
class TrafficMix:
    """How varied the background traffic is: type counts, class shares (of departures) and the seed."""

    seed: int = 0
    car_types: int = 10
    krauss_share: float = 0.4  # share of car types driven by Krauss (imperfection sigma); the others use IDM
    truck_share: float = 0.08
    bus_share: float = 0.04
    bicycle_share: float = 0.05

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def _vtype(attrs: dict) -> str:
    text = " ".join(f'{key}="{value:.3g}"' if isinstance(value, float) else f'{key}="{value}"'
                    for key, value in attrs.items())
    return f"        <vType {text}/>"


def _speed_factor(mean: float, dev: float, low: float, high: float) -> str:
    return f"normc({mean:.3f},{dev:.3f},{low:.2f},{high:.2f})"


def vehicle_types_xml(mix: TrafficMix) -> str:
    """The ``bg`` vTypeDistribution drawn from ``mix`` (see the module docstring)."""
    rng = np.random.default_rng(mix.seed)
    car_share = 1.0 - mix.truck_share - mix.bus_share - mix.bicycle_share
    if car_share <= 0.0 or mix.car_types < 1:
        raise ValueError(f"traffic mix leaves no cars: {mix}")
    lines = []
    common = {"laneChangeModel": "SL2015", "lcSublane": 1.0}
    for i in range(mix.car_types):
        krauss = bool(rng.random() < mix.krauss_share)
        attrs = {"id": f"bg_car_{i}", "vClass": "passenger", "length": float(rng.uniform(4.0, 5.2)),
                 "width": float(rng.uniform(1.7, 1.95)), "minGap": float(rng.uniform(1.5, 3.5)),
                 "accel": float(rng.uniform(1.8, 3.4)), "decel": float(rng.uniform(3.5, 4.8)),
                 "emergencyDecel": 8.0, "tau": float(rng.uniform(0.7, 1.7)), "maxSpeed": 40.0,
                 "speedFactor": _speed_factor(float(rng.uniform(0.9, 1.12)), 0.08, 0.7, 1.35),
                 "carFollowModel": "Krauss" if krauss else "IDM"}
        if krauss:
            attrs["sigma"] = float(rng.uniform(0.2, 0.7))
        attrs.update(common, lcAssertive=float(rng.uniform(0.6, 2.5)), lcSpeedGain=float(rng.uniform(0.5, 2.0)),
                     maxSpeedLat=float(rng.uniform(0.8, 1.5)), probability=car_share / mix.car_types)
        lines.append(_vtype(attrs))
    for i in range(2):
        lines.append(_vtype({
            "id": f"bg_truck_{i}", "vClass": "truck", "length": float(rng.uniform(7.5, 12.0)), "width": 2.45,
            "height": 3.4, "minGap": float(rng.uniform(2.5, 4.0)), "accel": float(rng.uniform(0.9, 1.5)),
            "decel": float(rng.uniform(3.0, 4.0)), "emergencyDecel": 7.0, "tau": float(rng.uniform(1.2, 2.0)),
            "maxSpeed": 25.0, "speedFactor": _speed_factor(0.95, 0.06, 0.75, 1.1), "carFollowModel": "IDM",
            **common, "lcAssertive": float(rng.uniform(0.5, 1.2)), "maxSpeedLat": 0.8,
            "probability": mix.truck_share / 2}))
    lines.append(_vtype({
        "id": "bg_bus", "vClass": "bus", "length": 12.0, "width": 2.5, "height": 3.0, "minGap": 3.0, "accel": 1.2,
        "decel": 3.5, "emergencyDecel": 7.0, "tau": 1.4, "maxSpeed": 20.0,
        "speedFactor": _speed_factor(0.9, 0.05, 0.75, 1.05), "carFollowModel": "IDM", **common,
        "lcAssertive": 0.8, "maxSpeedLat": 0.8, "probability": mix.bus_share}))
    for i in range(2):
        lines.append(_vtype({
            "id": f"bg_bicycle_{i}", "vClass": "bicycle", "length": 1.8, "width": 0.65, "minGap": 0.5,
            "accel": float(rng.uniform(0.8, 1.5)), "decel": 3.0, "emergencyDecel": 6.0, "tau": 1.0,
            "maxSpeed": float(rng.uniform(5.0, 8.0)), "speedFactor": _speed_factor(1.0, 0.15, 0.6, 1.4),
            "carFollowModel": "Krauss", "sigma": 0.4, **common, "latAlignment": "right", "maxSpeedLat": 1.0,
            "probability": mix.bicycle_share / 2}))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<additional>\n'
            f'    <vTypeDistribution id="{BACKGROUND_TYPE}">\n' + "\n".join(lines)
            + "\n    </vTypeDistribution>\n</additional>\n")


def write_vehicle_types(path: Path, mix: TrafficMix | None = None) -> Path:
    """Write the background vehicle-type distribution (``type="bg"``) as a SUMO additional file: the fixed
    three types without ``mix``, else the varied distribution of :func:`vehicle_types_xml`."""
    path = Path(path)
    path.write_text(_VTYPES_XML if mix is None else vehicle_types_xml(mix))
    return path


def generate_trips(net_path: Path, out_path: Path, vtypes_path: Path, seed: int, end_s: float,
                   period_s: float, density_vphpkm: float | None = None) -> Path:
    """randomTrips demand of background vehicles departing every ``period_s`` seconds until ``end_s``, or,
    with ``density_vphpkm``, at that many departures per hour and km of lane (sparse ~50, dense ~400: the
    same density fills small and large nets alike).

    The generator's comment header (it carries a wall-clock date) is stripped so equal seeds give equal files.
    """
    sumo_home()
    rate = ["--insertion-density", f"{density_vphpkm:.2f}"] if density_vphpkm else ["-p", f"{period_s:.3f}"]
    cmd = [sys.executable, str(random_trips_script()), "-n", str(net_path), "-o", str(out_path),
           "--seed", str(int(seed)), "-b", "0", "-e", f"{end_s:.1f}", *rate,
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
