"""The split ONNX planner (head graph -> fused soft VI -> tail graph) against torch and the one-graph export."""

from __future__ import annotations

import os

import numpy as np
import onnx
import pytest
import torch

from vtt_ros.bev import bev_preset
from vtt_ros.deploy.artifacts import onnx_for_checkpoint, split_onnx_for_checkpoint
from vtt_ros.deploy.runtime import OnnxPlanner
from vtt_ros.deploy.split import HEAD_OUTPUTS, TAIL_INPUTS, SplitOnnxPlanner, split_paths
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.model.synthetic import synthetic_sample
from vtt_ros.planning.onnx_backend import OnnxBackend
from vtt_ros.train.checkpoint import save_checkpoint

torch.set_num_threads(1)
FAST = bev_preset("fast")


def tiny_checkpoint(root, kind):
    torch.manual_seed(5)
    cfg = ModelConfig.from_bev_config(FAST, "tiny").with_kind(kind)
    path = root / f"tiny_{kind}.pt"
    save_checkpoint(path, build_model(cfg), cfg, FAST, {"note": "test"})
    return path, cfg


@pytest.fixture(scope="module")
def cache(onnx_cache_root):
    return onnx_cache_root


def frames(cfg, count=3):
    rng = np.random.default_rng(11)
    return [synthetic_sample(cfg, rng) for _ in range(count)]


@pytest.mark.parametrize("kind", ["vtt", "vtn"])
def test_split_planner_equals_the_one_graph_planner(cache, kind):
    checkpoint, cfg = tiny_checkpoint(cache, kind)
    head, tail = split_paths(split_onnx_for_checkpoint(checkpoint, "fp32"))
    assert [o.name for o in onnx.load(str(head)).graph.output] == list(HEAD_OUTPUTS)
    assert [i.name for i in onnx.load(str(tail)).graph.input] == list(TAIL_INPUTS)
    split = SplitOnnxPlanner(head, num_threads=1)
    whole = OnnxPlanner(onnx_for_checkpoint(checkpoint, "fp32"), num_threads=1)
    for sample in frames(cfg):
        bev, states = sample["bev"][None], sample["states"][None].astype(np.float32)
        for temperature in (1.0, 0.5):
            a, b = split.run(bev, states, temperature), whole.run(bev, states, temperature)
            assert split.last_soft_vi == "fused"
            for name in ("waypoints", "controls", "cost_logits", "svf", "value"):
                assert a[name].shape == b[name].shape, name
                assert np.abs(a[name] - b[name]).max() <= 1e-4 * (1 + np.abs(b[name]).max()), name


def test_backend_runs_the_split_export_by_default_and_int8_stays_close(cache):
    checkpoint, cfg = tiny_checkpoint(cache, "vtt")
    fp32 = OnnxBackend(checkpoint, "fp32", num_threads=1)
    int8 = OnnxBackend(checkpoint, "int8", num_threads=1)
    one_graph = OnnxBackend(checkpoint, "fp32", num_threads=1, split=False)
    assert fp32.split_head is not None and int8.split_head.name == "tiny_vtt.int8.head.onnx"
    assert one_graph.split_head is None and isinstance(one_graph.planner, OnnxPlanner)
    for path in split_paths(int8.split_head):  # both parts quantised
        assert path.stat().st_size < split_paths(fp32.split_head)[path.name.endswith("tail.onnx")].stat().st_size
    for sample in frames(cfg):
        reference = one_graph.infer(sample["bev"], sample["states"])
        out = fp32.infer(sample["bev"], sample["states"])
        assert out.details == {"soft_vi": "fused"} and one_graph.infer(sample["bev"], sample["states"]).details == {
            "soft_vi": "onnx graph (log-space)"}
        assert np.abs(out.trajectory_ego - reference.trajectory_ego).max() < 1e-4
        quantised = int8.infer(sample["bev"], sample["states"])
        assert np.abs(quantised.trajectory_ego - reference.trajectory_ego).max() < 0.05


def test_kinds_without_a_vi_in_the_middle_use_the_one_graph(cache):
    checkpoint, _ = tiny_checkpoint(cache, "bc")
    assert split_onnx_for_checkpoint(checkpoint, "fp32") is None
    backend = OnnxBackend(checkpoint, "fp32", num_threads=1)
    assert backend.split_head is None and isinstance(backend.planner, OnnxPlanner)


def test_split_export_is_redone_for_a_newer_checkpoint_and_bad_inputs_are_refused(cache):
    checkpoint, cfg = tiny_checkpoint(cache, "vtt")
    head = split_onnx_for_checkpoint(checkpoint, "fp32")
    stamp = head.stat().st_mtime_ns
    assert split_onnx_for_checkpoint(checkpoint, "fp32").stat().st_mtime_ns == stamp
    future = head.stat().st_mtime + 10
    os.utime(checkpoint, (future, future))
    assert split_onnx_for_checkpoint(checkpoint, "fp32").stat().st_mtime_ns != stamp
    planner = SplitOnnxPlanner(head, num_threads=1)
    sample = frames(cfg, 1)[0]
    with pytest.raises(ValueError, match="expected"):
        planner.run(sample["bev"][None, :, :-1], sample["states"][None].astype(np.float32))
