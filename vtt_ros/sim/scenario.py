"""Prepare world directories (net, vehicle types, demand, world.json) and drive balanced expert episodes.

ROS-free: produces :class:`vtt_ros.sim.episode.LogFrames`; :mod:`vtt_ros.logs.generate` writes them to bags.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vtt_ros.geometry import boxes_corners, boxes_overlap, footprint_boxes, on_road
from vtt_ros.scene import LaneMap, VehicleGeometry
from vtt_ros.sim.demand import TrafficMix, generate_pedestrians, generate_trips, write_vehicle_types
from vtt_ros.sim.episode import (
    Episode,
    LogFrames,
    SensorModel,
    build_frames,
    drive_ego,
    episode_labels,
    expert_trajectory,
    light_links,
)
from vtt_ros.sim.net import NetSpec, file_sha256, generate_net, lane_map_from_net, read_net, spec_dict
from vtt_ros.sim.routes import TARGETS, EgoPlan, check_route, plan_route
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.sim.world import EgoType, SumoWorld, WorldSpec, sample_ego_type, spec_from_sumocfg
from vtt_ros.traj.feasible import KinematicTrajectory, measure_motion

WORLD_JSON = "world.json"
TARGET_LABEL = {"left_turn": "left_turn", "right_turn": "right_turn", "u_turn": "u_turn",
                "lane_change": "lane_change", "straight": "car_following"}


@dataclass
class RecordingOptions:
    """How episodes are driven and recorded (seconds, metres)."""

    warmup_s: float = 60.0
    max_log_s: float = 60.0
    min_log_s: float = 5.0
    demand_period_s: float = 2.0
    # departures per hour and km of lane (randomTrips --insertion-density); overrides demand_period_s when set
    demand_density_vphpkm: float | None = None
    traffic_mix: TrafficMix | None = None  # varied background types (None: the fixed three-type mix)
    ego_variety: bool = False  # each episode's expert drawn by sample_ego_type (speed factor, accel, tau ...)
    pedestrian_period_s: float | None = None  # walking persons on sidewalks (needs a net with sidewalks)
    route_min_length_m: float = 250.0
    max_deviation_m: float = 20.0  # reject logs whose feasible expert strays further from SUMO's ego
    # logs whose expert box centre leaves the road (lanes + junction areas) are rejected as well
    sensor: SensorModel = field(default_factory=SensorModel)


def prepare_generated_world(world_dir: Path, net_spec: NetSpec, seed: int, duration_s: float,
                            options: RecordingOptions) -> WorldSpec:
    """Generate net + vehicle types + randomTrips demand in ``world_dir`` and write its ``world.json``."""
    world_dir.mkdir(parents=True, exist_ok=True)
    generate_net(net_spec, world_dir / "net.net.xml")
    return _finish_world(world_dir, "net.net.xml", seed, duration_s, options, {"net_spec": spec_dict(net_spec)})


def prepare_net_world(world_dir: Path, net_file: Path, seed: int, duration_s: float,
                      options: RecordingOptions) -> WorldSpec:
    """A world on a user-supplied ``.net.xml`` (copied into ``world_dir``) with generated demand."""
    net_file = Path(net_file)
    read_net(net_file)  # clear error when missing or invalid
    world_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(net_file, world_dir / "net.net.xml")
    return _finish_world(world_dir, "net.net.xml", seed, duration_s, options, {"source_net": str(net_file)})


def prepare_sumocfg_world(world_dir: Path, cfg_file: Path, seed: int) -> WorldSpec:
    """A world that runs an existing SUMO scenario (its own net, demand and signal programs)."""
    spec = spec_from_sumocfg(cfg_file, seed)
    world_dir.mkdir(parents=True, exist_ok=True)
    info = {"world": spec.to_dict(), "net_sha256": file_sha256(Path(spec.net_file)), "source_cfg": str(cfg_file)}
    (world_dir / WORLD_JSON).write_text(json.dumps(info, indent=2, sort_keys=True))
    return spec


def _finish_world(world_dir: Path, net_name: str, seed: int, duration_s: float, options: RecordingOptions,
                  extra: dict) -> WorldSpec:
    write_vehicle_types(world_dir / "vtypes.add.xml", options.traffic_mix)
    generate_trips(world_dir / net_name, world_dir / "background.rou.xml", world_dir / "vtypes.add.xml", seed,
                   duration_s, options.demand_period_s, options.demand_density_vphpkm)
    route_files = ["vtypes.add.xml", "background.rou.xml"]
    if options.pedestrian_period_s:
        generate_pedestrians(world_dir / net_name, world_dir / "pedestrians.rou.xml", seed, duration_s,
                             options.pedestrian_period_s)
        route_files.append("pedestrians.rou.xml")
    spec = WorldSpec(net_file=net_name, route_files=route_files, seed=seed)
    info = {"world": spec.to_dict(), "net_sha256": file_sha256(world_dir / net_name), **extra}
    if is_varied(options):  # (uniform worlds keep their older world.json byte for byte: the sample logs)
        info["demand"] = demand_record(options)
    (world_dir / WORLD_JSON).write_text(json.dumps(info, indent=2, sort_keys=True))
    return spec


DEMAND_LEVELS_VPHPKM = {"sparse": 50.0, "medium": 150.0, "dense": 350.0}
MIXED_DEMAND_VPHPKM = (40.0, 400.0)  # 'mixed': each map draws its density log-uniformly from this range


PEDESTRIAN_MAP_SHARE = 0.3  # varied generated maps that get sidewalks, crosswalks and walking persons
PEDESTRIAN_PERIOD_S = (2.0, 8.0)  # their departure period, drawn uniformly per map


def map_options(options: RecordingOptions, map_seed: int, demand: str | float | None,
                generated_net: bool = False) -> RecordingOptions:
    """One map's recording options: its own traffic mix (seeded by the map) and demand density.

    ``demand``: None keeps ``options`` (fixed period, as before); 'sparse' / 'medium' / 'dense' or a number
    (departures per hour and km of lane); 'mixed' draws log-uniformly from :data:`MIXED_DEMAND_VPHPKM`.
    A ``generated_net`` without pedestrians asked for gets them with probability :data:`PEDESTRIAN_MAP_SHARE`
    (the caller then generates the net with sidewalks and crossings). Deterministic for a given ``map_seed``.
    """
    if demand is None:
        return options
    rng = np.random.default_rng([map_seed, 14])
    if demand == "mixed":
        low, high = np.log(MIXED_DEMAND_VPHPKM)
        density = float(np.exp(rng.uniform(low, high)))
    else:
        density = DEMAND_LEVELS_VPHPKM.get(str(demand)) or float(demand)
    mix = TrafficMix(seed=int(rng.integers(2**31 - 1)))
    walkers = rng.random() < PEDESTRIAN_MAP_SHARE, round(float(rng.uniform(*PEDESTRIAN_PERIOD_S)), 2)
    pedestrians = options.pedestrian_period_s
    if pedestrians is None and generated_net and walkers[0]:
        pedestrians = walkers[1]
    return replace(options, demand_density_vphpkm=round(density, 1), traffic_mix=mix, ego_variety=True,
                   pedestrian_period_s=pedestrians)


def is_varied(options: RecordingOptions) -> bool:
    """True when demand density, traffic mix or expert style vary (what :func:`map_options` turns on)."""
    return bool(options.demand_density_vphpkm or options.traffic_mix or options.ego_variety)


def demand_record(options: RecordingOptions) -> dict:
    """What the background demand was made of (world.json, manifest): rate, traffic mix, expert variety."""
    return {"period_s": None if options.demand_density_vphpkm else options.demand_period_s,
            "density_vphpkm": options.demand_density_vphpkm,
            "traffic_mix": options.traffic_mix.to_dict() if options.traffic_mix else None,
            "ego_variety": options.ego_variety,
            "pedestrian_period_s": options.pedestrian_period_s}


class ScenarioBalancer:
    """Picks the next ego target so that every scenario type is well represented."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.counts: dict[str, int] = {}
        self.unavailable: set[str] = set()

    def next_target(self) -> str | None:
        """The available target whose scenario label has been seen least often (random tie-break)."""
        options = [t for t in TARGETS if t not in self.unavailable]
        if not options:
            return None
        scores = [self.counts.get(TARGET_LABEL[t], 0) + self.rng.random() * 0.5 for t in options]
        return options[int(np.argmin(scores))]

    def record(self, labels: list[str]) -> None:
        for label in labels:
            self.counts[label] = self.counts.get(label, 0) + 1


@dataclass
class RecordedEpisode:
    """One finished expert log before writing: frames, labels and what re-creates it."""

    frames: LogFrames
    labels: list[str]
    plan: EgoPlan
    start_time_s: float
    end_reason: str
    state_file: Path
    max_deviation_m: float
    motion_peaks: dict[str, float]
    ego_type: EgoType | None = None  # the expert's driving style in this episode


def record_episodes(world_dir: Path, spec: WorldSpec, total_s: float, seed: int, options: RecordingOptions,
                    state_dir: Path, on_progress: Callable[[float], None] | None = None,
                    fixed_plans: list[EgoPlan] | None = None) -> Iterator[RecordedEpisode]:
    """Run one world and yield expert episodes until ``total_s`` seconds are recorded (or plans run out)."""
    net_path = Path(spec.net_file) if Path(spec.net_file).is_absolute() else world_dir / spec.net_file
    net = read_net(net_path)
    lane_map, index = lane_map_from_net(net)
    links = light_links(net, lane_map, index)
    rng = np.random.default_rng(seed)
    balancer = ScenarioBalancer(rng)
    state_dir.mkdir(parents=True, exist_ok=True)
    recorded_s, count, failures = 0.0, 0, 0
    plans = list(fixed_plans) if fixed_plans is not None else None
    for plan in plans or []:
        check_route(net, plan.route_edges)  # clear error before any simulation
    with SumoWorld(spec, base_dir=world_dir) as world:
        world.advance(options.warmup_s)
        while recorded_s < total_s:
            plan = _next_plan(net, rng, balancer, options, plans)
            if plan is None:
                break
            state_file = state_dir / f"state_{count:04d}.xml.gz"
            if options.ego_variety:  # drawn from the world's rng: deterministic by seed
                world.spec = replace(world.spec, ego_type=sample_ego_type(rng, spec.ego_type))
            try:
                episode = drive_ego(world, plan, options.max_log_s, state_path=state_file)
            except SimError:
                failures += 1
                if plans is not None:
                    raise
                if failures > 20:
                    break
                continue
            result = finish_episode(episode, net, lane_map, links, spec.step_length_s, options, rng, state_file)
            count += 1
            if result is None:
                state_file.unlink(missing_ok=True)
                continue
            failures = 0
            result.ego_type = world.spec.ego_type if options.ego_variety else None
            balancer.record(result.labels)
            recorded_s += result.frames.duration_s
            if on_progress is not None:
                on_progress(result.frames.duration_s)
            yield result


def _next_plan(net: object, rng: np.random.Generator, balancer: ScenarioBalancer, options: RecordingOptions,
               plans: list[EgoPlan] | None) -> EgoPlan | None:
    if plans is not None:
        return plans.pop(0) if plans else None
    while (target := balancer.next_target()) is not None:
        plan = plan_route(net, rng, target, options.route_min_length_m)
        if plan is not None:
            return plan
        balancer.unavailable.add(target)
    return None


def offroad_frames(lane_map: LaneMap, trajectory: KinematicTrajectory, geometry: VehicleGeometry | None = None) -> int:
    """Number of samples whose ego box centre is off the road (lanes and junction areas)."""
    geometry = geometry or VehicleGeometry()
    boxes = footprint_boxes(trajectory.xy, trajectory.yaw_rad, geometry.length_m, geometry.width_m,
                            geometry.center_offset_m)
    return int(np.sum(~on_road(lane_map, boxes[:, :2])))


def overlap_frames(episode: Episode, trajectory: KinematicTrajectory, geometry: VehicleGeometry | None = None,
                   near_m: float = 15.0) -> int:
    """Number of samples in which the expert's box overlaps the true (noise-free) box of another vehicle."""
    geometry = geometry or VehicleGeometry()
    boxes = footprint_boxes(trajectory.xy, trajectory.yaw_rad, geometry.length_m, geometry.width_m,
                            geometry.center_offset_m)  # [T, 5]
    count = 0
    for i, record in enumerate(episode.records):
        centre = boxes[i, :2]
        near = record.others[np.hypot(record.others[:, 0] - centre[0], record.others[:, 1] - centre[1]) < near_m]
        others = boxes_corners(near[:, :5].reshape(-1, 5))
        ego = np.broadcast_to(boxes_corners(boxes[i:i + 1]), others.shape)
        if boxes_overlap(ego, others).any():
            count += 1
    return count


def finish_episode(episode: Episode, net: object, lane_map: object, links: list, dt_s: float,
                    options: RecordingOptions, rng: np.random.Generator, state_file: Path) -> RecordedEpisode | None:
    if len(episode.records) * dt_s < options.min_log_s:
        return None
    trajectory = expert_trajectory(episode.records, dt_s)
    raw_xy = np.array([(r.ego_x_m, r.ego_y_m) for r in episode.records])
    deviation = float(np.max(np.hypot(*(trajectory.xy - raw_xy).T)))
    if deviation > options.max_deviation_m or offroad_frames(lane_map, trajectory) > 0:
        return None
    sensor = SensorModel(**{**options.sensor.__dict__, "seed": int(rng.integers(2**31 - 1))})
    if overlap_frames(episode, trajectory) > 0:
        return None  # SUMO tolerates box overlaps (angled cars in junctions, long turning buses); experts do not
    frames = build_frames(episode, trajectory, lane_map, links, net, sensor)
    peaks = measure_motion(trajectory.x_m, trajectory.y_m, trajectory.yaw_rad, dt_s).max_abs()
    return RecordedEpisode(frames, episode_labels(episode, net, dt_s), episode.plan, episode.start_time_s,
                           episode.end_reason, state_file, deviation, peaks)
