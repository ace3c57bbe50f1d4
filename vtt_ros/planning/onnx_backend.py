"""The learned planner on onnxruntime (fp32 or int8), a drop-in for :class:`vtt_ros.planning.vtt_backend.TorchBackend`.

``OnnxBackend(model)`` takes an ``.onnx`` file written by ``vtt-export`` or a vtt_ros checkpoint: for a checkpoint
the ONNX file is exported (and quantised for ``precision='int8'``) once and reused while it is newer than the
checkpoint (:func:`vtt_ros.deploy.artifacts.onnx_for_checkpoint`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vtt_ros.bev import BevConfig
from vtt_ros.deploy.artifacts import PRECISIONS, onnx_for_checkpoint, split_onnx_for_checkpoint
from vtt_ros.deploy.runtime import OnnxPlanner
from vtt_ros.deploy.split import SplitOnnxPlanner
from vtt_ros.model import fused_vi
from vtt_ros.planning.backends import BackendOutput, check_same_geometry
from vtt_ros.planning.inputs import select_states
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


class OnnxBackend:
    """onnxruntime; ``infer`` runs one frame (batch 1) and returns the same ``BackendOutput`` as torch.

    From a checkpoint of a kind with a soft VI between encoder and decoder (vtt, vtn) and with the fused VI
    kernel installed, it runs the split export (``vtt_ros.deploy.split``: head graph, fused soft VI, tail graph;
    ``split=False`` forces the one-graph file); from an ``.onnx`` file, or for other kinds, the one graph.
    ``details["soft_vi"]`` says which VI ran.
    """

    def __init__(self, model: Path | str | None = None, precision: str = "fp32", num_threads: int = 2,
                 split: bool = True) -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, not '{precision}'")
        source = Path(model) if model else DEFAULT_CHECKPOINT
        self.checkpoint = source
        self.split_head = None
        if split and source.suffix != ".onnx" and fused_vi.available():
            self.split_head = split_onnx_for_checkpoint(source, precision)
        if self.split_head is not None:
            self.onnx_path = self.split_head
        else:
            self.onnx_path = source if source.suffix == ".onnx" else onnx_for_checkpoint(source, precision)
        self.precision = precision
        self.temperature = 1.0
        self.set_threads(num_threads)

    def set_threads(self, num_threads: int) -> None:
        """(Re)open the session with ``num_threads`` intra-op threads (onnxruntime fixes them per session)."""
        self.planner = SplitOnnxPlanner(self.onnx_path, num_threads) if self.split_head is not None else \
            OnnxPlanner(self.onnx_path, num_threads)
        self.model_cfg, self.bev_cfg = self.planner.model_cfg, self.planner.bev_cfg
        self.name = f"onnx-{self.planner.precision}:{self.model_cfg.kind}"

    def set_temperature(self, temperature: float) -> None:
        """Soft value-iteration temperature at run time (1.0 = as trained), fed to the graph's ``vi_temperature``.

        Like the torch backend, a model without a soft VI (``bc``) ignores it. A graph exported before the
        temperature became an input (graph version 1, only when an ``.onnx`` file is given directly: cached
        exports are redone) raises ValueError for anything but 1.
        """
        temperature = float(temperature)
        if not self.planner.has_temperature and temperature != 1.0 and self.model_cfg.kind != "bc":
            raise ValueError(self.planner.fixed_temperature_reason())
        self.temperature = temperature

    def check_bev(self, cfg: BevConfig) -> None:
        """Raise ValueError when the node's BEV geometry is not the one the model was trained on."""
        check_same_geometry(self.bev_cfg, cfg, f"model {self.onnx_path}")

    def infer(self, bev: np.ndarray, states: np.ndarray) -> BackendOutput:
        """``bev`` uint8 ``[C, H, W]``, ``states`` float32 ``[S]`` (the model's, or a STATE_NAMES prefix holding
        them) -> plan, cost maps ``[T, hc, wc]``, route SVF."""
        states = select_states(states, self.model_cfg.state_names)
        t0 = time.perf_counter()
        out = self.planner.run(np.asarray(bev)[None], np.asarray(states, dtype=np.float32)[None],
                               self.temperature if self.planner.has_temperature else None)
        t1 = time.perf_counter()
        cost_maps = _sigmoid(out["cost_logits"][0]) if "cost_logits" in out else None
        route_svf = np.minimum(out["svf"][0].sum(axis=0), 1.0) if "svf" in out else None
        stride = self.model_cfg.cost_grid.stride_px if cost_maps is not None else 1
        details = {} if "svf" not in out else \
            {"soft_vi": self.planner.last_soft_vi if self.split_head is not None else "onnx graph (log-space)"}
        return BackendOutput(out["waypoints"][0].astype(np.float64), cost_maps, route_svf, stride,
                             self.model_cfg.vi_grid.stride_px, {"model_ms": (t1 - t0) * 1e3}, details)
