"""The small sample logs in ``bags/``: a signalised left turn, a lane change and car-following, reproducible.

``vtt-data samples --out bags/`` re-creates them from a fixed seed: one 3x3 signalised grid (2 lanes per
direction) in ``bags/maps/sample_grid`` and one log per wanted scenario. Candidates are driven in the same
running world until one carries the wanted label, so the selection is deterministic too.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vtt_ros.logs.generate import MapJob, _write_episode, write_manifest
from vtt_ros.sim.episode import SensorModel, drive_ego, light_links
from vtt_ros.sim.net import NetSpec, lane_map_from_net, read_net
from vtt_ros.sim.routes import plan_route
from vtt_ros.sim.scenario import RecordingOptions, finish_episode, prepare_generated_world
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.sim.world import SumoWorld

SAMPLE_SEED = 7
SAMPLE_MAP = "sample_grid"


@dataclass
class SampleWish:
    """One sample log: its name, the route target to try and the labels it must carry."""

    name: str
    target: str
    required: tuple[str, ...]


SAMPLES = (
    SampleWish("signalised_left_turn", "left_turn", ("left_turn",)),
    SampleWish("lane_change", "lane_change", ("lane_change",)),
    SampleWish("car_following", "straight", ("car_following",)),
)


def sample_net_spec() -> NetSpec:
    """The sample world's network: every junction signalised, turnarounds nowhere."""
    return NetSpec(layout="grid", seed=SAMPLE_SEED, junctions_per_side=3, block_x_m=110.0, block_y_m=110.0,
                   lanes_per_direction=2, speed_limit_mps=11.11, junction_radius_m=11.0,
                   signalised_fraction=1.0, turnarounds="none")


def make_samples(out_dir: Path, max_log_s: float = 18.0, tries_per_sample: int = 40) -> list[dict]:
    """Write the sample logs (and their SUMO world) to ``out_dir``; returns the manifest entries."""
    out_dir = Path(out_dir)
    options = RecordingOptions(warmup_s=90.0, max_log_s=max_log_s, min_log_s=10.0, demand_period_s=1.2,
                               route_min_length_m=150.0, sensor=SensorModel(range_m=50.0))
    world_dir = out_dir / "maps" / SAMPLE_MAP
    if world_dir.exists():
        shutil.rmtree(world_dir)
    spec = prepare_generated_world(world_dir, sample_net_spec(), SAMPLE_SEED, 3600.0, options)
    job = MapJob(SAMPLE_MAP, str(out_dir), SAMPLE_SEED, 0.0, "test", sample_net_spec(), options=options)
    net = read_net(world_dir / spec.net_file)
    lane_map, index = lane_map_from_net(net)
    links = light_links(net, lane_map, index)
    rng = np.random.default_rng(SAMPLE_SEED)
    state_dir = world_dir / "states.tmp"
    state_dir.mkdir(exist_ok=True)
    entries = []
    with SumoWorld(spec, base_dir=world_dir) as world:
        world.advance(options.warmup_s)
        for number, wish in enumerate(SAMPLES):
            episode = _find(world, net, lane_map, links, wish, rng, options, state_dir / f"{number}.xml.gz",
                            tries_per_sample)
            entries.append(_write_episode(out_dir / wish.name, out_dir, world_dir, spec, job, episode))
    shutil.rmtree(state_dir, ignore_errors=True)
    write_manifest(out_dir, [job], entries, SAMPLE_SEED)
    return entries


def _find(world: SumoWorld, net: object, lane_map: object, links: list, wish: SampleWish,
          rng: np.random.Generator, options: RecordingOptions, state_file: Path, tries: int) -> object:
    for _ in range(tries):
        plan = plan_route(net, rng, wish.target, options.route_min_length_m)
        if plan is None:
            break
        try:
            episode = drive_ego(world, plan, options.max_log_s, state_path=state_file)
        except SimError:
            continue
        result = finish_episode(episode, net, lane_map, links, world.spec.step_length_s, options, rng, state_file)
        if result is not None and all(label in result.labels for label in wish.required):
            return result
    raise SimError(f"no candidate route produced a '{wish.name}' sample in {tries} tries")
