"""Expert-demonstration datasets: many SUMO worlds recorded into rosbag2 logs plus a manifest.

Layout of ``--out DIR``::

    manifest.json                 seed, maps (split, net spec, net hash), logs (map, split, duration, types)
    maps/map_000/                 net.net.xml, vtypes.add.xml, background.rou.xml, world.json
    logs/map_000_log_0000/        rosbag2 (metadata.yaml + .mcap), world.json, state.xml.gz

Each log's ``world.json`` names its map directory (relative), the SUMO options and seed, the ego route and
type, and ``state.xml.gz`` (the SUMO state just before the ego was inserted): world-sim loads that state and
re-inserts the ego to restart the log's world exactly. Splits are by map: a test map is never in training.
Deterministic by seed: every map is recorded in a process of its own (``python -m vtt_ros.logs.map_job``,
libsumo runs one world per process), ``--workers`` of them at a time or as Ray tasks (:mod:`vtt_ros.fanout`);
a map whose process crashes is retried once, then reported (``failed_maps`` in the manifest) while the other
maps are kept. ``map_jobs/<map>.json`` records a finished map's entries and its generator: a re-run of the same
command skips the maps that finished (resume) with the same generator (:mod:`vtt_ros.logs.provenance`) and
records the others again; ``map_jobs/<map>.log`` is the map process's output.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from vtt_ros.fanout import Outcome, make_pool, run_tasks
from vtt_ros.logs.provenance import describe_generator, generator_version
from vtt_ros.logs.writer import write_log
from vtt_ros.sim.net import NetSpec, sample_net_spec, spec_dict
from vtt_ros.sim.routes import EgoPlan
from vtt_ros.sim.scenario import (
    RecordedEpisode,
    RecordingOptions,
    demand_record,
    is_varied,
    map_options,
    prepare_generated_world,
    prepare_net_world,
    prepare_sumocfg_world,
    record_episodes,
)
from vtt_ros.sim.world import EGO_ID, WorldSpec

MANIFEST = "manifest.json"
SPLITS = ("train", "val", "test")
JOBS_DIR = "map_jobs"  # per map: <map>.json (its entries once finished: resume), <map>.log (its process output)
MAP_RUNNER = "vtt_ros.logs.map_job"


@dataclass
class MapJob:
    """One world to record: where, what map, how long, with which seed."""

    map_id: str
    out_dir: str
    seed: int
    total_s: float
    split: str
    net_spec: NetSpec | None = None
    net_file: str | None = None
    sumocfg: str | None = None
    options: RecordingOptions = field(default_factory=RecordingOptions)
    fixed_plans: list[EgoPlan] | None = None
    log_names: list[str] | None = None  # names for fixed plans (samples)

    @property
    def name(self) -> str:
        """The job's name in the fan-out (:mod:`vtt_ros.fanout`)."""
        return self.map_id


def assign_splits(map_count: int, rng: np.random.Generator, test_fraction: float = 0.15,
                  val_fraction: float = 0.1) -> list[str]:
    """Split label per map (by map, never by log): at least one test map from 2 maps, one val map from 3."""
    n_test = max(1, round(map_count * test_fraction)) if map_count >= 2 else 0
    n_val = max(1, round(map_count * val_fraction)) if map_count >= 3 else 0
    labels = ["test"] * n_test + ["val"] * n_val + ["train"] * (map_count - n_test - n_val)
    order = rng.permutation(map_count)
    return [labels[int(np.where(order == i)[0][0])] for i in range(map_count)]


def plan_jobs(out_dir: Path, maps: int, minutes: float, seed: int, options: RecordingOptions,
              net_file: Path | None = None, sumocfg: Path | None = None,
              demand: str | float | None = None, held_out: bool = False) -> list[MapJob]:
    """Deterministic per-map jobs (seeds spawned from ``seed``); ``demand`` see :func:`map_options`.

    ``held_out``: every map goes to the test split, a set only for evaluating models trained on other maps (the
    maps, traffic and logs are the same as without it: the split labels are drawn from a stream of their own)."""
    rng = np.random.default_rng(seed)
    splits = ["test"] * maps if held_out else assign_splits(maps, rng)
    seeds = np.random.SeedSequence(seed).generate_state(maps)
    jobs = []
    for i in range(maps):
        map_seed = int(seeds[i] % (2**31 - 1))
        net_spec = None if (net_file or sumocfg) else sample_net_spec(np.random.default_rng(map_seed))
        job_options = map_options(options, map_seed, demand, generated_net=net_spec is not None)
        if net_spec is not None and job_options.pedestrian_period_s:
            net_spec.sidewalks_and_crossings = True  # walking persons need sidewalks and crosswalks
        jobs.append(MapJob(f"map_{i:03d}", str(out_dir), map_seed, minutes * 60.0, splits[i], net_spec,
                           str(net_file) if net_file else None, str(sumocfg) if sumocfg else None, job_options))
    return jobs


def run_map_job(job: MapJob, on_progress: Callable[[float], None] | None = None) -> list[dict]:
    """Prepare one world, record its logs, return their manifest entries."""
    out_dir = Path(job.out_dir)
    world_dir = out_dir / "maps" / job.map_id
    demand_s = job.options.warmup_s + 3.0 * job.total_s + 600.0
    if job.sumocfg:
        spec = prepare_sumocfg_world(world_dir, Path(job.sumocfg), job.seed)
    elif job.net_file:
        spec = prepare_net_world(world_dir, Path(job.net_file), job.seed, demand_s, job.options)
    else:
        spec = prepare_generated_world(world_dir, job.net_spec, job.seed, demand_s, job.options)
    state_dir = world_dir / "states.tmp"
    entries = []
    episodes = record_episodes(world_dir, spec, job.total_s, job.seed, job.options, state_dir, on_progress,
                               job.fixed_plans)
    for number, episode in enumerate(episodes):
        name = job.log_names[number] if job.log_names else f"{job.map_id}_log_{number:04d}"
        entries.append(_write_episode(out_dir / "logs" / name, out_dir, world_dir, spec, job, episode))
    shutil.rmtree(state_dir, ignore_errors=True)
    return entries


def _write_episode(bag_dir: Path, out_dir: Path, world_dir: Path, spec: WorldSpec, job: MapJob,
                   episode: RecordedEpisode) -> dict:
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    if episode.ego_type is not None:  # the expert's own driving style re-creates this episode
        spec = replace(spec, ego_type=episode.ego_type)
    world_info = {
        "map_id": job.map_id, "map_dir": _relative(world_dir, bag_dir), "world": spec.to_dict(),
        "seed": job.seed, "state_file": "state.xml.gz", "ego_id": EGO_ID, "ego_plan": asdict(episode.plan),
        "ego_depart_time_s": episode.start_time_s, "end_reason": episode.end_reason,
        "max_deviation_from_sumo_m": round(episode.max_deviation_m, 3),
    }
    custom = {"map_id": job.map_id, "split": job.split, "seed": str(job.seed),
              "scenario_types": ",".join(episode.labels), "target": episode.plan.target,
              "generator": "vtt-data (SUMO + libsumo)"}
    if episode.ego_type is not None:
        custom["ego_speed_factor"] = f"{spec.ego_type.speed_factor:g}"
    write_log(bag_dir, episode.frames, custom, world_info)
    shutil.move(str(episode.state_file), bag_dir / "state.xml.gz")
    entry = {"log": _relative(bag_dir, out_dir), "map_id": job.map_id, "split": job.split,
            "duration_s": round(episode.frames.duration_s, 2), "scenario_types": episode.labels,
            "target": episode.plan.target, "end_reason": episode.end_reason,
            "max_deviation_from_sumo_m": round(episode.max_deviation_m, 3),
            "motion_peaks": {k: round(v, 3) for k, v in episode.motion_peaks.items()}}
    if episode.ego_type is not None:
        entry["ego_type"] = asdict(spec.ego_type)
    return entry


def _relative(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path, start)


def job_key(job: MapJob) -> str:
    """A hash of everything the job records with (a finished map is reused only when it matches)."""
    return hashlib.sha256(json.dumps(asdict(job), sort_keys=True, default=str).encode()).hexdigest()[:16]


def _done_file(job: MapJob) -> Path:
    return Path(job.out_dir) / JOBS_DIR / f"{job.map_id}.json"


def _saved_outcome(job: MapJob) -> dict | None:
    try:
        return json.loads(_done_file(job).read_text())
    except (OSError, ValueError):
        return None


def finished_entries(job: MapJob) -> list[dict] | None:
    """The manifest entries an earlier run saved for this map with the same job and this generator
    (:func:`generator_version`), when all its logs are there."""
    saved = _saved_outcome(job)
    if saved is None or saved.get("key") != job_key(job) or saved.get("generator") != generator_version():
        return None
    out_dir = Path(job.out_dir)
    if not all((out_dir / e["log"] / "metadata.yaml").is_file() for e in saved["entries"]):
        return None
    return saved["entries"]


def _save_outcome(outcome: Outcome) -> None:
    """As each map finishes: its entries (resume); a failed map's partial logs are removed (not in the manifest)."""
    job: MapJob = outcome.task
    path = _done_file(job)
    if outcome.ok:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps({"key": job_key(job), "generator": generator_version(),
                                   "entries": outcome.result}, indent=2))
        tmp.replace(path)
        return
    path.unlink(missing_ok=True)
    for bag in (Path(job.out_dir) / "logs").glob(f"{job.map_id}_log_*"):
        shutil.rmtree(bag, ignore_errors=True)


def run_jobs(jobs: list[MapJob], workers: int = 1, ray_address: str | None = None,
             progress: bool = True) -> tuple[list[dict], list[dict]]:
    """Run the map jobs, each in a process of its own (``workers`` at a time, or as Ray tasks on the cluster at
    ``ray_address``); maps an earlier run finished are reused. Returns (entries in job order, failed maps:
    map_id, reason, attempts, input_error, job_log). A crashed map is retried once before it is reported; one
    that failed on its input (a SimError: e.g. an ego route that cannot be driven) is not."""
    if not jobs:
        return [], []
    work_dir = Path(jobs[0].out_dir) / JOBS_DIR
    work_dir.mkdir(parents=True, exist_ok=True)
    results = {job.map_id: e for job in jobs if (e := finished_entries(job)) is not None}
    to_run = [job for job in jobs if job.map_id not in results]
    warn_other_generator(to_run, generator_version())
    failed = []
    if to_run:
        pool = make_pool(MAP_RUNNER, work_dir, workers, ray_address)
        for outcome in run_tasks(to_run, pool, _save_outcome, desc="maps", prog="vtt-data", unit="map",
                                 progress=progress):
            if outcome.ok:
                results[outcome.task.map_id] = outcome.result
            else:
                log = pool.log_file(outcome.task)
                failed.append({"map_id": outcome.task.map_id, "reason": outcome.reason,
                               "attempts": outcome.attempts, "input_error": outcome.input_error,
                               "job_log": _relative(log, work_dir.parent) if log is not None else None})
    return [entry for job in jobs for entry in results.get(job.map_id, [])], failed


def warn_other_generator(jobs: list[MapJob], generator: dict[str, str]) -> list[str]:
    """Say on stderr which of ``jobs`` an earlier run finished with the same settings but another generator
    (they are recorded again, so that one set never mixes generators); returns their map ids."""
    other = [(job.map_id, saved.get("generator")) for job in jobs
             if (saved := _saved_outcome(job)) is not None and saved.get("key") == job_key(job)
             and saved.get("generator") != generator]
    if other:
        print(f"vtt-data: {len(other)} finished map(s) were made by another generator "
              f"({describe_generator(other[0][1])}; this one: {describe_generator(generator)}): recording them again",
              file=sys.stderr)
    return [map_id for map_id, _ in other]


def write_manifest(out_dir: Path, jobs: list[MapJob], entries: list[dict], seed: int,
                   failed: list[dict] | None = None) -> Path:
    """manifest.json: maps (split, spec), logs (map id, split, duration, scenario types), type counts and the
    generator (:func:`generator_version`); ``failed_maps`` (map id, reason, attempts, the map process's log)
    only when a map failed."""
    counts: dict[str, int] = {}
    for entry in entries:
        for label in entry["scenario_types"]:
            counts[label] = counts.get(label, 0) + 1
    manifest = {
        "seed": seed,
        "generator": generator_version(),
        "maps": {job.map_id: {"split": job.split, "dir": f"maps/{job.map_id}",
                              "net_spec": spec_dict(job.net_spec) if job.net_spec else None,
                              "net_file": job.net_file, "sumocfg": job.sumocfg,
                              **({"demand": demand_record(job.options)} if is_varied(job.options) else {})}
                 for job in jobs},
        "logs": sorted(entries, key=lambda e: e["log"]),
        "scenario_counts": dict(sorted(counts.items())),
        "total_duration_s": round(sum(e["duration_s"] for e in entries), 2),
    }
    if failed:
        manifest["failed_maps"] = failed
    path = Path(out_dir) / MANIFEST
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True))
    return path
