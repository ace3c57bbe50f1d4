"""A SUMO world run through libsumo: background traffic plus one expert ego vehicle, sampled every step.

ROS-free. libsumo holds one simulation per process: use one :class:`SumoWorld` at a time per process and
worker processes for parallel worlds. Everything needed to restart a world is in :class:`WorldSpec`
(plus the state file saved when an ego is inserted, see :meth:`SumoWorld.save_state`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vtt_ros.scene import VehicleGeometry
from vtt_ros.sim.sumo_env import SimError, strip_generation_date, sumo_home

EGO_ID = "ego"
EGO_TYPE = "ego_type"
STEP_LENGTH_S = 0.1


@dataclass
class EgoType:
    """Parameters of the expert vehicle (SUMO vType); geometry matches :class:`VehicleGeometry`."""

    length_m: float = 4.8
    width_m: float = 1.9
    accel_mps2: float = 2.0
    decel_mps2: float = 3.0
    emergency_decel_mps2: float = 4.0
    max_speed_lat_mps: float = 0.8
    min_gap_m: float = 2.5
    speed_factor: float = 1.0
    # per-episode expert variety (see :func:`sample_ego_type`): applied to the ego vehicle itself when set
    tau_s: float | None = None  # IDM desired time headway
    lc_assertive: float | None = None  # SL2015 lane-change assertiveness (accepts smaller gaps when > 1)
    per_vehicle: bool = False  # accel / decel / minGap / tau / lcAssertive set on the vehicle at insertion


def sample_ego_type(rng: np.random.Generator, base: EgoType | None = None) -> EgoType:
    """An expert drawn from the background drivers' range, within what the expert may do: speed factor
    N(0.97, 0.07) clipped to [0.8, 1.05] (about a third drive at the limit, the rest below, never much above),
    accel 1.6-2.6 m/s^2, decel 2.5-3.5 m/s^2, minGap 1.8-3.2 m, tau 0.8-1.6 s, lcAssertive 0.7-1.5."""
    base = base or EgoType()
    return EgoType(length_m=base.length_m, width_m=base.width_m, accel_mps2=round(float(rng.uniform(1.6, 2.6)), 3),
                   decel_mps2=round(float(rng.uniform(2.5, 3.5)), 3), emergency_decel_mps2=base.emergency_decel_mps2,
                   max_speed_lat_mps=base.max_speed_lat_mps, min_gap_m=round(float(rng.uniform(1.8, 3.2)), 3),
                   speed_factor=round(float(np.clip(rng.normal(0.97, 0.07), 0.8, 1.05)), 3),
                   tau_s=round(float(rng.uniform(0.8, 1.6)), 3), lc_assertive=round(float(rng.uniform(0.7, 1.5)), 3),
                   per_vehicle=True)


@dataclass
class WorldSpec:
    """What re-creates a world: SUMO inputs (paths), seed and options. Paths may be relative to ``base_dir``."""

    net_file: str
    route_files: list[str] = field(default_factory=list)
    additional_files: list[str] = field(default_factory=list)
    sumocfg: str | None = None
    seed: int = 0
    step_length_s: float = STEP_LENGTH_S
    lateral_resolution_m: float = 0.8
    time_to_teleport_s: float = -1.0  # -1: nobody teleports, so the ego never jumps
    extra_options: list[str] = field(default_factory=list)
    ego_type: EgoType = field(default_factory=EgoType)

    def sumo_args(self, base_dir: Path | None = None, load_state: Path | None = None) -> list[str]:
        """Command line for ``libsumo.start`` (binary name first)."""
        def resolve(path: str) -> str:
            return str((Path(base_dir) / path) if base_dir is not None and not Path(path).is_absolute() else path)

        args = ["sumo"]
        if self.sumocfg:
            args += ["-c", resolve(self.sumocfg)]
        else:
            args += ["-n", resolve(self.net_file)]
            if self.route_files:
                args += ["-r", ",".join(resolve(p) for p in self.route_files)]
            if self.additional_files:
                args += ["-a", ",".join(resolve(p) for p in self.additional_files)]
        args += ["--seed", str(int(self.seed)), "--step-length", f"{self.step_length_s}",
                 "--lateral-resolution", f"{self.lateral_resolution_m}", "--default.carfollowmodel", "IDM",
                 "--time-to-teleport", f"{self.time_to_teleport_s}", "--collision.action", "warn",
                 "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
                 "--ignore-route-errors", "true", "--save-state.rng", "true", "--save-state.precision", "6",
                 *self.extra_options]
        if load_state is not None:
            args += ["--load-state", str(load_state)]
        return args

    def to_dict(self) -> dict:
        """JSON-ready dict (an expert without per-vehicle style is written as before those fields existed)."""
        data = asdict(self)
        if not self.ego_type.per_vehicle:
            for key in ("tau_s", "lc_assertive", "per_vehicle"):
                data["ego_type"].pop(key)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> WorldSpec:
        """Inverse of :meth:`to_dict`."""
        data = dict(data)
        data["ego_type"] = EgoType(**data.get("ego_type", {}))
        return cls(**data)


def spec_from_sumocfg(cfg_path: Path, seed: int = 0) -> WorldSpec:
    """A WorldSpec for an existing SUMO scenario; the net file is read from the config (clear errors if absent)."""
    cfg_path = Path(cfg_path)
    if not cfg_path.is_file():
        raise SimError(f"SUMO config not found: {cfg_path}")
    try:
        root = ET.parse(cfg_path).getroot()
    except ET.ParseError as err:
        raise SimError(f"cannot parse SUMO config {cfg_path}: {err}") from err
    net = root.find(".//net-file")
    if net is None or not net.get("value"):
        raise SimError(f"{cfg_path} names no <net-file>")
    net_path = (cfg_path.parent / net.get("value")).resolve()
    if not net_path.is_file():
        raise SimError(f"network file named in {cfg_path} not found: {net_path}")
    return WorldSpec(net_file=str(net_path), sumocfg=str(cfg_path.resolve()), seed=seed)


@dataclass
class StepRecord:
    """One simulation step. Ego pose is SUMO's front-bumper pose converted to the rear axle (``map`` frame)."""

    time_s: float
    ego_x_m: float
    ego_y_m: float
    ego_yaw_rad: float
    ego_speed_mps: float
    ego_lane: str  # SUMO lane id ('' when off the network)
    ego_leader_gap_m: float  # inf when there is no leader within the look-ahead
    others: np.ndarray  # [K, 7] x_m, y_m (box centre), yaw_rad, length_m, width_m, speed_mps, track_id
    other_classes: list[str]
    tls_states: dict[str, str]  # tls id -> SUMO state string


_CLASS_NAMES = {"passenger": "car", "truck": "truck", "bus": "bus", "bicycle": "bicycle",
                "pedestrian": "pedestrian", "motorcycle": "bicycle", "delivery": "car", "trailer": "truck"}


def yaw_from_sumo_angle(angle_deg: float) -> float:
    """SUMO heading (degrees clockwise from north) -> yaw (radians counter-clockwise from east)."""
    return math.atan2(math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)))


class SumoWorld:
    """One running SUMO simulation (libsumo). Use as a context manager."""

    def __init__(self, spec: WorldSpec, base_dir: Path | None = None, load_state: Path | None = None,
                 leader_lookahead_m: float = 60.0, context_range_m: float = 100.0) -> None:
        self.spec = spec
        self.base_dir = base_dir
        self.load_state = load_state
        self.leader_lookahead_m = leader_lookahead_m
        self.context_range_m = context_range_m  # objects are sampled this far from SUMO's ego (sensor + margin)
        self.geometry = VehicleGeometry(length_m=spec.ego_type.length_m, width_m=spec.ego_type.width_m)
        self._track_ids: dict[str, int] = {}
        self._ego_count = 0
        self._sumo = None

    def __enter__(self) -> SumoWorld:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start libsumo (raises SimError with SUMO's message when the inputs are bad)."""
        sumo_home()
        import libsumo

        try:
            libsumo.start(self.spec.sumo_args(self.base_dir, self.load_state))
        except Exception as err:  # libsumo raises its own TraCIException / FatalTraCIError
            raise SimError(f"SUMO failed to start: {err}") from err
        self._sumo = libsumo
        self._ensure_ego_type()

    def close(self) -> None:
        """Stop the simulation (safe to call twice)."""
        if self._sumo is not None:
            self._sumo.close()
            self._sumo = None

    @property
    def sumo(self) -> object:
        if self._sumo is None:
            raise SimError("world is not running")
        return self._sumo

    @property
    def time_s(self) -> float:
        return float(self.sumo.simulation.getTime())

    def _ensure_ego_type(self) -> None:
        vt = self.sumo.vehicletype
        if EGO_TYPE in vt.getIDList():
            return
        ego = self.spec.ego_type
        vt.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        vt.setLength(EGO_TYPE, ego.length_m)
        vt.setWidth(EGO_TYPE, ego.width_m)
        vt.setAccel(EGO_TYPE, ego.accel_mps2)
        vt.setDecel(EGO_TYPE, ego.decel_mps2)
        vt.setEmergencyDecel(EGO_TYPE, ego.emergency_decel_mps2)
        vt.setMaxSpeedLat(EGO_TYPE, ego.max_speed_lat_mps)
        vt.setMinGap(EGO_TYPE, ego.min_gap_m)
        vt.setSpeedFactor(EGO_TYPE, ego.speed_factor)
        vt.setImperfection(EGO_TYPE, 0.0)
        vt.setSpeedDeviation(EGO_TYPE, 0.0)  # the expert draws nothing at random: restarts replay it exactly

    def advance(self, seconds: float) -> None:
        """Step the simulation ``seconds`` without recording (warm-up)."""
        for _ in range(int(round(seconds / self.spec.step_length_s))):
            self.sumo.simulationStep()

    def save_state(self, path: Path) -> None:
        """Save the full simulation state (``.xml.gz``) so the world can be restarted exactly here."""
        self.sumo.simulation.saveState(str(path))
        strip_generation_date(Path(path))

    def add_ego(self, route_edges: list[str], depart_lane: str = "best") -> None:
        """Insert the expert on ``route_edges`` now; raises SimError when the route cannot be driven."""
        sumo = self.sumo
        self._ego_count += 1
        route_id = f"ego_route_{self._ego_count}"
        try:
            sumo.route.add(route_id, route_edges)
            sumo.vehicle.add(EGO_ID, route_id, typeID=EGO_TYPE, depart="now", departLane=depart_lane,
                             departSpeed="0", departPos="base")
            sumo.vehicle.setSpeedMode(EGO_ID, 31)
            sumo.vehicle.setSpeedFactor(EGO_ID, self.spec.ego_type.speed_factor)
            sumo.vehicle.setLaneChangeMode(EGO_ID, 0b011001010101)
            if self.spec.ego_type.per_vehicle:
                self._apply_ego_variety(self.spec.ego_type)
        except Exception as err:
            raise SimError(f"cannot insert the ego on route {route_edges}: {err}") from err
        if not sumo.vehicle.isRouteValid(EGO_ID):
            sumo.vehicle.remove(EGO_ID)  # not yet subscribed
            raise SimError(f"route cannot be driven (edges not connected): {route_edges}")
        self._subscribe_context()

    def _apply_ego_variety(self, ego: EgoType) -> None:
        """The expert's own driving style (the vType stays shared; these make a vehicle-specific copy)."""
        vehicle = self.sumo.vehicle
        vehicle.setAccel(EGO_ID, ego.accel_mps2)
        vehicle.setDecel(EGO_ID, ego.decel_mps2)
        vehicle.setEmergencyDecel(EGO_ID, ego.emergency_decel_mps2)
        vehicle.setMinGap(EGO_ID, ego.min_gap_m)
        if ego.tau_s is not None:
            vehicle.setTau(EGO_ID, ego.tau_s)
        if ego.lc_assertive is not None:
            vehicle.setParameter(EGO_ID, "laneChangeModel.lcAssertive", f"{ego.lc_assertive}")

    def remove_ego(self) -> None:
        """Take the ego out of the simulation (ends its context subscription first)."""
        tc = self.sumo.constants
        try:
            self.sumo.vehicle.unsubscribeContext(EGO_ID, tc.CMD_GET_VEHICLE_VARIABLE, self.context_range_m)
        except Exception:  # already gone
            pass
        self.sumo.vehicle.remove(EGO_ID)

    def ego_present(self) -> bool:
        return EGO_ID in self.sumo.vehicle.getIDList()

    def step(self) -> StepRecord | None:
        """Advance one step and sample it; None when the ego is not (or no longer) in the network."""
        sumo = self.sumo
        sumo.simulationStep()
        if EGO_ID in sumo.simulation.getStartingTeleportIDList():
            raise SimError("the ego was teleported (jammed); this must not happen with teleporting disabled")
        if EGO_ID not in sumo.vehicle.getIDList():
            return None
        return self._sample()

    def _sample(self) -> StepRecord:
        vehicle = self.sumo.vehicle
        fx, fy = vehicle.getPosition(EGO_ID)
        yaw = yaw_from_sumo_angle(vehicle.getAngle(EGO_ID))
        back = self.geometry.length_m - self.geometry.rear_overhang_m
        leader = vehicle.getLeader(EGO_ID, self.leader_lookahead_m)
        gap = float(leader[1]) if leader and leader[0] else math.inf
        others, classes = self._others()
        return StepRecord(
            time_s=self.time_s, ego_x_m=fx - back * math.cos(yaw), ego_y_m=fy - back * math.sin(yaw),
            ego_yaw_rad=yaw, ego_speed_mps=float(vehicle.getSpeed(EGO_ID)), ego_lane=vehicle.getLaneID(EGO_ID),
            ego_leader_gap_m=gap, others=others, other_classes=classes, tls_states=self._tls_states())

    def _subscribe_context(self) -> None:
        tc = self.sumo.constants
        self.sumo.vehicle.subscribeContext(
            EGO_ID, tc.CMD_GET_VEHICLE_VARIABLE, self.context_range_m,
            [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH, tc.VAR_SPEED, tc.VAR_VEHICLECLASS])

    def _pedestrians(self, ego_x_m: float, ego_y_m: float) -> tuple[list[tuple], list[str]]:
        """Walking persons within ``context_range_m`` (0.5 m boxes centred on their position)."""
        person = self.sumo.person
        rows = []
        for pid in sorted(person.getIDList()):
            x, y = person.getPosition(pid)
            if math.hypot(x - ego_x_m, y - ego_y_m) > self.context_range_m:
                continue
            track = self._track_ids.setdefault(pid, len(self._track_ids) + 1)
            rows.append((x, y, yaw_from_sumo_angle(person.getAngle(pid)), 0.5, 0.5, person.getSpeed(pid), track))
        return rows, ["pedestrian"] * len(rows)

    def _others(self) -> tuple[np.ndarray, list[str]]:
        """Vehicles within ``context_range_m`` of the ego (one libsumo context subscription, no per-car calls)."""
        tc = self.sumo.constants
        results = self.sumo.vehicle.getContextSubscriptionResults(EGO_ID) or {}
        rows, classes = [], []
        for vid in sorted(results):
            if vid == EGO_ID:
                continue
            values = results[vid]
            fx, fy = values[tc.VAR_POSITION]
            yaw = yaw_from_sumo_angle(values[tc.VAR_ANGLE])
            length = values[tc.VAR_LENGTH]
            track = self._track_ids.setdefault(vid, len(self._track_ids) + 1)
            rows.append((fx - 0.5 * length * math.cos(yaw), fy - 0.5 * length * math.sin(yaw), yaw, length,
                         values[tc.VAR_WIDTH], values[tc.VAR_SPEED], track))
            classes.append(_CLASS_NAMES.get(values[tc.VAR_VEHICLECLASS], "car"))
        if self.sumo.person.getIDCount() > 0:  # any scenario with walking persons (generated or a .sumocfg)
            ego_x, ego_y = self.sumo.vehicle.getPosition(EGO_ID)
            walkers, walker_classes = self._pedestrians(ego_x, ego_y)
            rows += walkers
            classes += walker_classes
        return np.asarray(rows, dtype=float).reshape(-1, 7), classes

    def _tls_states(self) -> dict[str, str]:
        tls = self.sumo.trafficlight
        return {tls_id: tls.getRedYellowGreenState(tls_id) for tls_id in tls.getIDList()}
