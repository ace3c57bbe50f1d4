"""``vtt-dagger`` end to end on a sample bag world: one tiny round (rollout, relabel, aggregate, fine-tune)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from vtt_ros.bev import bev_preset
from vtt_ros.dagger.aggregate import check_no_leak
from vtt_ros.dagger.cli import main
from vtt_ros.logs.reader import read_log
from vtt_ros.train.cache import CacheEntry, save_samples, write_index
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, load_model, read_checkpoint
from vtt_ros.train.samples import SampleSpec, build_samples

BAGS = Path(__file__).resolve().parents[1] / "bags"
# the three sample bags share one map; for this test car_following is on a training map and lane_change on a
# validation map, so the round must drive the first and never the second
LOGS = {"car_following": ("sample_grid", "train"), "lane_change": ("sample_val", "val")}


@pytest.fixture(scope="module")
def expert(tmp_path_factory):
    root = tmp_path_factory.mktemp("expert")
    entries, cache_entries = [], []
    cache = root / "cache"
    for name, (map_id, split) in LOGS.items():
        log = read_log(BAGS / name)
        entries.append({"log": os.path.relpath(BAGS / name, root), "map_id": map_id, "split": split,
                        "duration_s": log.duration_s, "scenario_types": log.scenario_types, "target": "straight"})
        samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, bev_preset("fast"),
                                SampleSpec())
        save_samples(cache / f"{name}.npz", samples)
        cache_entries.append(CacheEntry(entries[-1]["log"], map_id, split, len(samples["stamp_ns"]), f"{name}.npz",
                                        log.scenario_types))
    write_index(cache, "sampleexpert0001", {"bev": bev_preset("fast").to_dict()}, cache_entries)
    manifest = {"seed": 7, "maps": {m: {"split": s} for m, s in LOGS.values()}, "logs": entries}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


def test_one_round_drives_training_maps_relabels_and_fine_tunes(expert, tmp_path, single_torch_thread):
    out = tmp_path / "dagger"
    argv = ["--checkpoint", str(DEFAULT_CHECKPOINT), "--rounds", "1", "--out", str(out),
            "--manifest", str(expert / "manifest.json"), "--cache", str(expert / "cache"), "--logs", "5",
            "--max-seconds", "4", "--sensor-range-m", "50", "--max-steps", "1", "--train-limit", "16",
            "--val-limit", "8", "--val-batches", "1"]
    assert main(argv) == 0
    state = json.loads((out / "dagger.json").read_text())
    (record,) = state["rounds"]
    assert record["round"] == 1 and record["logs"] == 1 and record["steps"] == 1 and record["dagger_samples"] > 0

    # the relabelled log: expert-log format, marked, on the training map; the validation map was never driven
    assert sorted(p.name for p in (out / "round_1" / "logs").iterdir()) == ["car_following"]
    log = read_log(out / "round_1" / "logs" / "car_following")
    assert log.metadata["source"] == "dagger" and len(log.ego) == 41
    manifest = json.loads((out / "manifest.json").read_text())
    dagger = [e for e in manifest["logs"] if e.get("source") == "dagger"]
    assert [(e["map_id"], e["split"], e["round"]) for e in dagger] == [("sample_grid", "train", 1)]
    assert (out / dagger[0]["log"]).resolve() == (out / "round_1" / "logs" / "car_following").resolve()
    check_no_leak(manifest)
    index = json.loads((out / "round_1" / "cache" / "index.json").read_text())
    assert {(e["map_id"], e["split"]) for e in index["logs"]} == {("sample_grid", "train"), ("sample_val", "val")}

    # the fine-tuned policy: loadable, with provenance, and trained (weights moved from the input's)
    model, _cfg, _bev, meta = load_model(record["checkpoint"])
    assert meta["dagger"]["round"] == 1 and meta["dagger"]["parent"] == str(DEFAULT_CHECKPOINT)
    before = read_checkpoint(DEFAULT_CHECKPOINT)["state_dict"]
    after = model.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)

    # a second call resumes: nothing is redone
    stamp = Path(record["checkpoint"]).stat().st_mtime_ns
    assert main(argv) == 0
    assert Path(record["checkpoint"]).stat().st_mtime_ns == stamp
