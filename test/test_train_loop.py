"""Training pipeline on the sample bags with a tiny model: runs, checkpoints, resumes, ships, DDP."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from sample_bags import split_sample_bags

from vtt_ros.train.checkpoint import CheckpointError, export_checkpoint, load_model, read_checkpoint
from vtt_ros.train_cli import main

SPLITS = {"car_following": "train", "lane_change": "train", "signalised_left_turn": "val"}


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    """The sample bags with a train/val split (they are all 'test' in bags/manifest.json)."""
    root = tmp_path_factory.mktemp("data")
    split_sample_bags(root, SPLITS)
    return root


def write_config(root: Path, name: str, **optim) -> Path:
    cfg = {"model_preset": "tiny", "model_kind": "vtt",
           "data": {"manifest": str(root / "bags" / "manifest.json"), "cache_dir": str(root / "cache"),
                    "bev_preset": "fast", "augment_probability": 0.0},
           "optim": {"batch_size": 4, "epochs": 1, "warmup_steps": 2, **optim},
           "out_dir": str(root / "runs" / name), "log_every": 1, "checkpoint_every": 2, "num_threads": 1,
           "val_batches": 2}
    import yaml

    path = root / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def torchrun_two_processes(config: Path, port: int) -> None:
    """vtt-train under torchrun with two CPU processes (gloo); fails with their output."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
                          "--master-port", str(port), "-m", "vtt_ros.train_cli", "--config", str(config)],
                         capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]


def test_train_writes_checkpoints_with_config_and_hash(data_root):
    config = write_config(data_root, "run", max_steps=4)
    assert main(["--config", str(config)]) == 0
    out = data_root / "runs" / "run"
    payload = read_checkpoint(out / "last.pt")
    assert payload["step"] == 4 and payload["train_config"]["model_preset"] == "tiny"
    assert len(payload["data_hash"]) == 16 and "fde_6s_m" in payload["metrics"]
    assert (out / "best.pt").is_file() and any((out / "tb").iterdir())
    model, model_cfg, bev_cfg, meta = load_model(out / "best.pt")
    assert model_cfg.kind == "vtt" and bev_cfg.height_px == 128
    summary = json.loads((out / "summary.json").read_text())
    assert summary["step"] == 4


def test_resume_continues_from_the_saved_step(data_root):
    config = write_config(data_root, "resume", max_steps=2)
    assert main(["--config", str(config)]) == 0
    first = read_checkpoint(data_root / "runs" / "resume" / "last.pt")
    assert first["step"] == 2
    assert main(["--config", str(config), "--set", "optim.max_steps=5"]) == 0
    second = read_checkpoint(data_root / "runs" / "resume" / "last.pt")
    assert second["step"] == 5  # 2 done + 3 more, not 5 from scratch
    assert not torch.equal(first["state_dict"][next(iter(first["state_dict"]))],
                           second["state_dict"][next(iter(second["state_dict"]))])


def test_baseline_kinds_train_through_the_same_pipeline(data_root):
    for kind in ("vtn", "p2t", "bc"):
        config = write_config(data_root, f"kind_{kind}", max_steps=1)
        assert main(["--config", str(config), "--set", f"model_kind={kind}"]) == 0
        assert read_checkpoint(data_root / "runs" / f"kind_{kind}" / "last.pt")["model_config"]["kind"] == kind


def test_exported_checkpoint_drops_the_optimiser(data_root, tmp_path):
    src = data_root / "runs" / "run" / "best.pt"
    size = export_checkpoint(src, tmp_path / "ship.pt")
    shipped = read_checkpoint(tmp_path / "ship.pt")
    assert "optimizer" not in shipped and size < src.stat().st_size
    with pytest.raises(CheckpointError):
        read_checkpoint(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError):
        read_checkpoint(tmp_path / "junk.pt")


def test_bad_config_is_a_clear_error(data_root, capsys):
    config = write_config(data_root, "bad")
    assert main(["--config", str(config), "--set", "optim.epoch=3"]) == 1
    assert "unknown optim keys" in capsys.readouterr().err
    assert main(["--config", str(config), "--set", "data.manifest=/nope.json"]) == 1


def test_torchrun_ddp_two_processes(data_root):
    config = write_config(data_root, "ddp", max_steps=2)
    torchrun_two_processes(config, 29533)
    payload = read_checkpoint(data_root / "runs" / "ddp" / "last.pt")
    assert payload["step"] == 2


def test_model_card_compares_against_constant_velocity(data_root, tmp_path):
    from vtt_ros.model_card import main as card_main

    out = tmp_path / "CARD.md"
    assert card_main(["--checkpoints", str(data_root / "runs" / "run" / "best.pt"), "--cache",
                      str(data_root / "cache"), "--split", "val", "--out", str(out)]) == 0
    text = out.read_text()
    assert "| vtt |" in text and "| constant_velocity |" in text and "FDE@6s" in text
    rows = json.loads(out.with_suffix(".json").read_text())
    assert rows["constant_velocity"]["samples"] == rows["vtt"]["samples"] > 0
    assert "right_turn_bulge_p95_m" in rows["vtt"] and "expert_left_turn_bulge_p95_m" in rows["vtt"]
    # the run stopped at 4 steps of batch 4 on the train split: its epochs as a fraction, not the whole ones
    index = json.loads((data_root / "cache" / "index.json").read_text())
    train_samples = sum(e["samples"] for e in index["logs"] if e["split"] == "train")
    assert f"4 steps of batch 4 ({16 / train_samples:.1f} epochs of the train split)" in text
    assert "0 % pose-perturbed copies in train" in text and "slowed" not in text
    # re-evaluating keeps the sections other options wrote, and their JSON rows; --notes goes under the table
    out.write_text(text + "\n## Closed loop: the planner backends\n\nkept table\n")
    rows["closed_loop"] = [{"planner": "hybrid"}]
    out.with_suffix(".json").write_text(json.dumps(rows))
    notes = tmp_path / "notes.md"
    notes.write_text("**Where VTT does not lead:** a note.")
    assert card_main(["--checkpoints", str(data_root / "runs" / "run" / "best.pt"), "--cache",
                      str(data_root / "cache"), "--split", "val", "--out", str(out), "--notes", str(notes)]) == 0
    again = out.read_text()
    assert again.count("## Closed loop: the planner backends") == 1 and "kept table" in again
    assert again.index("FDE@6s") < again.index("a note.") < again.index("kept table")
    assert json.loads(out.with_suffix(".json").read_text())["closed_loop"] == [{"planner": "hybrid"}]


def test_paper_size_config_runs_a_few_steps(data_root):
    config = write_config(data_root, "paper", max_steps=2, batch_size=1)
    assert main(["--config", str(config), "--set", "model_preset=paper", "--set", "data.bev_preset=paper",
                 "--set", f"data.cache_dir={data_root / 'cache_paper'}", "--set", "val_batches=1"]) == 0
    payload = read_checkpoint(data_root / "runs" / "paper" / "last.pt")
    assert payload["step"] == 2 and payload["bev_config"]["height_px"] == 512
    assert payload["parameters"] > 5_000_000


def test_training_with_the_speed_limit_inputs_records_them(data_root):
    """The speed-limit channel and state, asked for by the config: a cache with them, a checkpoint naming them."""
    import numpy as np

    from vtt_ros.bev import STATE_NAMES, bev_preset
    from vtt_ros.model.config import ModelConfig
    from vtt_ros.train.dataset import SampleDataset

    manifest = json.loads((data_root / "bags" / "manifest.json").read_text())
    manifest["logs"] = [e for e in manifest["logs"] if e["log"] in ("car_following", "signalised_left_turn")]
    small = data_root / "bags" / "manifest_limits.json"  # two logs: one train, one val (fast)
    small.write_text(json.dumps(manifest))
    config = write_config(data_root, "limits", max_steps=2)
    assert main(["--config", str(config), "--set", "data.bev_preset=fast_limits", "--set", f"data.manifest={small}",
                 "--set", f"data.cache_dir={data_root / 'cache_limits'}", "--set",
                 f"model_overrides={{state_names: [{', '.join(STATE_NAMES)}]}}", "--set", "val_batches=1"]) == 0
    payload = read_checkpoint(data_root / "runs" / "limits" / "last.pt")
    limits = bev_preset("fast_limits")
    assert payload["step"] == 2
    assert payload["inputs"] == {"states": list(STATE_NAMES), "channels": limits.channel_names}
    _model, cfg, bev, _meta = load_model(data_root / "runs" / "limits" / "last.pt")
    assert cfg.state_dim == 8 and bev.speed_limit_channel
    # the cache holds both: its speed-limit state is the lane's (13.89 m/s in the sample bags, well within 40)
    data = SampleDataset(data_root / "cache_limits", "val", cfg)
    assert data.bev(0).shape[0] == 13 and data.states.shape[1] == 8
    assert 0.0 < float(data.states[:, -1].max()) <= 40.0
    # a legacy model reads its own inputs from that cache, picked by name
    legacy = ModelConfig.from_bev_config(bev_preset("fast"), "tiny")
    old = SampleDataset(data_root / "cache_limits", "val", legacy)
    assert old.bev(0).shape[0] == 12 and old.states.shape[1] == 7
    np.testing.assert_array_equal(old.states, data.states[:, :7])
    keep = [i for i, name in enumerate(limits.channel_names) if name != "speed_limits"]
    everything = np.arange(len(data))
    np.testing.assert_array_equal(old.bev(everything), data.bev(everything)[:, keep])
    from vtt_ros.planning.evaluate import cached_eval_frames  # the runtime comparison reads the cache likewise

    frames = cached_eval_frames(data_root / "cache_limits", legacy, 3)
    assert frames["bev"].shape[1:] == (12, 128, 128) and frames["states"].shape[1] == 7


def test_init_checkpoint_starts_a_fresh_run_from_its_weights(data_root, capsys):
    """Fine-tuning: ``init_checkpoint`` loads the weights, the run counts its own steps from 0; a checkpoint of
    another model is refused with the reason."""
    config = write_config(data_root, "init_src", max_steps=3)
    assert main(["--config", str(config)]) == 0
    source = data_root / "runs" / "init_src" / "last.pt"
    fine = write_config(data_root, "init_dst", max_steps=1, lr=1e-12)
    assert main(["--config", str(fine), "--set", f"init_checkpoint={source}"]) == 0
    start, tuned = read_checkpoint(source), read_checkpoint(data_root / "runs" / "init_dst" / "last.pt")
    assert tuned["step"] == 1 and tuned["train_config"]["init_checkpoint"] == str(source)
    for key, value in start["state_dict"].items():  # one step at lr 1e-12: the source's weights
        assert torch.allclose(value, tuned["state_dict"][key], atol=1e-6), key
    scratch = write_config(data_root, "init_none", max_steps=1, lr=1e-12)
    assert main(["--config", str(scratch)]) == 0
    other = read_checkpoint(data_root / "runs" / "init_none" / "last.pt")["state_dict"]
    assert any(not torch.allclose(v, other[k], atol=1e-3) for k, v in start["state_dict"].items())
    wrong = write_config(data_root, "init_wrong", max_steps=1)
    assert main(["--config", str(wrong), "--set", "model_kind=bc", "--set", f"init_checkpoint={source}"]) == 1
    assert "does not fit this run's model" in capsys.readouterr().err
    assert main(["--config", str(wrong), "--set", f"init_checkpoint={data_root / 'nope.pt'}"]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_patience_stops_when_validation_stops_improving_and_survives_a_resume(data_root, capsys):
    """``optim.patience``: validation every ``val_every`` steps; at lr 0 the weights (and so validation) never
    change, so every validation after the first is stale and the run stops after ``patience`` of them — also
    when the count is split over a resume. best.pt stays at the first validation."""
    config = write_config(data_root, "patience", max_steps=2, lr=0.0, epochs=50, val_every=1, patience=3,
                          weight_decay=0.0)
    assert main(["--config", str(config)]) == 0
    first = read_checkpoint(data_root / "runs" / "patience" / "last.pt")
    assert first["step"] == 2 and first["stale_validations"] == 1  # step 1 set the best, step 2 did not beat it
    capsys.readouterr()
    assert main(["--config", str(config), "--set", "optim.max_steps=40"]) == 0
    assert "did not improve" in capsys.readouterr().out
    out = data_root / "runs" / "patience"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["step"] == 4 and "patience 3" in summary["stop_reason"]  # steps 2, 3, 4 stale: stop at 4
    assert [h["step"] for h in summary["history"]] == [1, 2, 3, 4]
    assert read_checkpoint(out / "best.pt")["step"] == 1


def test_min_delta_counts_small_gains_as_stale_but_keeps_the_best(data_root):
    """A gain below ``min_delta_m`` still updates best.pt (the best seen) but counts towards patience."""
    config = write_config(data_root, "min_delta", max_steps=40, epochs=50, val_every=1, patience=2,
                          min_delta_m=1e6)
    assert main(["--config", str(config)]) == 0
    out = data_root / "runs" / "min_delta"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["step"] == 3 and "patience 2" in summary["stop_reason"]
    fdes = [h["fde_6s_m"] for h in summary["history"]]
    assert read_checkpoint(out / "best.pt")["metrics"]["fde_6s_m"] == pytest.approx(min(fdes))


def test_patience_from_an_init_checkpoint_measures_against_the_start(data_root):
    """A continued run validates its starting weights first: at lr 0 it never beats them, best.pt is step 0."""
    source = data_root / "runs" / "init_src" / "last.pt"
    if not source.is_file():
        assert main(["--config", str(write_config(data_root, "init_src", max_steps=3))]) == 0
    config = write_config(data_root, "patience_init", max_steps=40, lr=0.0, weight_decay=0.0, epochs=50,
                          val_every=1, patience=2)
    assert main(["--config", str(config), "--set", f"init_checkpoint={source}"]) == 0
    out = data_root / "runs" / "patience_init"
    summary = json.loads((out / "summary.json").read_text())
    assert [h["step"] for h in summary["history"]] == [0, 1, 2] and summary["step"] == 2
    assert read_checkpoint(out / "best.pt")["step"] == 0


def test_patience_stops_every_ddp_process(data_root):
    """Only rank 0 validates; its stop decision must reach the other rank, or that one trains on alone and the
    next gradient all-reduce waits forever."""
    config = write_config(data_root, "ddp_patience", max_steps=40, lr=0.0, weight_decay=0.0, epochs=50,
                          val_every=1, patience=2)
    torchrun_two_processes(config, 29534)
    summary = json.loads((data_root / "runs" / "ddp_patience" / "summary.json").read_text())
    assert summary["step"] == 3 and "patience 2" in summary["stop_reason"]


def test_time_budget_stops_every_ddp_process_at_the_same_step(data_root):
    """Each rank measures its own time: rank 0's decision is broadcast, so both stop at one step and exit."""
    config = write_config(data_root, "ddp_budget", max_steps=400, epochs=50, time_budget_s=1.0)
    torchrun_two_processes(config, 29535)
    summary = json.loads((data_root / "runs" / "ddp_budget" / "summary.json").read_text())
    assert "time budget" in summary["stop_reason"] and 0 < summary["step"] < 400
