"""int8 with onnxruntime.quantization: static (QDQ, MinMax calibration on cached training frames) or dynamic.

Quantised: the learned ``Conv`` / ``MatMul`` / ``Gemm`` (int8 weights per channel; static mode also int8
activations). Kept in fp32: everything of the soft VI / SVF (``/planner/vi/`` nodes: the one-hot taps are exact and
values span -1e30 .. 0), normalisations, softmax, LSTM and the bicycle rollout.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from vtt_ros.deploy.graph import sample_frames
from vtt_ros.deploy.runtime import META_PRECISION, TEMPERATURE_INPUT, set_metadata
from vtt_ros.model.output import PlannerModel
from vtt_ros.train.cache import load_samples, read_index

QUANT_MODES = ("static", "dynamic")
QUANTISED_OPS = ["Conv", "MatMul", "Gemm"]
FP32_SCOPES = ("/planner/vi/",)  # node-name fragments never quantised

Frame = tuple[np.ndarray, np.ndarray]  # (bev uint8 [1, C, H, W], states float32 [1, S])


class FrameReader:
    """``onnxruntime.quantization.CalibrationDataReader`` over (bev, states) frames (at VI temperature 1 when
    the graph has a ``vi_temperature`` input)."""

    def __init__(self, frames: Iterable[Frame], with_temperature: bool = False) -> None:
        self._frames: Iterator[Frame] = iter(list(frames))
        self._with_temperature = with_temperature

    def get_next(self) -> dict[str, np.ndarray] | None:
        frame = next(self._frames, None)
        if frame is None:
            return None
        feeds = {"bev": np.ascontiguousarray(frame[0], dtype=np.uint8),
                 "states": np.ascontiguousarray(frame[1], dtype=np.float32)}
        if self._with_temperature:
            feeds[TEMPERATURE_INPUT] = np.ones(1, np.float32)
        return feeds


def cached_frames(cache_dir: Path, count: int, split: str = "train") -> list[Frame]:
    """``count`` frames spread evenly over the logs of ``split`` in a sample cache (loads one log at a time)."""
    index = read_index(Path(cache_dir))
    if index is None:
        raise FileNotFoundError(f"no sample cache in {cache_dir}")
    logs = [e for e in index["logs"] if e["split"] == split and e["samples"] > 0]
    if not logs:
        raise ValueError(f"the cache in {cache_dir} has no '{split}' samples")
    per_log = [count // len(logs) + (i < count % len(logs)) for i in range(len(logs))]
    frames: list[Frame] = []
    for entry, wanted in zip(logs, per_log, strict=True):
        if wanted == 0:
            continue
        samples = load_samples(Path(cache_dir) / entry["file"])
        for i in np.linspace(0, len(samples["bev"]) - 1, wanted).round().astype(int):
            frames.append((samples["bev"][i][None], samples["states"][i][None].astype(np.float32)))
    return frames


def calibration_frames(model: PlannerModel, count: int, cache_dir: Path | None = None) -> list[Frame]:
    """Frames of the training split of ``cache_dir``, or synthetic frames when no cache is given."""
    if cache_dir is not None:
        return cached_frames(cache_dir, count)
    return sample_frames(model, count, seed=123)


def fp32_nodes(onnx_path: Path) -> list[str]:
    """Names of the nodes that stay float (``FP32_SCOPES``)."""
    import onnx

    graph = onnx.load(str(onnx_path)).graph
    return [n.name for n in graph.node if any(scope in n.name for scope in FP32_SCOPES)]


def _has_temperature_input(onnx_path: Path) -> bool:
    import onnx

    return any(i.name == TEMPERATURE_INPUT for i in onnx.load(str(onnx_path), load_external_data=False).graph.input)


def quantize_int8(fp32_path: Path | str, out_path: Path | str, mode: str = "static",
                  frames: Iterable[Frame] | None = None) -> Path:
    """Write an int8 copy of an exported fp32 model; ``frames`` calibrate ``mode='static'`` (required there)."""
    from onnxruntime.quantization import QuantFormat, QuantType, quantize_dynamic, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    if mode not in QUANT_MODES:
        raise ValueError(f"quantisation mode must be one of {QUANT_MODES}, not '{mode}'")
    if mode == "static" and frames is None:
        raise ValueError("static quantisation needs calibration frames")
    fp32_path, out_path = Path(fp32_path), Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quant_pre_process(str(fp32_path), str(prepared), skip_symbolic_shape=True)
        excluded = fp32_nodes(prepared)
        # reduce_range: 7-bit weights. On x86 CPUs without VNNI (AVX2 only, e.g. the 2-core AMD EPYC CI box)
        # onnxruntime's u8 x s8 kernels add pairs of products in int16 (vpmaddubsw) and saturate with 8-bit
        # weights; there the int8 plan drifted 0.086 m from fp32 (tests allow 0.05). 7 bits cannot saturate and
        # cost little accuracy on VNNI machines, and one setting keeps a cached int8 file portable.
        if mode == "dynamic":
            quantize_dynamic(str(prepared), str(out_path), op_types_to_quantize=["MatMul", "Gemm"],
                             weight_type=QuantType.QInt8, per_channel=True, nodes_to_exclude=excluded,
                             reduce_range=True)
        else:
            reader = FrameReader(frames, _has_temperature_input(prepared))
            quantize_static(str(prepared), str(out_path), reader, quant_format=QuantFormat.QDQ,
                            op_types_to_quantize=QUANTISED_OPS, per_channel=True, activation_type=QuantType.QUInt8,
                            weight_type=QuantType.QInt8, nodes_to_exclude=excluded, reduce_range=True)
    _mark_precision(out_path, f"int8-{mode}")
    return out_path


def _mark_precision(path: Path, precision: str) -> None:
    import onnx

    proto = onnx.load(str(path))
    set_metadata(proto, {META_PRECISION: precision})
    onnx.save(proto, str(path))
