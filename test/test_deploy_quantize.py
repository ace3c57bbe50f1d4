"""int8: dynamic and static (calibrated) models are smaller than fp32 and stay within the stated tolerance;
calibration frames come from a sample cache (one built here from synthetic frames, not from data/)."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from vtt_ros.bev import bev_preset
from vtt_ros.deploy.export import compare_outputs, export_onnx, sample_frames, torch_outputs
from vtt_ros.deploy.quantize import FrameReader, cached_frames, calibration_frames, fp32_nodes, quantize_int8
from vtt_ros.deploy.runtime import OnnxPlanner
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.train.cache import CacheEntry, save_samples, write_index

torch.set_num_threads(1)
FAST = bev_preset("fast")
CFG = ModelConfig.from_bev_config(FAST, "tiny")
# (atol, rtol) of int8 vs torch fp32 on a random-init tiny model (a trained default model: see the report)
INT8_TOLERANCE = {
    "dynamic": {"waypoints": (0.02, 0.0), "controls": (0.002, 0.0), "cost_logits": (0.1, 0.0), "svf": (0.01, 0.0),
                "value": (0.2, 0.0)},
    "static": {"waypoints": (0.05, 0.0), "controls": (0.005, 0.0), "cost_logits": (1.0, 0.0), "svf": (0.03, 0.0),
               "value": (0.5, 0.0)},
}


@pytest.fixture(scope="module")
def fp32(tmp_path_factory):
    torch.manual_seed(0)
    model = build_model(CFG).eval()
    path = export_onnx(model, FAST, tmp_path_factory.mktemp("quant") / "fp32.onnx")
    return model, path


@pytest.mark.parametrize("mode", ["dynamic", "static"])
def test_int8_is_smaller_and_close_to_fp32(fp32, tmp_path, mode):
    model, path = fp32
    frames = calibration_frames(model, 8) if mode == "static" else None
    int8 = quantize_int8(path, tmp_path / f"{mode}.onnx", mode, frames)
    assert int8.stat().st_size < 0.85 * path.stat().st_size
    planner = OnnxPlanner(int8)
    assert planner.precision == f"int8-{mode}"
    inputs = sample_frames(model, 3, seed=11)
    report = compare_outputs([torch_outputs(model, *f) for f in inputs], [planner.run(*f) for f in inputs],
                             INT8_TOLERANCE[mode])
    assert report.passed, report.to_dict()
    assert np.isfinite(planner.run(*inputs[0])["svf"]).all()


def test_soft_vi_stays_float(fp32, tmp_path):
    model, path = fp32
    kept = fp32_nodes(path)
    assert kept and all("/planner/vi/" in name for name in kept)
    int8 = quantize_int8(path, tmp_path / "d.onnx", "dynamic")
    ops = {n.op_type for n in onnx.load(str(int8)).graph.node if "/planner/vi/" in n.name}
    assert ops and not ops & {"QuantizeLinear", "DequantizeLinear", "DynamicQuantizeLinear", "MatMulInteger"}


def test_calibration_frames_from_a_sample_cache(tmp_path):
    rows = sample_frames(build_model(CFG), 5, seed=2)
    for log in ("a", "b"):
        samples = {"bev": np.concatenate([r[0] for r in rows]), "states": np.concatenate([r[1] for r in rows])}
        save_samples(tmp_path / f"{log}.npz", samples)
    entries = [CacheEntry(log, "map", "train", 5, f"{log}.npz", []) for log in ("a", "b")]
    write_index(tmp_path, "hash", {}, entries)
    frames = cached_frames(tmp_path, 4)
    assert len(frames) == 4 and frames[0][0].shape == (1, CFG.in_channels, 128, 128)
    assert frames[0][0].dtype == np.uint8 and frames[0][1].dtype == np.float32
    reader = FrameReader(frames)
    assert sum(1 for _ in iter(reader.get_next, None)) == 4
    with pytest.raises(ValueError, match="static"):
        quantize_int8(tmp_path / "none.onnx", tmp_path / "x.onnx", "static", None)

