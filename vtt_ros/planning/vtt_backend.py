"""The learned planner backend: a vtt_ros checkpoint (VTT or a baseline kind) run with torch on the CPU."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from vtt_ros.bev import BevConfig
from vtt_ros.planning.backends import BackendOutput, check_same_geometry
from vtt_ros.planning.inputs import select_states
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, load_model


class TorchBackend:
    """Loads a checkpoint once; ``infer`` runs one frame (batch 1) under ``torch.inference_mode``.

    The soft VI runs the compiled exponential-space kernel (``vtt_ros.model.fused_vi``: the planner needs no
    ``log_policy`` nor the value map); ``details["soft_vi"]`` of each output says whether it did ("fused") or
    fell back ("torch").
    """

    def __init__(self, checkpoint: Path | str | None = None, num_threads: int = 2) -> None:
        path = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
        self.model, self.model_cfg, self.bev_cfg, self.meta = load_model(path)
        self.checkpoint = path
        self.name = f"torch:{self.model_cfg.kind}"
        self.temperature = 1.0  # soft-VI temperature of every infer call (set_temperature)
        self._vi = getattr(getattr(self.model, "planner", None), "vi", None)
        if self._vi is not None:  # the planner publishes neither: the fused kernel skips both
            self._vi.need_log_policy = self._vi.need_value = False
        self.set_threads(num_threads)

    def set_threads(self, num_threads: int) -> None:
        torch.set_num_threads(max(1, int(num_threads)))

    def set_temperature(self, temperature: float) -> None:
        """Soft value-iteration temperature at run time (1.0 = as trained); a model without a VI stage (``bc``)
        ignores it."""
        self.temperature = float(temperature)

    def check_bev(self, cfg: BevConfig) -> None:
        """Raise ValueError when the node's BEV geometry is not the one the model was trained on."""
        check_same_geometry(self.bev_cfg, cfg, f"model {self.checkpoint}")

    def infer(self, bev: np.ndarray, states: np.ndarray) -> BackendOutput:
        """``bev`` uint8 ``[C, H, W]`` (the model's channels), ``states`` ``[S]``: the model's, or a STATE_NAMES
        prefix holding them (picked by name)."""
        states = select_states(states, self.model_cfg.state_names)
        t0 = time.perf_counter()
        with torch.inference_mode():
            out = self.model(torch.from_numpy(np.ascontiguousarray(bev))[None],
                             torch.from_numpy(np.asarray(states, dtype=np.float32))[None], self.temperature)
        t1 = time.perf_counter()
        cost_maps = out.cost_maps[0].numpy() if out.cost_maps is not None else None
        route_svf = out.svf[0].sum(dim=0).clamp(max=1.0).numpy() if out.svf is not None else None
        stride = self.model_cfg.cost_grid.stride_px if cost_maps is not None else 1
        details = {"soft_vi": self._vi.last_implementation} if self._vi is not None else {}
        return BackendOutput(out.waypoints[0].numpy().astype(np.float64), cost_maps, route_svf, stride,
                             self.model_cfg.vi_grid.stride_px, {"model_ms": (t1 - t0) * 1e3}, details)
