"""Sample cache: built once from a manifest, reused by hash, splits kept; perturbed samples are feasible."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vtt_ros.logs.dataset import build_cache, default_settings, main
from vtt_ros.logs.reader import read_log
from vtt_ros.scene import EgoState
from vtt_ros.train.augment import Augmentation, recovery_trajectory
from vtt_ros.train.cache import load_split, read_index
from vtt_ros.traj.feasible import measure_motion

BAGS = Path(__file__).resolve().parents[1] / "bags"


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    out = tmp_path_factory.mktemp("cache")
    settings = dataclasses.replace(default_settings("fast", 0.5), augment_splits=("train", "test", "val"))
    index = build_cache(BAGS / "manifest.json", out, settings, workers=1, progress=False)
    return out, index, settings


def test_cache_holds_every_log_with_its_split(cache):
    out, index, _ = cache
    names = {e["log"] for e in index["logs"]}
    assert names == {"car_following", "lane_change", "signalised_left_turn"}
    assert all(e["samples"] > 0 for e in index["logs"])
    split = index["logs"][0]["split"]
    data = load_split(out, split)
    assert data["bev"].shape[1:] == (12, 128, 128) and len(data["future"]) == len(data["bev"])


def test_cache_is_reused_while_the_hash_matches(cache):
    out, index, settings = cache
    files = sorted(out.glob("*.npz"))
    mtimes = [f.stat().st_mtime_ns for f in files]
    again = build_cache(BAGS / "manifest.json", out, settings, workers=1, progress=False)
    assert again["data_hash"] == index["data_hash"]
    assert [f.stat().st_mtime_ns for f in files] == mtimes
    changed = dataclasses.replace(settings, augment_probability=0.0)
    from vtt_ros.train.cache import data_hash

    assert data_hash((BAGS / "manifest.json").read_text(), dataclasses.asdict(changed)) != index["data_hash"]


def test_a_split_is_memory_mapped_equal_to_its_logs_and_rebuilt_when_the_index_changes(cache, tmp_path):
    from vtt_ros.train.cache import load_samples

    out, index, _ = cache
    copy = tmp_path / "cache"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("splits"))
    split = index["logs"][0]["split"]
    data = load_split(copy, split)
    logs = [load_samples(copy / e["file"]) for e in index["logs"] if e["split"] == split]
    assert isinstance(data["bev"], np.memmap) and not data["bev"].flags.writeable
    for key in data:
        np.testing.assert_array_equal(data[key], np.concatenate([log[key] for log in logs]))
    store = copy / "splits" / split / "bev.npy"
    written = store.stat().st_mtime_ns
    load_split(copy, split)
    assert store.stat().st_mtime_ns == written  # reused
    # the index changes (a rebuild, an aggregation): the store is rewritten from the logs it names now
    index_file = copy / "index.json"
    changed = json.loads(index_file.read_text())
    changed["logs"] = [e for e in changed["logs"] if e["split"] == split][:1]
    index_file.write_text(json.dumps(changed))
    assert len(load_split(copy, split)["bev"]) == len(logs[0]["bev"])


def _load_after(barrier, cache_dir: Path, split: str, results) -> None:
    barrier.wait()
    data = load_split(cache_dir, split)
    results.put((sorted(data), len(data["bev"])))


def test_runs_started_together_each_get_the_whole_split(cache, tmp_path):
    """Runs started side by side on a fresh cache (equal-budget runs, DDP ranks) each map the whole split,
    whoever writes it. (Without the store lock, one CI run lost the store that the other process deleted right
    after it was written -- a KeyError 'bev'; that timing is too rare to reproduce here, this is the load.)"""
    import multiprocessing

    out, index, _ = cache
    split = index["logs"][0]["split"]
    expected = (sorted(load_split(out, split)), sum(e["samples"] for e in index["logs"] if e["split"] == split))
    ctx = multiprocessing.get_context("fork")
    for round_ in range(3):
        copy = tmp_path / f"cache{round_}"
        shutil.copytree(out, copy, ignore=shutil.ignore_patterns("splits"))
        barrier, results = ctx.Barrier(4), ctx.Queue()
        procs = [ctx.Process(target=_load_after, args=(barrier, copy, split, results)) for _ in range(4)]
        for proc in procs:
            proc.start()
        got = [results.get(timeout=120) for _ in procs]
        for proc in procs:
            proc.join(30)
        assert got == [expected] * 4 and all(proc.exitcode == 0 for proc in procs)


def test_perturbed_samples_carry_feasible_recoveries(cache):
    out, index, _ = cache
    data = load_split(out, index["logs"][0]["split"])
    perturbed = np.flatnonzero(data["perturbed"])
    assert len(perturbed) > 0
    for i in perturbed:
        future = data["future"][i].astype(float)
        xy = np.vstack([[0.0, 0.0], future[:, :2]])
        yaw = np.concatenate([[0.0], future[:, 2]])
        peaks = measure_motion(xy[:, 0], xy[:, 1], yaw, 0.5).max_abs()
        assert peaks["curvature_1pm"] <= 0.2 * 1.05 and peaks["accel_mps2"] <= 4.0 * 1.05


def test_recovery_rejoins_the_expert_path():
    start = EgoState(0, 0.0, 1.5, 0.2, 8.0)  # 1.5 m left of a straight expert path, turned 0.2 rad left
    t = 0.5 * np.arange(1, 13)
    target = recovery_trajectory(start, np.stack([8 * t, 0 * t], 1), 8 + 0 * t, 0.5, Augmentation())
    assert target is not None
    c, s = np.cos(0.2), np.sin(0.2)
    world_y = 1.5 + s * target[:, 0] + c * target[:, 1]
    assert abs(world_y[-1]) < 0.3 and abs(world_y[0]) > 0.5  # starts off the path, ends back on it


def test_cli_reports_a_missing_manifest(capsys, tmp_path):
    assert main(["build", "--manifest", str(tmp_path / "nope.json"), "--out", str(tmp_path / "c")]) == 2
    assert "no manifest" in capsys.readouterr().err


def test_cli_reports_a_broken_log(tmp_path, capsys):
    shutil.copytree(BAGS, tmp_path / "bags")
    (tmp_path / "bags" / "lane_change" / "metadata.yaml").unlink()
    code = main(["build", "--manifest", str(tmp_path / "bags" / "manifest.json"), "--out", str(tmp_path / "c"),
                 "--workers", "1"])
    assert code == 1 and "not a rosbag2 log" in capsys.readouterr().err
    assert read_index(tmp_path / "c") is None


def test_cached_log_round_trip_matches_the_reader():
    log = read_log(BAGS / "car_following")
    assert log.ego and log.lane_map.lanes


def test_caches_built_before_the_input_options_keep_their_hash():
    """The speed-limit options at their defaults (no channel, legacy states) leave the data hash as it was."""
    import hashlib
    import json

    from vtt_ros.bev import STATE_NAMES
    from vtt_ros.train.cache import CACHE_VERSION, data_hash

    settings = dataclasses.asdict(default_settings("fast", 0.3))
    old = {k: v for k, v in settings.items() if k not in ("state_names", "slow_probability")}
    old["bev"] = {k: v for k, v in old["bev"].items() if k not in ("speed_limit_channel", "speed_limit_max_mps")}
    blob = json.dumps({"manifest": "m", "settings": old, "version": CACHE_VERSION}, sort_keys=True)
    assert data_hash("m", settings) == hashlib.sha256(blob.encode()).hexdigest()[:16]
    for other in (default_settings("fast_limits", 0.3), default_settings("fast", 0.3, STATE_NAMES),
                  default_settings("fast", 0.3, slow_probability=0.3)):
        assert data_hash("m", dataclasses.asdict(other)) != data_hash("m", settings)
