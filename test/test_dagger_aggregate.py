"""DAgger aggregation (vtt_ros.dagger.aggregate): splits stay by map, no held-out map reaches training."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vtt_ros.dagger.aggregate import (
    LeakError,
    aggregated_manifest,
    build_aggregate_cache,
    check_no_leak,
    dagger_entry,
    map_splits,
    rollout_candidates,
)
from vtt_ros.train.cache import CacheEntry, load_split, read_index, save_samples, write_index
from vtt_ros.train.samples import SAMPLE_KEYS

SPLIT_OF = {"map_a": "train", "map_b": "train", "map_v": "val", "map_t": "test"}


def manifest(mislabelled: bool = False) -> dict:
    logs = [{"log": f"logs/{m}_log_{i:04d}", "map_id": m, "split": s, "duration_s": 60.0,
             "scenario_types": ["cruise"], "target": "straight"} for m, s in SPLIT_OF.items() for i in range(3)]
    if mislabelled:  # a log whose own label disagrees with its map: the map's split decides (never driven)
        logs.append({**logs[-1], "log": "logs/map_t_log_0099", "split": "train"})
    return {"seed": 7, "maps": {m: {"split": s, "dir": f"maps/{m}"} for m, s in SPLIT_OF.items()}, "logs": logs}


def samples(n: int, value: int) -> dict[str, np.ndarray]:
    return {"bev": np.full((n, 2, 4, 4), value, np.uint8), "states": np.zeros((n, 7), np.float32),
            "future": np.zeros((n, 12, 4), np.float32), "future_occ": np.zeros((n, 12, 4, 1), np.uint8),
            "stamp_ns": np.arange(n, dtype=np.int64), "pose": np.zeros((n, 3)), "perturbed": np.zeros(n, bool)}


@pytest.fixture
def expert_cache(tmp_path: Path) -> Path:
    cache = tmp_path / "cache"
    entries = []
    for m, split in SPLIT_OF.items():
        name = f"logs__{m}.npz"
        save_samples(cache / name, samples(5, {"train": 1, "val": 2, "test": 3}[split]))
        entries.append(CacheEntry(f"logs/{m}_log_0000", m, split, 5, name, ["cruise"]))
    write_index(cache, "expertcache0001", {"bev": {}}, entries)
    return cache


def relabelled_log(tmp_path: Path) -> tuple[dict, dict, Path]:
    """(manifest, the manifest entry of one relabelled log on a training map, its 4 samples of value 9)."""
    npz = tmp_path / "dagger" / "map_b.npz"
    save_samples(npz, samples(4, 9))
    entry = {"log": "round_1/logs/map_b_log_0001", "map_id": "map_b", "split": "train", "source": "dagger",
             "round": 1, "scenario_types": ["cruise"]}
    return manifest(), entry, npz


def test_rounds_drive_only_logs_of_training_maps():
    chosen = rollout_candidates(manifest(mislabelled=True), None, seed=0)
    assert chosen and {e["map_id"] for e in chosen} == {"map_a", "map_b"}
    assert len(chosen) == 6
    few = rollout_candidates(manifest(), 2, seed=1)
    assert len(few) == 2 and all(SPLIT_OF[e["map_id"]] == "train" for e in few)
    assert few == rollout_candidates(manifest(), 2, seed=1)  # seeded


def test_a_relabelled_log_inherits_its_maps_split_and_held_out_maps_are_refused(tmp_path):
    m = manifest()
    splits = map_splits(m)
    source = next(e for e in m["logs"] if e["map_id"] == "map_a")
    entry = dagger_entry(source, tmp_path / "round_1" / "logs" / "x", tmp_path, 1, splits,
                         {"labels": 3, "rollout_s": 12.5})
    assert entry["split"] == "train" and entry["source"] == "dagger" and entry["round"] == 1
    assert entry["duration_s"] == 12.5 and entry["labels"] == 3  # the drive's duration, not the expert log's
    assert entry["source_log"] == source["log"] and entry["log"] == "round_1/logs/x"
    for held_out in ("map_v", "map_t"):
        bad = next(e for e in m["logs"] if e["map_id"] == held_out)
        with pytest.raises(LeakError):
            dagger_entry({**bad, "split": "train"}, tmp_path / "y", tmp_path, 1, splits, {})


def test_the_aggregated_manifest_keeps_every_split_and_rejects_a_leaked_entry(tmp_path):
    m = manifest()
    expert_dir, out = tmp_path / "expert", tmp_path / "dagger"
    good = {"log": "round_1/logs/map_a_log_0000", "map_id": "map_a", "split": "train", "source": "dagger",
            "round": 1}
    agg = aggregated_manifest(m, expert_dir, [good], out)
    assert agg["logs"][-1] == good and len(agg["logs"]) == len(m["logs"]) + 1
    assert map_splits(agg) == SPLIT_OF
    assert all((out / e["log"]).resolve() == (expert_dir / o["log"]).resolve()
               for e, o in zip(agg["logs"], m["logs"], strict=False))  # expert logs re-rooted, not moved
    for leaked in ({**good, "map_id": "map_t"}, {**good, "map_id": "map_v", "split": "val"}):
        with pytest.raises(LeakError):
            aggregated_manifest(m, expert_dir, [leaked], out)


def test_the_aggregated_cache_adds_relabelled_samples_to_train_only(tmp_path, expert_cache):
    m, entry, npz = relabelled_log(tmp_path)
    index, hash_ = build_aggregate_cache(expert_cache, [(entry, npz, 4)], tmp_path / "agg", m)
    assert hash_ != read_index(expert_cache)["data_hash"]
    train = load_split(tmp_path / "agg", "train")
    assert sorted(np.unique(train["bev"]).tolist()) == [1, 9]  # expert train samples + relabelled ones
    assert len(train["bev"]) == 5 + 5 + 4
    for split, value in (("val", 2), ("test", 3)):  # held-out splits unchanged, nothing relabelled in them
        held = load_split(tmp_path / "agg", split)
        assert np.unique(held["bev"]).tolist() == [value] and len(held["bev"]) == 5
    assert set(SAMPLE_KEYS) <= set(train)
    # a relabelled entry on a test map would be caught by the same check at build time
    with pytest.raises(LeakError):
        build_aggregate_cache(expert_cache, [({**entry, "map_id": "map_t"}, npz, 4)], tmp_path / "agg2", m)


def test_check_no_leak_catches_a_training_cache_entry_on_a_held_out_map():
    m = manifest()
    check_no_leak(m, {"logs": [{"log": "a", "map_id": "map_a", "split": "train"}]})
    with pytest.raises(LeakError):
        check_no_leak(m, {"logs": [{"log": "t", "map_id": "map_t", "split": "train"}]})
    with pytest.raises(LeakError):  # a manifest entry that contradicts its map's split
        check_no_leak({**m, "logs": [{"log": "x", "map_id": "map_v", "split": "train"}]})
    json.dumps(m)  # plain JSON


def test_the_aggregate_maps_the_expert_store_and_stores_only_its_relabelled_samples(tmp_path, expert_cache):
    m, entry, npz = relabelled_log(tmp_path)
    build_aggregate_cache(expert_cache, [(entry, npz, 4)], tmp_path / "agg", m)
    train = load_split(tmp_path / "agg", "train")
    # the same rows in index order as one copy of everything would give
    assert np.asarray(train["bev"])[:, 0, 0, 0].tolist() == [1] * 10 + [9] * 4
    assert train["stamp_ns"][[13, 0, 10]].tolist() == [3, 0, 0]
    meta = json.loads((tmp_path / "agg" / "splits" / "train" / "meta.json").read_text())
    assert meta["samples"] == 4 and meta["after_base_entries"] == 2  # no second copy of the expert split
    assert json.loads((expert_cache / "splits" / "train" / "meta.json").read_text())["samples"] == 10
    load_split(tmp_path / "agg", "val")
    assert not (tmp_path / "agg" / "splits" / "val").exists()  # held-out splits: the expert store itself


def test_an_aggregate_of_a_rebuilt_expert_cache_gets_its_own_full_copy(tmp_path, expert_cache):
    m, entry, npz = relabelled_log(tmp_path)
    build_aggregate_cache(expert_cache, [(entry, npz, 4)], tmp_path / "agg", m)
    index = read_index(expert_cache)
    write_index(expert_cache, "rebuilt000000002", index["settings"],
                [CacheEntry(**e) for e in index["logs"]])  # the expert cache changed after the aggregation
    train = load_split(tmp_path / "agg", "train")
    assert isinstance(train["bev"], np.ndarray) and len(train["bev"]) == 14
    assert json.loads((tmp_path / "agg" / "splits" / "train" / "meta.json").read_text())["samples"] == 14
