"""On-disk sample cache (ROS-free): one compressed .npz per log plus ``index.json`` with the data hash.

Built once by ``vtt-dataset build`` (or automatically by ``vtt-train``), reused while the hash matches
(the manifest, the BEV geometry, the sample spec, the augmentation settings and :data:`CACHE_VERSION`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros.train.samples import SAMPLE_KEYS

CACHE_VERSION = 1
INDEX_FILE = "index.json"


def _hashed_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` without ``state_names`` when None (the legacy 7 states): added after caches were built, it is
    left out of the hash at the value every earlier cache had, so that those stay valid (the BEV dict does the
    same for its channel options: ``BevConfig.to_dict``)."""
    return {k: v for k, v in settings.items() if not (k == "state_names" and v is None)}


def data_hash(manifest_text: str, settings: dict[str, Any]) -> str:
    """sha256 over the manifest and the preprocessing settings (first 16 hex digits)."""
    blob = json.dumps({"manifest": manifest_text, "settings": _hashed_settings(settings), "version": CACHE_VERSION},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def save_samples(path: Path, samples: dict[str, np.ndarray]) -> None:
    """Write one log's samples (compressed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **samples)
    tmp.replace(path)


def load_samples(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {key: data[key] for key in SAMPLE_KEYS if key in data}


@dataclass
class CacheEntry:
    log: str
    map_id: str
    split: str
    samples: int
    file: str
    scenario_types: list[str]


def read_index(cache_dir: Path) -> dict[str, Any] | None:
    path = Path(cache_dir) / INDEX_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def write_index(cache_dir: Path, hash_: str, settings: dict[str, Any], entries: list[CacheEntry]) -> None:
    index = {"data_hash": hash_, "settings": settings, "logs": [asdict(e) for e in entries]}
    (Path(cache_dir) / INDEX_FILE).write_text(json.dumps(index, indent=2))


def cache_input_names(index: dict[str, Any]) -> tuple[list[str], list[str]]:
    """(channel names, state names) of a cache's samples, from its index (older caches: the legacy states)."""
    from vtt_ros.bev import LEGACY_STATE_NAMES, BevConfig

    settings = index.get("settings", {})
    channels = BevConfig.from_dict(settings["bev"]).channel_names if "bev" in settings else []
    return channels, list(settings.get("state_names") or LEGACY_STATE_NAMES)


def load_split(cache_dir: Path, split: str) -> dict[str, np.ndarray]:
    """Concatenate every log of ``split`` (``train`` / ``val`` / ``test``) into one dict of arrays."""
    index = read_index(cache_dir)
    if index is None:
        raise FileNotFoundError(f"no sample cache in {cache_dir} (build it with `vtt-dataset build`)")
    parts = [load_samples(Path(cache_dir) / e["file"]) for e in index["logs"] if e["split"] == split
             and e["samples"] > 0]
    if not parts:
        raise ValueError(f"the cache in {cache_dir} has no '{split}' samples")
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
