"""The output every planner model returns, and the shared input checks."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.encoder import normalize_bev


@dataclass
class PlannerOutput:
    """Model output; heads a model kind does not have are ``None``.

    Shapes: B batch, T = num_waypoints (12), K = vi_horizon, (h, w) VI grid, (hc, wc) cost-map grid.

    - waypoints ``[B, T, 4]``: (x_m, y_m, yaw_rad, v_mps) in the ego frame at t = 0.5 .. 6.0 s (all kinds).
    - controls ``[B, T, 2]``: (accel_mps2, curvature_1pm) fed to the bicycle (vtt, vtn, p2t; None for bc).
    - cost_logits ``[B, T, hc, wc]``: temporal cost-map logits; ``cost_maps`` = sigmoid (vtt, vtn).
    - reward / value ``[B, h, w]``: per-step reward (<= 0) and V^0 of the soft VI (vtt, vtn, p2t).
    - log_policy ``[B, K, 9, h, w]``: log pi^k(a | s) (vtt, vtn, p2t).
    - svf ``[B, K, h, w]``: state visitation P^1..P^K from the ego cell (vtt, vtn, p2t).
    """

    waypoints: torch.Tensor
    controls: torch.Tensor | None = None
    cost_logits: torch.Tensor | None = None
    reward: torch.Tensor | None = None
    value: torch.Tensor | None = None
    log_policy: torch.Tensor | None = None
    svf: torch.Tensor | None = None

    @property
    def cost_maps(self) -> torch.Tensor | None:
        """Cost maps as probabilities ``[B, T, hc, wc]`` in 0..1 (None without a cost-map head)."""
        return None if self.cost_logits is None else torch.sigmoid(self.cost_logits)


class PlannerModel(nn.Module):
    """Base: ``forward(bev [B, C, H, W] uint8 or float 0..1, states [B, S], vi_temperature=1.0) -> PlannerOutput``
    (``vi_temperature``: the soft VI's temperature, 1 = as trained; kinds without a soft VI ignore it)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg

    def prepare_inputs(self, bev: torch.Tensor, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Check shapes and return (bev float 0..1, states float)."""
        cfg = self.cfg
        expected = (cfg.in_channels, cfg.bev_height_px, cfg.bev_width_px)
        assert bev.dim() == 4 and tuple(bev.shape[1:]) == expected, f"bev {tuple(bev.shape)}, expected [B, *{expected}]"
        assert states.shape == (bev.shape[0], cfg.state_dim), f"states {tuple(states.shape)}"
        return normalize_bev(bev), states.float()
