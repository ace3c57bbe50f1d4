"""Baselines on the same inputs, outputs and losses as VTT (paper Table I).

- ``P2tModel`` (kind 'p2t', after Deo et al. P2T): CNN encoder -> CNN reward -> the same parameter-free soft VI
  (MaxEnt IRL, trained with the policy NLL) -> plan context = SVF-weighted encoder features per VI step ->
  GRU encoder over the K contexts -> GRU decoder over the T steps -> bounded controls -> bicycle.
  No temporal cost-map head (``cost_logits`` is None, so the focal loss is skipped).
- ``BcModel`` (kind 'bc'): plain behaviour cloning, transformer encoder -> mean-pooled tokens + state embedding ->
  MLP -> T x (x_m, y_m, yaw_rad, v_mps) directly (v through softplus); no grid, no controls.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.bicycle import bound_controls, rollout
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.encoder import BevEncoder, StateEmbedding
from vtt_ros.model.high_level import GridPlanner
from vtt_ros.model.output import PlannerModel, PlannerOutput

BC_OUTPUT_SCALE = (20.0, 5.0, 0.5, 10.0)  # x_m, y_m, yaw_rad, v_mps per unit of the raw MLP output


class P2tModel(PlannerModel):
    """forward(bev, states) -> ``PlannerOutput`` with waypoints, controls, reward, value, log_policy, svf."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        d, hidden = cfg.embed_dim, cfg.rnn_hidden
        self.encoder = BevEncoder(cfg, "cnn")
        self.state_embed = StateEmbedding(cfg, d)
        self.planner = GridPlanner(cfg)
        self.token_hw = (cfg.token_grid.height, cfg.token_grid.width)
        self.upsample = cfg.reward_upsample
        self.plan_encoder = nn.GRU(d, hidden, batch_first=True)
        self.init_decoder = nn.Linear(hidden + d, hidden)
        self.step_embed = nn.Parameter(torch.zeros(1, cfg.num_waypoints, d))
        nn.init.trunc_normal_(self.step_embed, std=0.02)
        self.decoder = nn.GRU(d, hidden, batch_first=True)
        self.control_out = nn.Linear(hidden, 2)
        nn.init.normal_(self.control_out.weight, std=1e-3)
        nn.init.zeros_(self.control_out.bias)

    def plan_context(self, tokens: torch.Tensor, svf: torch.Tensor) -> torch.Tensor:
        """SVF-weighted features: tokens ``[B, N, D]``, svf ``[B, K, h, w]`` -> ``[B, K, D]``."""
        b, n, d = tokens.shape
        grid = tokens.transpose(1, 2).reshape(b, d, *self.token_hw)
        if self.upsample > 1:
            grid = F.interpolate(grid, scale_factor=self.upsample, mode="nearest")
        return torch.einsum("bkhw,bdhw->bkd", svf.to(grid.dtype), grid)

    def forward(self, bev: torch.Tensor, states: torch.Tensor,
                vi_temperature: float | torch.Tensor = 1.0) -> PlannerOutput:
        bev, states = self.prepare_inputs(bev, states)
        tokens = self.encoder(bev)
        high = self.planner(tokens, bev, vi_temperature)
        state = self.state_embed(states)
        _, plan_hidden = self.plan_encoder(self.plan_context(tokens, high.svf))
        h0 = torch.tanh(self.init_decoder(torch.cat([plan_hidden[0], state], dim=-1)))[None]
        steps = self.step_embed.expand(bev.shape[0], -1, -1) + state[:, None]
        hidden, _ = self.decoder(steps, h0)
        cfg = self.cfg
        controls = bound_controls(self.control_out(hidden), cfg.max_accel_mps2, cfg.max_curvature_1pm)
        waypoints = rollout(controls, states[:, 0], cfg.dt_s)
        return PlannerOutput(waypoints=waypoints, controls=controls, reward=high.reward, value=high.value,
                             log_policy=high.log_policy, svf=high.svf)


class BcModel(PlannerModel):
    """forward(bev, states) -> ``PlannerOutput`` with waypoints only."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        d = cfg.embed_dim
        self.encoder = BevEncoder(cfg, "transformer")
        self.state_embed = StateEmbedding(cfg, d)
        self.norm = nn.LayerNorm(d)
        self.mlp = nn.Sequential(nn.Linear(2 * d, 4 * d), nn.GELU(), nn.Linear(4 * d, cfg.num_waypoints * 4))
        self.register_buffer("scale", torch.tensor(BC_OUTPUT_SCALE), persistent=False)

    def forward(self, bev: torch.Tensor, states: torch.Tensor,
                vi_temperature: float | torch.Tensor = 1.0) -> PlannerOutput:  # noqa: ARG002 - no soft VI
        bev, states = self.prepare_inputs(bev, states)
        pooled = self.norm(self.encoder(bev).mean(dim=1))
        raw = self.mlp(torch.cat([pooled, self.state_embed(states)], dim=-1)).view(bev.shape[0], -1, 4)
        raw = raw * self.scale
        waypoints = torch.cat([raw[..., :3], F.softplus(raw[..., 3:])], dim=-1)
        return PlannerOutput(waypoints=waypoints)
