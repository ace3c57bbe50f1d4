"""VTT (and VTN): BEV encoder -> reward -> soft VI / SVF -> cost maps -> cross-attention + LSTM -> bicycle.

``kind='vtt'`` uses the transformer encoder, ``kind='vtn'`` the CNN encoder; everything else is shared.
"""

from __future__ import annotations

import torch

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.encoder import BevEncoder, StateEmbedding
from vtt_ros.model.high_level import CostMapDecoder, GridPlanner
from vtt_ros.model.low_level import CostMapTokenizer, TrajectoryHead
from vtt_ros.model.output import PlannerModel, PlannerOutput


class VttModel(PlannerModel):
    """forward(bev ``[B, C, H, W]``, states ``[B, S]``) -> ``PlannerOutput`` with every field set."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg)
        if cfg.kind not in ("vtt", "vtn"):
            raise ValueError(f"VttModel builds kinds 'vtt' and 'vtn', not '{cfg.kind}'")
        self.encoder = BevEncoder(cfg, "transformer" if cfg.kind == "vtt" else "cnn")
        self.state_embed = StateEmbedding(cfg, cfg.embed_dim)
        self.planner = GridPlanner(cfg)
        self.decoder = CostMapDecoder(cfg)
        self.tokenizer = CostMapTokenizer(cfg)
        self.head = TrajectoryHead(cfg)

    def forward(self, bev: torch.Tensor, states: torch.Tensor,
                vi_temperature: float | torch.Tensor = 1.0) -> PlannerOutput:
        bev, states = self.prepare_inputs(bev, states)
        tokens = self.encoder(bev)
        high = self.planner(tokens, bev, vi_temperature)
        waypoints, controls, cost_logits = self.decode(high.svf, tokens, states)
        return PlannerOutput(waypoints=waypoints, controls=controls, cost_logits=cost_logits, reward=high.reward,
                             value=high.value, log_policy=high.log_policy, svf=high.svf)

    def decode(self, svf: torch.Tensor, tokens: torch.Tensor,
               states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Everything after the soft VI: (waypoints ``[B, T, 4]``, controls ``[B, T, 2]``, cost logits
        ``[B, T, hc, wc]``) from svf ``[B, K, h, w]``, encoder tokens ``[B, N, D]`` and float states ``[B, S]``."""
        cost_logits = self.decoder(svf)
        queries = self.tokenizer(cost_logits)
        waypoints, controls = self.head(queries, tokens, self.state_embed(states), states[:, 0])
        return waypoints, controls, cost_logits
