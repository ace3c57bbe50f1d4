"""On-disk sample cache (ROS-free): one compressed .npz per log plus ``index.json`` with the data hash.

Built once by ``vtt-dataset build`` (or automatically by ``vtt-train``), reused while the hash matches
(the manifest, the BEV geometry, the sample spec, the augmentation settings and :data:`CACHE_VERSION`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros.train.chained import ChainedArray
from vtt_ros.train.samples import SAMPLE_KEYS

CACHE_VERSION = 1
INDEX_FILE = "index.json"


# settings added after caches were built, at the value every earlier cache had: left out of the hash there
_LATER_SETTINGS = {"state_names": None, "slow_probability": 0.0}


def _hashed_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` without the later keys at their old value (``state_names`` None: the legacy 7 states;
    ``slow_probability`` 0: no slowed copies), so that the caches built before them stay valid (the BEV dict does
    the same for its channel options: ``BevConfig.to_dict``)."""
    return {k: v for k, v in settings.items() if not (k in _LATER_SETTINGS and v == _LATER_SETTINGS[k])}


def _manifest_content(manifest_text: str) -> str:
    """The manifest without its ``generator`` record: the data hash says what the data is, the record who made
    it (a generator edit that leaves the logs as they were keeps the hash and the caches). The rest is written
    as ``write_manifest`` writes it, so a manifest from before the record hashes as it always did."""
    try:
        manifest = json.loads(manifest_text)
    except ValueError:
        return manifest_text
    if not isinstance(manifest, dict) or "generator" not in manifest:
        return manifest_text
    manifest.pop("generator")
    return json.dumps(manifest, indent=2, sort_keys=True)


def data_hash(manifest_text: str, settings: dict[str, Any]) -> str:
    """sha256 over the manifest (less its generator record) and the preprocessing settings (first 16 hex
    digits)."""
    blob = json.dumps({"manifest": _manifest_content(manifest_text), "settings": _hashed_settings(settings),
                       "version": CACHE_VERSION}, sort_keys=True)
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


SPLITS_DIR = "splits"  # uncompressed, memory-mappable copies of each split, rebuilt when the data hash changes


def _index_fingerprint(cache_dir: Path) -> str:
    """sha256 of ``index.json``: a store is stale once the index changed (a rebuild, a DAgger aggregation)."""
    return hashlib.sha256((Path(cache_dir) / INDEX_FILE).read_bytes()).hexdigest()


def _split_entries(index: dict[str, Any], split: str) -> list[dict[str, Any]]:
    """The index entries of ``split`` that hold samples."""
    return [e for e in index["logs"] if e["split"] == split and e["samples"] > 0]


def _write_split_store(cache_dir: Path, entries: list[dict[str, Any]], store: Path, meta: dict[str, Any]) -> None:
    """Stream the logs of ``entries`` into one ``.npy`` per key under ``store`` (one log in memory at a time),
    with ``meta`` (what the store is valid for) in ``meta.json``.

    Written into a private directory and renamed into place (:func:`_mapped_store` holds a lock around it; the
    rename also keeps a reader without the lock, e.g. an older version of this code, off a half-written store)."""
    files = [Path(cache_dir) / e["file"] for e in entries]
    total = sum(e["samples"] for e in entries)
    first = load_samples(files[0])
    tmp = store.parent / f".{store.name}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    arrays = {key: np.lib.format.open_memmap(tmp / f"{key}.npy", mode="w+", dtype=value.dtype,
                                             shape=(total, *value.shape[1:]))
              for key, value in first.items()}
    start = 0
    for path in files:
        part = first if path == files[0] else load_samples(path)
        n = len(part["bev"])
        for key, array in arrays.items():
            array[start:start + n] = part[key]
        start += n
    if start != total:
        shutil.rmtree(tmp)
        raise ValueError(f"the cache in {cache_dir} holds {start} samples in {store.name}, its index says {total}: "
                         "rebuild it (delete the directory)")
    for array in arrays.values():
        array.flush()
    (tmp / "meta.json").write_text(json.dumps({**meta, "samples": start}))
    try:
        tmp.replace(store)
    except OSError:  # another run put its store in place first: same data, keep that one
        shutil.rmtree(tmp, ignore_errors=True)


def _mapped_store(cache_dir: Path, split: str, entries: list[dict[str, Any]],
                  meta: dict[str, Any]) -> dict[str, np.ndarray]:
    """The store ``splits/<split>`` of ``entries``, (re)written when its ``meta.json`` does not match ``meta``.

    Checked, written and mapped under an exclusive lock on ``splits/.<split>.lock``: runs side by side otherwise
    race, and one that found the store stale could delete the store another had just written and was about to
    map (the likely cause of a ``KeyError: 'bev'`` of two equal-budget runs started together in CI). A store
    already mapped by a running process survives its replacement (its files stay open)."""
    store = Path(cache_dir) / SPLITS_DIR / split
    with _exclusive(store.parent / f".{split}.lock"):
        written = store / "meta.json"
        have = json.loads(written.read_text()) if written.is_file() else {}
        if {k: v for k, v in have.items() if k != "samples"} != meta:
            shutil.rmtree(store, ignore_errors=True)
            _write_split_store(Path(cache_dir), entries, store, meta)
        return {key: np.load(store / f"{key}.npy", mmap_mode="r") for key in SAMPLE_KEYS
                if (store / f"{key}.npy").is_file()}


@contextlib.contextmanager
def _exclusive(lock_path: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``lock_path`` (created); without one where it cannot be created (a
    read-only cache whose store is already written still loads)."""
    try:
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        lock = open(lock_path, "a")  # noqa: SIM115 (held open for the lock's lifetime below)
    except OSError:
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        yield


def _shared_base(index: dict[str, Any], split: str) -> tuple[Path, int] | None:
    """(expert cache, n) when the first ``n`` entries of a DAgger aggregate's ``split`` are exactly the expert
    cache's ``split`` (same logs, sample counts and files, the expert cache not rebuilt since): that part is
    served from the expert cache's own store instead of a second copy. None otherwise."""
    dagger = index.get("settings", {}).get("dagger") or {}
    base_dir = dagger.get("expert_cache")
    base = read_index(Path(base_dir)) if base_dir else None
    if base is None or base.get("data_hash") != dagger.get("expert_hash"):
        return None
    theirs = _split_entries(base, split)
    mine = _split_entries(index, split)[:len(theirs)]
    same = [(e["log"], e["samples"], str(Path(base_dir) / e["file"])) for e in theirs] == \
        [(e["log"], e["samples"], str(Path(e["file"]))) for e in mine]
    return (Path(base_dir), len(theirs)) if theirs and same else None


def load_split(cache_dir: Path, split: str) -> dict[str, Any]:
    """Every log of ``split`` (``train`` / ``val`` / ``test``) as one dict of read-only memory-mapped arrays.

    The first call writes an uncompressed copy of the split (``splits/<split>/<key>.npy``); later calls, and
    runs side by side, map it: the arrays live in the shared page cache, not in each process (the 10 h set's
    train split is about 15 GB). A DAgger aggregate maps the expert cache's store for the expert part and
    stores only its relabelled samples; each key is then a :class:`ChainedArray` of the two."""
    index = read_index(cache_dir)
    if index is None:
        raise FileNotFoundError(f"no sample cache in {cache_dir} (build it with `vtt-dataset build`)")
    entries = _split_entries(index, split)
    if not entries:
        raise ValueError(f"the cache in {cache_dir} has no '{split}' samples")
    fingerprint = _index_fingerprint(cache_dir)
    shared = _shared_base(index, split)
    if shared is None:
        return _mapped_store(Path(cache_dir), split, entries, {"index_sha256": fingerprint})
    base_dir, n_base = shared
    base = load_split(base_dir, split)
    if n_base == len(entries):
        return base
    if any(_sample_keys(Path(cache_dir) / e["file"]) != set(base) for e in entries[n_base:]):
        # e.g. relabelled logs without ``perturbed``: one copy of everything, as before
        return _mapped_store(Path(cache_dir), split, entries, {"index_sha256": fingerprint})
    own = _mapped_store(Path(cache_dir), split, entries[n_base:],
                        {"index_sha256": fingerprint, "after_base_entries": n_base})
    return {key: ChainedArray([base[key], own[key]]) for key in base}


def _sample_keys(path: Path) -> set[str]:
    """The sample keys a log's ``.npz`` holds (its member list; nothing decompressed)."""
    with np.load(path) as data:
        return set(data.files) & set(SAMPLE_KEYS)
