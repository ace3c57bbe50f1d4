"""OnnxBackend: same BackendOutput as TorchBackend (fp32 within the parity tolerance, int8 within its own);
exported once beside the checkpoint and reused; planner_node's `runtime` parameter selects it."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from vtt_ros.bev import bev_preset
from vtt_ros.deploy.artifacts import artifact_path, onnx_for_checkpoint
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.model.synthetic import synthetic_sample
from vtt_ros.nodes.params import BEV_GEOMETRY
from vtt_ros.nodes.planner_node import PARAMETERS, make_backend
from vtt_ros.planning.onnx_backend import OnnxBackend
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.train.checkpoint import save_checkpoint

torch.set_num_threads(1)
FAST = bev_preset("fast")
CFG = ModelConfig.from_bev_config(FAST, "tiny")


@pytest.fixture(scope="module")
def checkpoint(onnx_cache_root):
    """A tiny checkpoint; ONNX artifacts go to a private XDG cache for this module."""
    torch.manual_seed(4)
    path = onnx_cache_root / "tiny.pt"
    save_checkpoint(path, build_model(CFG), CFG, FAST, {"note": "test"})
    return path


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(9)
    return [synthetic_sample(CFG, rng) for _ in range(3)]


def _node_values(checkpoint, runtime):
    values = {k: p.default for k, p in PARAMETERS.items()}
    values.update({k: getattr(FAST, k) for k in BEV_GEOMETRY if hasattr(FAST, k)})
    values.update(checkpoint=str(checkpoint), num_threads=1, runtime=runtime)
    return values


def _compare(reference, candidate, trajectory_m, cost, svf):
    assert np.abs(candidate.trajectory_ego - reference.trajectory_ego).max() <= trajectory_m
    assert np.abs(candidate.cost_maps - reference.cost_maps).max() <= cost
    assert np.abs(candidate.route_svf - reference.route_svf).max() <= svf
    assert candidate.grid_stride_px == reference.grid_stride_px
    assert candidate.svf_stride_px == reference.svf_stride_px
    assert candidate.cost_maps.shape == reference.cost_maps.shape and candidate.cost_maps.dtype == np.float32
    assert candidate.trajectory_ego.dtype == np.float64 and "model_ms" in candidate.timings_ms


@pytest.mark.parametrize("precision, trajectory_m, cost, svf", [("fp32", 1e-4, 1e-5, 1e-5),
                                                                 ("int8", 0.05, 0.02, 0.02)])
def test_onnx_backend_matches_torch_backend(checkpoint, frames, precision, trajectory_m, cost, svf):
    torch_backend = TorchBackend(checkpoint, num_threads=1)
    onnx_backend = OnnxBackend(checkpoint, precision, num_threads=1)
    assert onnx_backend.name == f"onnx-{'fp32' if precision == 'fp32' else 'int8-dynamic'}:vtt"
    onnx_backend.check_bev(FAST)
    for sample in frames:
        _compare(torch_backend.infer(sample["bev"], sample["states"]),
                 onnx_backend.infer(sample["bev"], sample["states"]), trajectory_m, cost, svf)


def test_export_is_made_once_and_redone_for_a_newer_checkpoint(checkpoint):
    first = onnx_for_checkpoint(checkpoint, "fp32")
    assert first == artifact_path(checkpoint, "fp32") and str(first).startswith(str(checkpoint.parent / "cache"))
    stamp = first.stat().st_mtime_ns
    assert onnx_for_checkpoint(checkpoint, "fp32").stat().st_mtime_ns == stamp
    int8 = onnx_for_checkpoint(checkpoint, "int8")
    assert int8.name == "tiny.int8.onnx" and int8.stat().st_size < first.stat().st_size
    future = first.stat().st_mtime + 10
    os.utime(checkpoint, (future, future))
    assert onnx_for_checkpoint(checkpoint, "fp32").stat().st_mtime_ns != stamp


def test_onnx_file_can_be_given_directly_and_geometry_is_checked(checkpoint):
    backend = OnnxBackend(onnx_for_checkpoint(checkpoint, "fp32"), num_threads=1)
    with pytest.raises(ValueError, match="BEV geometry"):
        backend.check_bev(bev_preset("paper"))


@pytest.mark.parametrize("precision, trajectory_m, svf", [("fp32", 1e-4, 1e-5), ("int8", 0.05, 0.02)])
def test_vi_temperature_acts_on_the_onnx_backends_like_on_torch(checkpoint, frames, precision, trajectory_m, svf):
    torch_backend = TorchBackend(checkpoint, num_threads=1)
    onnx_backend = OnnxBackend(checkpoint, precision, num_threads=1)
    sample = frames[0]
    at_one = onnx_backend.infer(sample["bev"], sample["states"])
    for temperature in (0.3, 4.0):
        torch_backend.set_temperature(temperature)
        onnx_backend.set_temperature(temperature)
        reference = torch_backend.infer(sample["bev"], sample["states"])
        candidate = onnx_backend.infer(sample["bev"], sample["states"])
        assert np.abs(candidate.trajectory_ego - reference.trajectory_ego).max() <= trajectory_m
        assert np.abs(candidate.route_svf - reference.route_svf).max() <= svf
        assert np.abs(candidate.route_svf - at_one.route_svf).max() > 0.05  # it is not ignored
    onnx_backend.set_threads(1)  # a reopened session keeps the temperature
    assert np.abs(onnx_backend.infer(sample["bev"], sample["states"]).route_svf - candidate.route_svf).max() < 1e-6


def test_cached_export_of_an_older_graph_version_is_redone(checkpoint):
    import onnx

    from vtt_ros.deploy.artifacts import graph_version
    from vtt_ros.deploy.runtime import GRAPH_VERSION, META_GRAPH_VERSION

    path = onnx_for_checkpoint(checkpoint, "fp32")
    proto = onnx.load(str(path))
    kept = [p for p in proto.metadata_props if p.key != META_GRAPH_VERSION]  # as written before versioning
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    onnx.save(proto, str(path))
    assert graph_version(path) == "1"
    assert graph_version(onnx_for_checkpoint(checkpoint, "fp32")) == GRAPH_VERSION
    assert OnnxBackend(checkpoint, "int8", num_threads=1).planner.has_temperature


def test_graph_with_fixed_temperature_gives_a_clear_error(checkpoint, tmp_path):
    import onnx
    from onnx import numpy_helper

    from vtt_ros.deploy.runtime import META_GRAPH_VERSION, TEMPERATURE_INPUT

    proto = onnx.load(str(onnx_for_checkpoint(checkpoint, "fp32")))
    entry = next(i for i in proto.graph.input if i.name == TEMPERATURE_INPUT)
    proto.graph.input.remove(entry)  # what vtt-export wrote before the temperature became an input
    proto.graph.initializer.append(numpy_helper.from_array(np.ones(1, np.float32), TEMPERATURE_INPUT))
    kept = [p for p in proto.metadata_props if p.key != META_GRAPH_VERSION]
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    onnx.save(proto, str(tmp_path / "old.onnx"))
    backend = OnnxBackend(tmp_path / "old.onnx", num_threads=1)
    backend.set_temperature(1.0)
    with pytest.raises(ValueError, match="re-export it with vtt-export"):
        backend.set_temperature(2.0)
    assert backend.temperature == 1.0


@pytest.mark.parametrize("runtime, kind", [("torch", TorchBackend), ("onnx", OnnxBackend), ("int8", OnnxBackend)])
def test_planner_node_runtime_parameter(checkpoint, runtime, kind):
    backend = make_backend(_node_values(checkpoint, runtime))
    assert isinstance(backend, kind)
    if runtime != "torch":
        assert backend.precision == ("int8" if runtime == "int8" else "fp32")


def test_planner_node_rejects_unknown_runtime(checkpoint):
    with pytest.raises(ValueError, match="runtime"):
        make_backend(_node_values(checkpoint, "tensorrt"))
    with pytest.raises(ValueError, match="precision"):
        OnnxBackend(checkpoint, "fp16")
