"""Parameter-free soft value iteration and state-visitation-frequency (SVF) propagation on a grid.

MDP (paper eq. 3-4): states = cells of an ``H x W`` grid, 9 actions (8 neighbours + stay/end, see
``vtt_ros.model.grid``), deterministic transitions s' = T(s, a); moves that would leave the grid are invalid
(probability exactly 0, the stay action is always valid). Horizon K, time-varying policy, for k = K-1 .. 0:

    Q^k(s, a) = r(s) + V^{k+1}(T(s, a))
    V^k(s)    = logsumexp_a Q^k(s, a)
    pi^k(a|s) = exp(Q^k(s, a) - V^k(s))

Goal conditioning: terminal value V^K(s) = goal_miss_value * (1 - goal(s)) (0 on the goal mask, e.g. -50 off it),
so paths that end on the goal are exponentially preferred; with no goal in view the policy follows the reward.
Obstacles enter as a reward penalty (``obstacle_penalty * occupancy``), not as hard walls, so an expert path
through a (coarse) occupied cell keeps a finite likelihood.

SVF from the ego cell: P^0 = one-hot(ego), P^{k+1}(s') = sum_{s, a: T(s,a)=s'} pi^k(a|s) P^k(s). Mass is conserved.

Vectorised: V(T(s, a)) for all a is one ``F.unfold`` (3x3, zero padding, then invalid moves masked), the SVF step
is its adjoint ``F.fold``; the only Python loops are over the K steps. Always computed in float32 (autocast off);
invalid entries are a large finite negative (``NEG_VALUE``) so no inf / NaN reaches the gradients.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.grid import NUM_ACTIONS, STAY_ACTION

NEG_VALUE = -1.0e30  # log-probability / value of invalid moves (exp() == 0 in float32, finite)


def valid_moves(height: int, width: int, device: torch.device | None = None) -> torch.Tensor:
    """bool ``[9, H, W]``: action a from cell (i, j) stays on the grid."""
    rows = torch.arange(height, device=device).view(1, height, 1)
    cols = torch.arange(width, device=device).view(1, 1, width)
    a = torch.arange(NUM_ACTIONS, device=device).view(NUM_ACTIONS, 1, 1)
    r2, c2 = rows + a // 3 - 1, cols + a % 3 - 1
    return (r2 >= 0) & (r2 < height) & (c2 >= 0) & (c2 < width)


def neighbour_values(values: torch.Tensor) -> torch.Tensor:
    """``[B, H, W]`` -> ``[B, 9, H, W]`` with out[:, a, i, j] = values[:, i + dr_a, j + dc_a] (0 off the grid)."""
    b, h, w = values.shape
    return F.unfold(values[:, None], kernel_size=3, padding=1).view(b, NUM_ACTIONS, h, w)


def soft_value_iteration(reward: torch.Tensor, goal: torch.Tensor, horizon: int,
                         goal_miss_value: float = -50.0, temperature: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Backward soft VI.

    Args:
        reward: ``[B, H, W]`` r(s) per step (any sign; the models use r <= 0).
        goal: ``[B, H, W]`` goal mask in 0..1.
        horizon: K >= 1.
        goal_miss_value: terminal value off the goal (<= 0).
        temperature: tau of the soft max: pi = softmax(Q / tau), V = tau * logsumexp(Q / tau); 1 = as trained,
            lower = greedier (closer to hard value iteration), higher = more diffuse visitation.

    Returns:
        log_policy ``[B, K, 9, H, W]`` (index k = policy used at forward step k; invalid moves = NEG_VALUE),
        value ``[B, H, W]`` = V^0.
    """
    assert reward.dim() == 3 and goal.shape == reward.shape, (reward.shape, goal.shape)
    assert horizon >= 1
    with torch.autocast(device_type=reward.device.type, enabled=False):
        reward, goal = reward.float(), goal.float()
        _, h, w = reward.shape
        valid = valid_moves(h, w, reward.device)[None]
        value = goal_miss_value * (1.0 - goal)
        log_policies = []
        for _ in range(horizon):
            q = (reward[:, None] + neighbour_values(value)).masked_fill(~valid, NEG_VALUE)
            log_policy = torch.log_softmax(q / temperature, dim=1)  # exact also for large |q|
            # = tau * logsumexp_a (q / tau) (stay is always valid)
            value = q[:, STAY_ACTION] - temperature * log_policy[:, STAY_ACTION]
            log_policies.append(log_policy)
        log_policies.reverse()
        return torch.stack(log_policies, dim=1), value


def propagate_svf(log_policy: torch.Tensor, start_cell: torch.Tensor) -> torch.Tensor:
    """Forward SVF from one start cell per sample.

    Args:
        log_policy: ``[B, K, 9, H, W]`` from ``soft_value_iteration``.
        start_cell: long ``[B, 2]`` (row, col), inside the grid.

    Returns:
        svf ``[B, K, H, W]``: P^1 .. P^K (each sums to 1 over the grid).
    """
    b, k_steps, n_actions, h, w = log_policy.shape
    assert n_actions == NUM_ACTIONS and start_cell.shape == (b, 2), (log_policy.shape, start_cell.shape)
    with torch.autocast(device_type=log_policy.device.type, enabled=False):
        # unbind (not policy[:, k]): its backward stacks the K gradients once instead of K full-size zero fills
        step_log_policies = log_policy.float().unbind(dim=1)
        occupancy = torch.zeros(b, h * w, dtype=torch.float32, device=log_policy.device)
        occupancy.scatter_(1, (start_cell[:, 0] * w + start_cell[:, 1]).long()[:, None], 1.0)
        occupancy = occupancy.view(b, h, w)
        svf = []
        for step_log_policy in step_log_policies:
            moved = (step_log_policy.exp() * occupancy[:, None]).view(b, NUM_ACTIONS, h * w)
            occupancy = F.fold(moved, output_size=(h + 2, w + 2), kernel_size=3)[:, 0, 1:-1, 1:-1]
            svf.append(occupancy)
        return torch.stack(svf, dim=1)


class SoftValueIteration(nn.Module):
    """Goal-conditioned soft VI + SVF propagation; no learnable weights.

    forward(reward [B, H, W], goal [B, H, W], start_cell long [B, 2])
        -> (log_policy [B, K, 9, H, W], svf [B, K, H, W], value [B, H, W])
    """

    def __init__(self, horizon: int, goal_miss_value: float = -50.0) -> None:
        super().__init__()
        self.horizon = horizon
        self.goal_miss_value = goal_miss_value
        self.temperature = 1.0  # an inference-time knob (planner_node vi_temperature), not a weight

    def forward(self, reward: torch.Tensor, goal: torch.Tensor,
                start_cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        log_policy, value = soft_value_iteration(reward, goal, self.horizon, self.goal_miss_value, self.temperature)
        return log_policy, propagate_svf(log_policy, start_cell), value
