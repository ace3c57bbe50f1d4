"""High-level behaviour planner: tokens -> reward map -> soft VI (goal-conditioned) -> SVF -> temporal cost maps.

Grids (see ``ModelConfig``): tokens ``[h_t, w_t]``; VI grid ``[h, w] = u * [h_t, w_t]`` (u = reward_upsample);
cost maps ``[hc, wc] = cost_upsample * [h, w]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.value_iteration import SoftValueIteration


class RewardHead(nn.Module):
    """Tokens ``[B, N, D]`` -> raw reward ``[B, h, w]`` (one linear layer emits u x u sub-cells per token)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.token_hw = (cfg.token_grid.height, cfg.token_grid.width)
        self.upsample = cfg.reward_upsample
        self.norm = nn.LayerNorm(cfg.embed_dim)
        self.proj = nn.Linear(cfg.embed_dim, self.upsample ** 2)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        b, n, _ = tokens.shape
        h_t, w_t = self.token_hw
        assert n == h_t * w_t, (tokens.shape, self.token_hw)
        sub = self.proj(self.norm(tokens)).transpose(1, 2).reshape(b, self.upsample ** 2, h_t, w_t)
        return F.pixel_shuffle(sub, self.upsample)[:, 0]


class CostMapDecoder(nn.Module):
    """SVF ``[B, K, h, w]`` -> cost-map logits ``[B, T, hc, wc]``: two 3x3 convs on the VI grid, a transposed
    conv (kernel = stride = cost_upsample) to the cost-map grid, a 1x1 conv to the T maps.

    The output bias starts at -4 (p ~ 0.02) as is usual for focal-loss heads.
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        c, u = cfg.decoder_channels, cfg.cost_upsample
        layers: list[nn.Module] = [
            nn.Conv2d(cfg.vi_horizon, c, 3, padding=1), nn.GroupNorm(min(8, c), c), nn.GELU(),
            nn.Conv2d(c, c, 3, padding=1), nn.GroupNorm(min(8, c), c), nn.GELU(),
        ]
        if u > 1:
            layers += [nn.ConvTranspose2d(c, c, u, stride=u), nn.GroupNorm(min(8, c), c), nn.GELU()]
        self.body = nn.Sequential(*layers)
        self.out = nn.Conv2d(c, cfg.num_waypoints, 1)  # spatial mixing happens at the coarse resolution
        nn.init.constant_(self.out.bias, -4.0)

    def forward(self, svf: torch.Tensor) -> torch.Tensor:
        return self.out(self.body(svf))


@dataclass
class HighLevelResult:
    """reward / value ``[B, h, w]``, log_policy ``[B, K, 9, h, w]``, svf ``[B, K, h, w]`` (log_policy and value
    are None from the planner's fused VI)."""

    reward: torch.Tensor
    value: torch.Tensor | None
    log_policy: torch.Tensor | None
    svf: torch.Tensor


class GridPlanner(nn.Module):
    """reward head + goal / obstacle pooling + parameter-free soft VI from the ego cell.

    reward(s) = -softplus(raw(s)) - obstacle_penalty * obstacle_fraction(s)  (always <= 0: a per-step cost).
    goal(s) = max over the cell's BEV pixels of the goal channel; obstacle_fraction = mean of the t-0 s channel.
    """

    def __init__(self, cfg: ModelConfig, reward_head: nn.Module | None = None) -> None:
        super().__init__()
        self.reward_head = reward_head if reward_head is not None else RewardHead(cfg)
        self.vi = SoftValueIteration(cfg.vi_horizon, cfg.goal_miss_value)
        grid = cfg.vi_grid
        self.stride_px = int(grid.stride_px)
        self.grid_hw = (grid.height, grid.width)
        self.register_buffer("ego_cell", torch.tensor(grid.ego_cell, dtype=torch.long), persistent=False)
        self.goal_channel, self.obstacle_channel = cfg.goal_channel, cfg.obstacle_channel
        self.obstacle_penalty = cfg.obstacle_penalty

    def pooled_inputs(self, bev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``bev [B, C, H, W]`` (0..1) -> goal mask, obstacle fraction, each ``[B, h, w]``."""
        s = self.stride_px
        goal = F.max_pool2d(bev[:, self.goal_channel:self.goal_channel + 1], s)[:, 0]
        obstacles = F.avg_pool2d(bev[:, self.obstacle_channel:self.obstacle_channel + 1], s)[:, 0]
        return goal, obstacles

    def reward_and_goal(self, features: torch.Tensor, bev: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The VI's inputs: reward and goal mask ``[B, h, w]`` (also the split ONNX graph's head outputs)."""
        raw = self.reward_head(features)
        assert raw.shape[1:] == self.grid_hw, (raw.shape, self.grid_hw)
        goal, obstacles = self.pooled_inputs(bev)
        return -F.softplus(raw) - self.obstacle_penalty * obstacles, goal

    def forward(self, features: torch.Tensor, bev: torch.Tensor,
                vi_temperature: float | torch.Tensor = 1.0) -> HighLevelResult:
        """``features``: whatever the reward head takes (tokens ``[B, N, D]``); ``bev [B, C, H, W]`` in 0..1;
        ``vi_temperature``: the soft VI's temperature (1 = as trained)."""
        reward, goal = self.reward_and_goal(features, bev)
        start = self.ego_cell.expand(bev.shape[0], 2)
        log_policy, svf, value = self.vi(reward, goal, start, vi_temperature)
        return HighLevelResult(reward=reward, value=value, log_policy=log_policy, svf=svf)
