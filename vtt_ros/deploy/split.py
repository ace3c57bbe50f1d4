"""The ONNX planner in two graphs around the soft VI, so that onnxruntime fp32 / int8 use the fused VI kernel too.

The one-graph export (:mod:`vtt_ros.deploy.graph`) runs the soft VI + SVF as ~300 small log-space nodes (0.8 ms,
several times its memory-traffic bound). For the kinds whose VI sits between the encoder and the decoder
(``SPLIT_KINDS``) the planner instead runs

    head graph (bev) -> (reward, goal, tokens)
    soft VI + SVF: the compiled exp-space kernel (vtt_ros.model.fused_vi; log-space torch as its fallback)
    tail graph (svf, tokens, states) -> (waypoints, controls, cost_logits)

with the same weights and the same output names as the one-graph planner (plus ``svf`` and ``value``). Both
graphs come from the one-graph export's patched model copy (fused attention, fixed pools), so every numeric
detail stays the same; int8 quantises each graph as the one-graph file would be.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from vtt_ros.bev import BevConfig
from vtt_ros.deploy.graph import ExportGraph, sample_frames
from vtt_ros.deploy.runtime import (
    GRAPH_VERSION,
    META_BEV_CONFIG,
    META_GRAPH_VERSION,
    META_MODEL_CONFIG,
    META_PRECISION,
    read_metadata,
    session_options,
    set_metadata,
)
from vtt_ros.model.encoder import normalize_bev
from vtt_ros.model.output import PlannerModel
from vtt_ros.model.value_iteration import SoftValueIteration

SPLIT_KINDS = ("vtt", "vtn")
META_PART = "vtt_ros.graph_part"  # "head" | "tail"
HEAD_OUTPUTS = ("reward", "goal", "tokens")
TAIL_INPUTS = ("svf", "tokens", "states")
TAIL_OUTPUTS = ("waypoints", "controls", "cost_logits")


class _Head(nn.Module):
    def __init__(self, model: PlannerModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, bev: torch.Tensor) -> tuple[torch.Tensor, ...]:
        bev_f = normalize_bev(bev)  # the states only enter the tail
        tokens = self.model.encoder(bev_f)
        reward, goal = self.model.planner.reward_and_goal(tokens, bev_f)
        return reward, goal, tokens


class _Tail(nn.Module):
    def __init__(self, model: PlannerModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, svf: torch.Tensor, tokens: torch.Tensor, states: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return self.model.decode(svf, tokens, states.float())


def split_paths(head_path: Path) -> tuple[Path, Path]:
    """(head, tail) file names: ``<stem>.head.onnx`` -> its ``<stem>.tail.onnx`` sibling."""
    name = head_path.name
    if not name.endswith(".head.onnx"):
        raise ValueError(f"a split head file ends in .head.onnx, not {name}")
    return head_path, head_path.with_name(name[: -len(".head.onnx")] + ".tail.onnx")


def export_split(model: PlannerModel, bev_cfg: BevConfig, head_path: Path | str,
                 opset: int = 17) -> tuple[Path, Path]:
    """Trace the head and tail graphs of ``model`` (kind in ``SPLIT_KINDS``) at batch 1."""
    import onnx

    if model.cfg.kind not in SPLIT_KINDS:
        raise ValueError(f"model kind '{model.cfg.kind}' has no VI between encoder and decoder to split at")
    head_path, tail_path = split_paths(Path(head_path))
    head_path.parent.mkdir(parents=True, exist_ok=True)
    graph = ExportGraph(model)  # patched copy: fused attention; pools fixed by the sample frame below
    bev, states = (torch.from_numpy(x) for x in sample_frames(model, 1)[0])
    graph.freeze_pools(bev, states)
    head, tail = _Head(graph.model).eval(), _Tail(graph.model).eval()
    with torch.no_grad():
        reward, goal, tokens = head(bev)
        _, svf, _ = graph.model.planner.vi(reward, goal, graph.model.planner.ego_cell.expand(1, 2))
    parts = ((head, (bev,), ("bev",), HEAD_OUTPUTS, head_path),
             (tail, (svf, tokens, states), TAIL_INPUTS, TAIL_OUTPUTS, tail_path))
    for module, inputs, in_names, out_names, path in parts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # tracer warnings about the shape asserts (constant at batch 1)
            torch.onnx.export(module, inputs, str(path), dynamo=False, opset_version=opset,
                              input_names=list(in_names), output_names=list(out_names), do_constant_folding=True,
                              custom_opsets={"com.microsoft": 1} if module is head else None)  # fused attention
        proto = onnx.load(str(path))
        set_metadata(proto, {META_MODEL_CONFIG: json.dumps(model.cfg.to_dict()),
                             META_BEV_CONFIG: json.dumps(bev_cfg.to_dict()), META_PRECISION: "fp32",
                             META_GRAPH_VERSION: GRAPH_VERSION, META_PART: "head" if module is head else "tail"})
        onnx.checker.check_model(proto)
        onnx.save(proto, str(path))
    return head_path, tail_path


class SplitOnnxPlanner:
    """Head session -> fused soft VI + SVF -> tail session; ``run`` returns what ``OnnxPlanner.run`` returns
    (waypoints, controls, cost_logits, svf, value) plus ``soft_vi`` in ``last_soft_vi`` ("fused" / "torch")."""

    def __init__(self, head_path: Path | str, num_threads: int = 1) -> None:
        import onnxruntime as ort

        head_path, tail_path = split_paths(Path(head_path))
        for path in (head_path, tail_path):
            if not path.is_file():
                raise FileNotFoundError(f"no ONNX model at {path}")
        options = session_options(num_threads)
        self.head = ort.InferenceSession(str(head_path), options, providers=["CPUExecutionProvider"])
        self.tail = ort.InferenceSession(str(tail_path), options, providers=["CPUExecutionProvider"])
        self.path = head_path
        self.model_cfg, self.bev_cfg, self.precision, self.graph_version = read_metadata(self.head, head_path)
        self.has_temperature = True
        self.output_names = (*TAIL_OUTPUTS, "svf", "value")
        self.vi = SoftValueIteration(self.model_cfg.vi_horizon, self.model_cfg.goal_miss_value)
        self.vi.need_log_policy = False  # the value is an output: need_value stays True
        self.start = torch.tensor([list(self.model_cfg.vi_grid.ego_cell)])
        self.last_soft_vi = "fused"

    def run(self, bev: np.ndarray, states: np.ndarray, temperature: float | None = None) -> dict[str, np.ndarray]:
        states = np.ascontiguousarray(states, dtype=np.float32)
        expected = (1, self.model_cfg.in_channels, self.model_cfg.bev_height_px, self.model_cfg.bev_width_px)
        if tuple(np.shape(bev)) != expected or states.shape != (1, self.model_cfg.state_dim):
            raise ValueError(f"bev {np.shape(bev)} / states {states.shape}: expected {expected} / "
                             f"(1, {self.model_cfg.state_dim})")
        reward, goal, tokens = self.head.run(None, {"bev": np.ascontiguousarray(bev, dtype=np.uint8)})
        with torch.inference_mode():
            _, svf, value = self.vi(torch.from_numpy(reward), torch.from_numpy(goal), self.start,
                                    1.0 if temperature is None else float(temperature))
        self.last_soft_vi = self.vi.last_implementation
        svf_np = svf.numpy()
        waypoints, controls, cost_logits = self.tail.run(None, {"svf": svf_np, "tokens": tokens, "states": states})
        return {"waypoints": waypoints, "controls": controls, "cost_logits": cost_logits, "svf": svf_np,
                "value": value.numpy()}
