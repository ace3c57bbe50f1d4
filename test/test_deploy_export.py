"""vtt-export: the conv-form soft VI equals the training one; onnxruntime equals torch on a tiny checkpoint, at
any soft-VI temperature (a graph input); graphs exported before that input still load."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from vtt_ros.bev import bev_preset
from vtt_ros.deploy.export import (
    PARITY_TOLERANCE,
    check_parity,
    compare_outputs,
    export_onnx,
    sample_frames,
    set_metadata,
    torch_outputs,
)
from vtt_ros.deploy.export_cli import main  # the vtt-export entry point
from vtt_ros.deploy.graph import ConvSoftValueIteration, ExportGraph, output_names
from vtt_ros.deploy.runtime import GRAPH_VERSION, META_GRAPH_VERSION, TEMPERATURE_INPUT, OnnxPlanner
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.model.synthetic import synthetic_batch
from vtt_ros.model.value_iteration import SoftValueIteration
from vtt_ros.train.checkpoint import load_model, save_checkpoint

torch.set_num_threads(1)
FAST = bev_preset("fast")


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


@pytest.mark.parametrize(("start", "temperature"), [((5, 7), 1.0), ((0, 0), 1.0), ((11, 15), 1.0), ((5, 7), 0.3),
                                                    ((11, 0), 4.0)])
def test_conv_value_iteration_equals_training_one(start, temperature):
    torch.manual_seed(1)
    h, w, k = 12, 16, 9
    reward = -torch.rand(2, h, w) * 3.0 - 10.0 * (torch.rand(2, h, w) > 0.85)
    goal = (torch.rand(2, h, w) > 0.9).float()
    cell = torch.tensor([start, start])
    training, conv = SoftValueIteration(k, -50.0), ConvSoftValueIteration(k, -50.0, h, w)
    ref_policy, ref_svf, ref_value = training(reward, goal, cell, temperature)
    none, svf, value = conv(reward, goal, cell, temperature)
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
    planner = OnnxPlanner(path)
    assert planner.output_names == output_names(model)
    assert planner.has_temperature == (kind != "bc")


def test_the_speed_limit_inputs_export_with_parity_and_names(tmp_path):
    """A model reading the speed-limit channel and state (13 channels, 8 states) exports; the graph's metadata
    names its inputs and the runtime reads them back."""
    from vtt_ros.bev.states import STATE_NAMES

    limits = bev_preset("fast_limits")
    cfg = ModelConfig.from_bev_config(limits, "tiny", state_names=STATE_NAMES)
    torch.manual_seed(6)
    model = build_model(cfg).eval()
    path = export_onnx(model, limits, tmp_path / "limits.onnx")
    report = check_parity(model, path, frames=1)
    assert report.passed, report.to_dict()
    planner = OnnxPlanner(path)
    assert planner.model_cfg.input_names == {"states": list(STATE_NAMES), "channels": limits.channel_names}
    assert planner.bev_cfg == limits
    with pytest.raises(Exception, match="states"):
        planner.run(np.zeros((1, 13, 128, 128), np.uint8), np.zeros((1, 7), np.float32))


def test_vi_temperature_input_changes_the_onnx_output_and_matches_torch(exported):
    checkpoint, out, _ = exported
    planner = OnnxPlanner(out)
    assert planner.has_temperature and planner.graph_version == int(GRAPH_VERSION)
    assert [i.name for i in planner.session.get_inputs()] == ["bev", "states", TEMPERATURE_INPUT]
    model, _, _, _ = load_model(checkpoint)
    frames = sample_frames(model, 2, seed=11)
    at_one = [planner.run(bev, states) for bev, states in frames]
    assert all(np.array_equal(a["svf"], planner.run(bev, states, 1.0)["svf"]) for a, (bev, states) in
               zip(at_one, frames, strict=True))
    torch_at_one = torch_outputs(model, *frames[0])
    for temperature in (0.25, 3.0):
        onnx_out = [planner.run(bev, states, temperature) for bev, states in frames]
        torch_out = [torch_outputs(model, bev, states, temperature) for bev, states in frames]
        report = compare_outputs(torch_out, onnx_out, PARITY_TOLERANCE)
        assert report.passed, (temperature, report.to_dict())
        assert report.max_abs_error["svf"] < 1e-4  # float reassociation, amplified by 1 / tau
        # the temperature really acts: visitation and values move far beyond the parity tolerance
        assert max(np.abs(o["svf"] - a["svf"]).max() for o, a in zip(onnx_out, at_one, strict=True)) > 1e-2
        assert max(np.abs(o["value"] - a["value"]).max() for o, a in zip(onnx_out, at_one, strict=True)) > 1e-1
    # the temperature is an argument of the forward call: no model state is left behind
    assert np.array_equal(torch_outputs(model, *frames[0])["svf"], torch_at_one["svf"])


def _as_version_1(path, out):
    """The graph of ``path`` as exported before version 2: temperature fixed at 1.0, no version key."""
    import onnx
    from onnx import numpy_helper

    proto = onnx.load(str(path))
    entry = next(i for i in proto.graph.input if i.name == TEMPERATURE_INPUT)
    proto.graph.input.remove(entry)
    proto.graph.initializer.append(numpy_helper.from_array(np.ones(1, np.float32), TEMPERATURE_INPUT))
    kept = [p for p in proto.metadata_props if p.key != META_GRAPH_VERSION]
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    onnx.save(proto, str(out))
    return out


def test_graph_without_temperature_input_still_loads_and_refuses_other_temperatures(exported, tmp_path):
    checkpoint, out, _ = exported
    old = OnnxPlanner(_as_version_1(out, tmp_path / "v1.onnx"))
    assert not old.has_temperature and old.graph_version == 1
    bev, states = sample_frames(load_model(checkpoint)[0], 1, seed=2)[0]
    new = OnnxPlanner(out).run(bev, states, 1.0)
    for temperature in (None, 1.0):
        for name, value in old.run(bev, states, temperature).items():
            np.testing.assert_array_equal(value, new[name])
    with pytest.raises(ValueError, match="re-export it with vtt-export"):
        old.run(bev, states, 2.0)


def test_metadata_records_the_graph_version(exported, tmp_path):
    import onnx

    _, out, _ = exported
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert props[META_GRAPH_VERSION] == GRAPH_VERSION
    proto = onnx.load(str(out))
    set_metadata(proto, {META_GRAPH_VERSION: "7"})
    onnx.save(proto, str(tmp_path / "v7.onnx"))
    assert OnnxPlanner(tmp_path / "v7.onnx").graph_version == 7


@pytest.mark.parametrize("preset_name", ["tiny", "default"])
def test_eval_encoder_layers_equal_nn_transformer_encoder(preset_name):
    """The eval-mode encoder (SDPA attention, or the fused node the export uses) is nn.TransformerEncoder's maths."""
    from vtt_ros.deploy.graph import fused_attention
    from vtt_ros.model.encoder import normalize_bev

    cfg = ModelConfig.from_bev_config(FAST, preset_name)
    torch.manual_seed(6)
    encoder = build_model(cfg).encoder.eval()
    bev = normalize_bev(synthetic_batch(cfg, 2, seed=4)["bev"])
    with torch.no_grad():
        tokens = (encoder.stem(bev) + encoder.pos_embed).flatten(2).transpose(1, 2)
        reference = encoder.body(tokens)  # torch's own encoder layers
        fast = encoder(bev)
        encoder.attention = fused_attention
        fused = encoder(bev)
    torch.testing.assert_close(fast, reference, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(fused, reference, atol=1e-5, rtol=1e-5)
    encoder.train()
    assert encoder.body.layers[0].training  # training keeps nn.TransformerEncoder (dropout)
