"""vtt-export: the conv-form soft VI equals the training one; onnxruntime equals torch on a tiny checkpoint."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from vtt_ros.bev import preset
from vtt_ros.deploy.export import PARITY_TOLERANCE, check_parity, export_onnx, main
from vtt_ros.deploy.graph import ConvSoftValueIteration, ExportGraph, output_names
from vtt_ros.deploy.runtime import OnnxPlanner
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.model.synthetic import synthetic_batch
from vtt_ros.model.value_iteration import SoftValueIteration
from vtt_ros.train.checkpoint import load_model, save_checkpoint

torch.set_num_threads(1)
FAST = preset("fast")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(checkpoint path, fp32 onnx path, CLI report) for a tiny VTT."""
    root = tmp_path_factory.mktemp("deploy")
    cfg = ModelConfig.from_bev_config(FAST, "tiny")
    torch.manual_seed(0)
    checkpoint = root / "tiny.pt"
    save_checkpoint(checkpoint, build_model(cfg), cfg, FAST, {"note": "test"})
    out = root / "tiny.onnx"
    return checkpoint, out, main(["--checkpoint", str(checkpoint), "--out", str(out), "--check-frames", "2"])


@pytest.mark.parametrize("start", [(5, 7), (0, 0), (11, 15)])
def test_conv_value_iteration_equals_unfold_fold(start):
    torch.manual_seed(1)
    h, w, k = 12, 16, 9
    reward = -torch.rand(2, h, w) * 3.0
    goal = (torch.rand(2, h, w) > 0.9).float()
    cell = torch.tensor([start, start])
    ref_policy, ref_svf, ref_value = SoftValueIteration(k, -50.0)(reward, goal, cell)
    none, svf, value = ConvSoftValueIteration(k, -50.0, h, w)(reward, goal, cell)
    assert none is None
    torch.testing.assert_close(value, ref_value, atol=1e-4, rtol=1e-6)
    torch.testing.assert_close(svf, ref_svf, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(svf.sum(dim=(-2, -1)), torch.ones(2, k), atol=1e-5, rtol=0)


def test_export_graph_equals_model_in_torch():
    cfg = ModelConfig.from_bev_config(FAST, "tiny")
    torch.manual_seed(2)
    model = build_model(cfg).eval()
    batch = synthetic_batch(cfg, 2, seed=3)
    graph = ExportGraph(model)
    graph.freeze_pools(batch["bev"], batch["states"])
    with torch.no_grad():
        ref = model(batch["bev"], batch["states"])
        outputs = graph(batch["bev"], batch["states"])
    for name, tensor in zip(graph.names, outputs, strict=True):
        torch.testing.assert_close(tensor, getattr(ref, name), atol=1e-4, rtol=1e-5)


def test_cli_writes_onnx_with_configs_and_parity(exported, capsys):
    checkpoint, out, code = exported
    assert code == 0 and out.is_file()
    planner = OnnxPlanner(out)
    model, cfg, bev_cfg, _ = load_model(checkpoint)
    assert planner.model_cfg == cfg and planner.bev_cfg.to_dict() == bev_cfg.to_dict()
    assert planner.precision == "fp32"
    assert planner.output_names == ("waypoints", "controls", "cost_logits", "svf", "value")
    report = check_parity(model, out, frames=3, seed=7)
    assert report.passed, report.to_dict()
    # the stated tolerance is loose on purpose; the real error is float reassociation
    assert report.max_abs_error["waypoints"] < 1e-4 and report.max_abs_error["svf"] < 1e-5
    assert set(report.max_abs_error) == set(PARITY_TOLERANCE)


def test_cli_report_is_json(tmp_path, exported, capsys):
    checkpoint, _, _ = exported
    out = tmp_path / "again.onnx"
    capsys.readouterr()
    assert main(["--checkpoint", str(checkpoint), "--out", str(out), "--check-frames", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["parity"]["passed"] and report["bytes"] == out.stat().st_size and report["opset"] == 17


def test_onnx_rejects_wrong_input_shape(exported):
    _, out, _ = exported
    planner = OnnxPlanner(out)
    with pytest.raises(Exception, match="bev"):
        planner.run(np.zeros((1, 12, 64, 64), np.uint8), np.zeros((1, 7), np.float32))


@pytest.mark.parametrize("kind", ["vtn", "p2t", "bc"])
def test_every_model_kind_exports_with_parity(tmp_path, kind):
    cfg = ModelConfig.from_bev_config(FAST, "tiny", kind=kind)
    torch.manual_seed(5)
    model = build_model(cfg).eval()
    path = export_onnx(model, FAST, tmp_path / f"{kind}.onnx")
    report = check_parity(model, path, frames=1)
    assert report.passed, report.to_dict()
    assert OnnxPlanner(path).output_names == output_names(model)
