"""vtt-dataset build: expert logs (manifest) -> the training sample cache, in worker processes.

Reads each bag with rosbags through msg_adapters (vtt_ros.logs.reader.read_log) and runs the ROS-free
vtt_ros.train.samples.build_samples - the same preprocessing bev_node runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import sys
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vtt_ros.cli_format import HelpFormatter

if TYPE_CHECKING:
    from vtt_ros.train.cache import CacheEntry

# The heavy imports (numpy, rosbags, the rasterizer) are inside the functions: vtt-dataset --help stays fast.


@dataclasses.dataclass
class CacheSettings:
    """Everything that changes the samples (part of the data hash)."""

    bev: dict[str, Any]
    spec: dict[str, Any]
    augment_probability: float = 0.3
    augment_seed: int = 0
    augment_splits: tuple[str, ...] = ("train",)  # validation and test stay unperturbed
    state_names: tuple[str, ...] | None = None  # dynamic states stored (a model's); None: LEGACY_STATE_NAMES
    slow_probability: float = 0.0  # a slowed copy per training sample (speed perturbation, vtt_ros.train.augment)


def _job(args: tuple[Path, dict, CacheSettings, Path]) -> CacheEntry:
    import numpy as np

    from vtt_ros.bev import LEGACY_STATE_NAMES, BevConfig
    from vtt_ros.logs.reader import read_log
    from vtt_ros.train.augment import Augmentation
    from vtt_ros.train.cache import CacheEntry, save_samples
    from vtt_ros.train.samples import SampleSpec, build_samples

    log_dir, entry, settings, out_dir = args
    log = read_log(log_dir)
    cfg = BevConfig.from_dict(settings.bev)
    spec = SampleSpec(**settings.spec)
    aug = None
    if entry["split"] in settings.augment_splits and (settings.augment_probability > 0 or
                                                      settings.slow_probability > 0):
        seed = (settings.augment_seed, zlib.crc32(entry["log"].encode()))  # str hash() is salted per process
        aug = Augmentation(probability=settings.augment_probability, slow_probability=settings.slow_probability,
                           rng=np.random.default_rng(seed))
    names = tuple(settings.state_names or LEGACY_STATE_NAMES)
    samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, cfg, spec, aug, names)
    name = entry["log"].replace("/", "__") + ".npz"
    save_samples(out_dir / name, samples)
    return CacheEntry(entry["log"], entry["map_id"], entry["split"], len(samples["stamp_ns"]), name,
                      list(entry.get("scenario_types", [])))


def build_cache(manifest_path: Path, out_dir: Path, settings: CacheSettings, workers: int = 2,
                progress: bool = True) -> dict[str, Any]:
    """Build (or reuse) the cache; returns the index. Deterministic for a given manifest and settings."""
    from tqdm import tqdm

    from vtt_ros.train.cache import data_hash, read_index, write_index

    manifest_text = Path(manifest_path).read_text()
    settings_dict = dataclasses.asdict(settings)
    hash_ = data_hash(manifest_text, settings_dict)
    out_dir.mkdir(parents=True, exist_ok=True)
    existing = read_index(out_dir)
    if existing is not None and existing.get("data_hash") == hash_:
        return existing
    entries = json.loads(manifest_text)["logs"]
    root = Path(manifest_path).parent
    jobs = [(root / e["log"], e, settings, out_dir) for e in entries]
    bar = {"total": len(jobs), "desc": "caching samples", "unit": "log", "disable": not progress}
    if workers <= 1:
        results = [_job(job) for job in tqdm(jobs, **bar)]
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            results = list(tqdm(pool.imap(_job, jobs), **bar))
    write_index(out_dir, hash_, settings_dict, results)
    return read_index(out_dir)


def default_settings(preset_name: str = "fast", augment_probability: float = 0.3,
                     state_names: tuple[str, ...] | None = None, slow_probability: float = 0.0) -> CacheSettings:
    """Settings of a cache for the BEV preset ``preset_name`` and the states ``state_names`` (None: legacy);
    ``slow_probability``: slowed copies (speed perturbation) per training sample."""
    from vtt_ros.bev import LEGACY_STATE_NAMES, bev_preset
    from vtt_ros.train.samples import SampleSpec

    names = None if state_names is None or tuple(state_names) == LEGACY_STATE_NAMES else list(state_names)
    return CacheSettings(bev=bev_preset(preset_name).to_dict(), spec=dataclasses.asdict(SampleSpec()),
                         augment_probability=augment_probability, state_names=names,
                         slow_probability=slow_probability)


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-dataset (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="vtt-dataset", description=__doc__, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build the sample cache from a manifest", formatter_class=HelpFormatter,
                           description="Build (or reuse, when the data hash matches) the sample cache of a "
                                       "manifest's logs.")
    build.add_argument("--manifest", required=True, help="manifest.json written by vtt-data generate")
    build.add_argument("--out", required=True, help="cache directory")
    build.add_argument("--bev", default="fast", choices=["fast", "paper", "fast_limits", "paper_limits"],
                       help="BEV preset (*_limits: with the speed-limit channel)")
    build.add_argument("--states", default="legacy", choices=["legacy", "all"],
                       help="dynamic states stored: 'legacy' (the shipped model's 7) or 'all' (+ speed_limit_mps)")
    build.add_argument("--augment", type=float, default=0.3,
                       help="probability of a perturbed copy per training sample")
    build.add_argument("--slow", type=float, default=0.0,
                       help="probability of a slowed copy per training sample (the ego slower than the expert, "
                            "the target speeding up again along the expert's path)")
    build.add_argument("--workers", type=int, default=2, help="worker processes")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from vtt_ros.logs.reader import LogError

    if not Path(args.manifest).is_file():
        print(f"vtt-dataset: error: no manifest at {args.manifest}", file=sys.stderr)
        return 2
    try:
        from vtt_ros.bev import STATE_NAMES

        states = STATE_NAMES if args.states == "all" else None
        settings = default_settings(args.bev, args.augment, states, args.slow)
        index = build_cache(Path(args.manifest), Path(args.out), settings, args.workers)
    except (LogError, ValueError, KeyError) as err:
        print(f"vtt-dataset: error: {err}", file=sys.stderr)
        return 1
    counts: dict[str, int] = {}
    for entry in index["logs"]:
        counts[entry["split"]] = counts.get(entry["split"], 0) + entry["samples"]
    print(f"cache {args.out}: hash {index['data_hash']}, samples per split {counts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
