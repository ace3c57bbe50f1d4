"""Low-level trajectory planner: cost-map queries cross-attend encoder features -> LSTM -> controls -> bicycle.

- Queries: one token per temporal cost map ``[B, T, D]`` (``CostMapTokenizer``).
- Keys / values: encoder tokens ``[B, N, D]`` plus the state embedding (ego speed, traffic light, ...), added to
  every token and appended as one extra token.
- LSTM over the T steps (initial hidden state from the state embedding) -> raw (accel, curvature) ->
  tanh-bounded -> ``bicycle.rollout`` from (0, 0, 0, v0 = states[:, 0]).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.bicycle import bound_controls, rollout
from vtt_ros.model.config import ModelConfig

POSITION_SCALE_M = 50.0  # soft-argmax positions are divided by this before embedding


class CostMapTokenizer(nn.Module):
    """Cost-map logits ``[B, T, hc, wc]`` -> query tokens ``[B, T, D]``.

    token_t = Linear(conv features of map t) + Linear(soft-argmax position of map t in metres / 50) + time_embed_t.
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.embed_dim
        self.num_steps = cfg.num_waypoints
        # maps of any size -> 32x32 -> two stride-2 convs -> 4x4 x 16 channels (shape descriptor of each map)
        self.conv = nn.Sequential(nn.AdaptiveAvgPool2d(32), nn.Conv2d(1, 8, 3, stride=2, padding=1), nn.GELU(),
                                  nn.Conv2d(8, 16, 3, stride=2, padding=1), nn.GELU(), nn.AdaptiveAvgPool2d(4))
        self.shape_proj = nn.Linear(16 * 16, d)
        self.position_proj = nn.Linear(2, d)
        self.time_embed = nn.Parameter(torch.zeros(1, cfg.num_waypoints, d))
        nn.init.trunc_normal_(self.time_embed, std=0.02)
        x_m, y_m = cfg.cost_grid.cell_centres_torch()
        self.register_buffer("cell_x_m", x_m, persistent=False)
        self.register_buffer("cell_y_m", y_m, persistent=False)

    def expected_position_m(self, cost_logits: torch.Tensor) -> torch.Tensor:
        """Spatial-softmax mean position ``[B, T, 2]`` (x_m, y_m) of each cost map."""
        b, t, h, w = cost_logits.shape
        prob = F.softmax(cost_logits.flatten(2), dim=-1).view(b, t, h, w)
        x = (prob.sum(-1) * self.cell_x_m).sum(-1)
        y = (prob.sum(-2) * self.cell_y_m).sum(-1)
        return torch.stack([x, y], dim=-1)

    def forward(self, cost_logits: torch.Tensor) -> torch.Tensor:
        b, t, h, w = cost_logits.shape
        assert t == self.num_steps and (h, w) == (self.cell_x_m.numel(), self.cell_y_m.numel()), cost_logits.shape
        shape = self.conv(torch.sigmoid(cost_logits).reshape(b * t, 1, h, w)).flatten(1)
        tokens = self.shape_proj(shape).view(b, t, -1)
        position = self.expected_position_m(cost_logits) / POSITION_SCALE_M
        return tokens + self.position_proj(position) + self.time_embed


class TrajectoryHead(nn.Module):
    """(query tokens ``[B, T, D]``, encoder tokens ``[B, N, D]``, state embedding ``[B, D]``, speed0 ``[B]``)
    -> (waypoints ``[B, T, 4]``, controls ``[B, T, 2]``)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d, hidden = cfg.embed_dim, cfg.rnn_hidden
        self.attn = nn.MultiheadAttention(d, cfg.num_heads, dropout=cfg.dropout, batch_first=True)
        self.norm_q, self.norm_kv, self.norm_out = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.mlp = nn.Sequential(nn.Linear(d, 2 * d), nn.GELU(), nn.Linear(2 * d, d))
        self.h0 = nn.Linear(d, hidden)
        self.lstm = nn.LSTM(d, hidden, batch_first=True)
        self.control_out = nn.Linear(hidden, 2)
        nn.init.normal_(self.control_out.weight, std=1e-3)  # start near constant velocity, straight
        nn.init.zeros_(self.control_out.bias)
        self.dt_s, self.a_max, self.k_max = cfg.dt_s, cfg.max_accel_mps2, cfg.max_curvature_1pm

    def forward(self, queries: torch.Tensor, tokens: torch.Tensor, state_embed: torch.Tensor,
                speed0_mps: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        assert queries.dim() == 3 and tokens.dim() == 3 and queries.shape[-1] == tokens.shape[-1]
        kv = self.norm_kv(torch.cat([tokens + state_embed[:, None], state_embed[:, None]], dim=1))
        attended, _ = self.attn(self.norm_q(queries), kv, kv, need_weights=False)
        x = queries + attended
        x = x + self.mlp(self.norm_out(x))
        h0 = torch.tanh(self.h0(state_embed))[None]
        hidden, _ = self.lstm(x, (h0, torch.zeros_like(h0)))
        controls = bound_controls(self.control_out(hidden), self.a_max, self.k_max)
        return rollout(controls, speed0_mps, self.dt_s), controls
