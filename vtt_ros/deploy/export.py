"""The work of ``vtt-export`` (its command line: :mod:`vtt_ros.deploy.export_cli`): checkpoint -> ONNX (whole
planner in one graph), parity-checked against torch; optional int8.

The graph holds everything from the uint8 BEV to the waypoints: encoder, reward head, soft VI + SVF (as fixed
convolutions, :mod:`vtt_ros.deploy.graph`), cost-map decoder, cross-attention + LSTM head and the bicycle rollout.
Batch size is fixed at export (1, the planner's case). Inputs ``bev`` uint8 ``[1, C, H, W]``, ``states`` float32
``[1, S]`` and, for kinds with a soft VI, ``vi_temperature`` float32 ``[1]`` (1 = as trained; planner_node's
``vi_temperature``); outputs ``output_names(model)`` (waypoints, controls, cost_logits, svf, value for VTT / VTN).

Parity (``check_parity``): onnxruntime vs the torch model on synthetic frames at temperature 1 and at
``PARITY_TEMPERATURE``, per output ``max |ort - torch| <= atol + rtol * max |torch|`` with ``PARITY_TOLERANCE``.

    vtt-export --checkpoint vtt_ros/resources/vtt_default.pt --out out/vtt.onnx [--int8 out/vtt_int8.onnx]
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from vtt_ros.bev import BevConfig
from vtt_ros.deploy import DEFAULT_OPSET
from vtt_ros.deploy.graph import ExportGraph, output_names, sample_frames
from vtt_ros.deploy.quantize import calibration_frames, quantize_int8
from vtt_ros.deploy.runtime import (
    GRAPH_VERSION,
    META_BEV_CONFIG,
    META_GRAPH_VERSION,
    META_MODEL_CONFIG,
    META_PRECISION,
    OnnxPlanner,
    set_metadata,
)
from vtt_ros.model.output import PlannerModel
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, load_model

# (atol, rtol) per output, fp32 ONNX vs torch: float reassociation only (see test_deploy_export.py)
PARITY_TOLERANCE: dict[str, tuple[float, float]] = {
    "waypoints": (1e-3, 1e-4),  # metres / rad / m/s
    "controls": (1e-4, 1e-4),  # m/s^2, 1/m
    "cost_logits": (1e-3, 1e-4),
    "svf": (1e-4, 1e-4),  # probability per cell
    "value": (1e-3, 1e-4),  # soft value (magnitude up to |goal_miss_value| + K * reward)
}
PARITY_TEMPERATURE = 0.5  # the second temperature the parity check runs at (models with a soft VI)


@dataclass
class ParityReport:
    """max |a - b| per output over ``frames`` frames, the allowed bound per output, and the verdict."""

    frames: int
    max_abs_error: dict[str, float] = field(default_factory=dict)
    bound: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(self.max_abs_error[k] <= self.bound[k] for k in self.max_abs_error)

    def to_dict(self) -> dict:
        return {**asdict(self), "passed": self.passed}


def export_onnx(model: PlannerModel, bev_cfg: BevConfig, out_path: Path | str,
                opset: int = DEFAULT_OPSET) -> Path:
    """Trace ``ExportGraph(model)`` at batch 1 into ``out_path`` with the model / BEV configs as metadata."""
    import onnx

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    graph = ExportGraph(model)
    bev, states = (torch.from_numpy(x) for x in sample_frames(model, 1)[0])
    graph.freeze_pools(bev, states)
    inputs = (bev, states, torch.ones(1))[:len(graph.input_names)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings about the shape asserts (constant at batch 1)
        torch.onnx.export(graph, inputs, str(out_path), dynamo=False,
                          opset_version=opset, input_names=list(graph.input_names), output_names=list(graph.names),
                          do_constant_folding=True, custom_opsets={"com.microsoft": 1})
    proto = onnx.load(str(out_path))
    set_metadata(proto, {META_MODEL_CONFIG: json.dumps(model.cfg.to_dict()),
                         META_BEV_CONFIG: json.dumps(bev_cfg.to_dict()), META_PRECISION: "fp32",
                         META_GRAPH_VERSION: GRAPH_VERSION})
    onnx.checker.check_model(proto)
    onnx.save(proto, str(out_path))
    return out_path


def torch_outputs(model: PlannerModel, bev: np.ndarray, states: np.ndarray,
                  temperature: float = 1.0) -> dict[str, np.ndarray]:
    """The torch model's outputs for one frame at soft-VI ``temperature``, named like the ONNX outputs."""
    with torch.inference_mode():
        out = model(torch.from_numpy(bev), torch.from_numpy(states), float(temperature))
    return {name: getattr(out, name).numpy() for name in output_names(model)}


def compare_outputs(reference: list[dict[str, np.ndarray]], candidate: list[dict[str, np.ndarray]],
                    tolerance: dict[str, tuple[float, float]]) -> ParityReport:
    """Per-output max abs difference over frames against ``atol + rtol * max |reference|``."""
    report = ParityReport(frames=len(reference))
    for name in reference[0]:
        atol, rtol = tolerance[name]
        report.max_abs_error[name] = float(max(np.abs(r[name] - c[name]).max() for r, c in zip(reference, candidate,
                                                                                               strict=True)))
        report.bound[name] = float(atol + rtol * max(np.abs(r[name]).max() for r in reference))
    return report


def check_parity(model: PlannerModel, onnx_path: Path | str, frames: int = 4, seed: int = 1,
                 tolerance: dict[str, tuple[float, float]] | None = None, num_threads: int = 1,
                 temperatures: tuple[float, ...] | None = None) -> ParityReport:
    """onnxruntime (``onnx_path``) vs torch on ``frames`` synthetic frames at each of ``temperatures``
    (default: 1 and ``PARITY_TEMPERATURE`` when the graph takes a temperature, else 1)."""
    planner = OnnxPlanner(onnx_path, num_threads)
    if temperatures is None:
        temperatures = (1.0, PARITY_TEMPERATURE) if planner.has_temperature else (1.0,)
    inputs = sample_frames(model, frames, seed)
    reference, candidate = [], []
    for temperature in temperatures:
        reference += [torch_outputs(model, bev, states, temperature) for bev, states in inputs]
        candidate += [planner.run(bev, states, temperature) for bev, states in inputs]
    return compare_outputs(reference, candidate, tolerance or PARITY_TOLERANCE)


def run(args: argparse.Namespace) -> int:
    """Export, check parity (exit 1 on failure), optionally quantise; prints a JSON report."""
    torch.set_num_threads(1)
    model, _, bev_cfg, _ = load_model(args.checkpoint or DEFAULT_CHECKPOINT)
    path = export_onnx(model, bev_cfg, args.out, args.opset)
    parity = check_parity(model, path, args.check_frames)
    report = {"onnx": str(path), "opset": args.opset, "bytes": path.stat().st_size, "parity": parity.to_dict()}
    if args.int8 is not None:
        frames = None
        if args.quant == "static":
            frames = calibration_frames(model, args.calibration_frames, args.calibration_cache)
        int8_path = quantize_int8(path, args.int8, args.quant, frames)
        report["int8"] = {"onnx": str(int8_path), "mode": args.quant, "bytes": int8_path.stat().st_size}
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0 if parity.passed else 1

