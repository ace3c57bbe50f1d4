"""Aggregation, split by map: which logs a round may drive, the aggregated manifest, the aggregated sample cache.

The rule the issue asks for is enforced here, in one place: a DAgger log inherits the split of its *map* in the
expert manifest, only ``train`` maps are driven, and :func:`check_no_leak` refuses any aggregate in which a
relabelled log or a training sample comes from a map that the expert manifest holds out (``val`` / ``test``).

The aggregated cache is an ordinary sample cache (``index.json`` + one ``.npz`` per log, read by
:class:`vtt_ros.train.dataset.SampleDataset`): the expert cache's entries are referenced in place (absolute
paths, nothing copied) and the relabelled logs' samples are added as ``train`` entries.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros.train.cache import CacheEntry, data_hash, read_index, write_index

SOURCE_DAGGER = "dagger"
HELD_OUT = ("val", "test")


class LeakError(ValueError):
    """A held-out (val / test) map would reach training."""


def map_splits(manifest: dict[str, Any]) -> dict[str, str]:
    """map id -> split, from the manifest's ``maps`` (falling back to its log entries)."""
    splits = {map_id: info["split"] for map_id, info in manifest.get("maps", {}).items()}
    for entry in manifest["logs"]:
        splits.setdefault(entry["map_id"], entry["split"])
    return splits


def rollout_candidates(manifest: dict[str, Any], count: int | None, seed: int) -> list[dict[str, Any]]:
    """Expert logs on training maps that a round drives: a seeded random choice of ``count`` (all if None)."""
    splits = map_splits(manifest)
    logs = [e for e in manifest["logs"] if e.get("source", "expert") != SOURCE_DAGGER
            and e["split"] == "train" and splits.get(e["map_id"]) == "train"]
    logs.sort(key=lambda e: e["log"])
    order = np.random.default_rng(seed).permutation(len(logs))
    chosen = [logs[i] for i in order[:count if count is not None else len(logs)]]
    return sorted(chosen, key=lambda e: e["log"])


def dagger_entry(source: dict[str, Any], log_dir: Path, manifest_dir: Path, round_number: int,
                 splits: dict[str, str], stats: dict[str, Any]) -> dict[str, Any]:
    """The manifest entry of a relabelled log: the source's fields (scenario types are the expert log's: what
    the route asks for, not necessarily what the policy's drive did), its map's split, marked as DAgger data."""
    split = splits.get(source["map_id"])
    if split != "train":
        raise LeakError(f"{source['log']} is on map {source['map_id']} ({split}): only training maps are driven")
    return {**{k: v for k, v in source.items() if k not in ("end_reason", "max_deviation_from_sumo_m",
                                                             "motion_peaks")},
            "log": os.path.relpath(Path(log_dir).resolve(), Path(manifest_dir).resolve()), "split": split,
            "source": SOURCE_DAGGER, "round": round_number, "source_log": source["log"], **stats,
            "duration_s": stats.get("rollout_s", source.get("duration_s"))}  # the drive's, not the expert's


def aggregated_manifest(expert: dict[str, Any], expert_dir: Path, dagger: list[dict[str, Any]],
                        out_dir: Path) -> dict[str, Any]:
    """The expert manifest with every path re-rooted at ``out_dir`` plus the relabelled logs (checked)."""
    rel = os.path.relpath(Path(expert_dir).resolve(), Path(out_dir).resolve())
    maps = {k: {**v, "dir": os.path.join(rel, v["dir"])} if "dir" in v else dict(v)
            for k, v in expert.get("maps", {}).items()}
    logs = [{**e, "log": os.path.join(rel, e["log"]), "source": e.get("source", "expert")} for e in expert["logs"]]
    manifest = {**expert, "maps": maps, "logs": logs + list(dagger),
                "dagger": {"expert_manifest": os.path.join(rel, "manifest.json"), "logs": len(dagger)}}
    check_no_leak(manifest)
    return manifest


def check_no_leak(manifest: dict[str, Any], cache_index: dict[str, Any] | None = None) -> None:
    """Raise LeakError when a relabelled log or a training-cache entry comes from a held-out map."""
    splits = map_splits(manifest)
    for entry in manifest["logs"]:
        if entry.get("source") == SOURCE_DAGGER and (entry["split"] != "train" or splits.get(entry["map_id"])
                                                     != "train"):
            raise LeakError(f"relabelled log {entry['log']} is on held-out map {entry['map_id']}")
        if splits.get(entry["map_id"], entry["split"]) != entry["split"]:
            raise LeakError(f"{entry['log']} is labelled {entry['split']} but its map {entry['map_id']} is "
                            f"{splits[entry['map_id']]}")
    for entry in (cache_index or {}).get("logs", []):
        if entry["split"] == "train" and splits.get(entry["map_id"]) in HELD_OUT:
            raise LeakError(f"cache entry {entry['log']} trains on held-out map {entry['map_id']}")


def build_aggregate_cache(expert_cache: Path, dagger: list[tuple[dict[str, Any], Path, int]], out_dir: Path,
                          manifest: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """Write ``out_dir/index.json``: the expert cache's entries (by absolute path) + one train entry per
    relabelled log (``(manifest entry, samples .npz, sample count)``). Returns (index, data hash)."""
    base = read_index(expert_cache)
    if base is None:
        raise FileNotFoundError(f"no sample cache in {expert_cache} (build it with `vtt-dataset build`)")
    root = Path(expert_cache).resolve()
    entries = [CacheEntry(e["log"], e["map_id"], e["split"], e["samples"], str(root / e["file"]),
                          list(e.get("scenario_types", []))) for e in base["logs"]]
    for entry, npz, count in dagger:
        entries.append(CacheEntry(entry["log"], entry["map_id"], entry["split"], int(count),
                                  str(Path(npz).resolve()), list(entry.get("scenario_types", []))))
    settings = {**base["settings"], "dagger": {"expert_cache": str(root), "expert_hash": base["data_hash"],
                                               "logs": sorted(e["log"] for e, _n, _c in dagger)}}
    hash_ = data_hash(json.dumps([{"log": e.log, "samples": e.samples} for e in entries], sort_keys=True),
                      settings)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    write_index(Path(out_dir), hash_, settings, entries)
    index = read_index(Path(out_dir))
    check_no_leak(manifest, index)
    return index, hash_
