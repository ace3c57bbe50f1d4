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

Implementation (fast at the planner's 32 x 32 grid, where every tensor op costs a few microseconds of dispatch
and the data sits in L2, so the number of kernels per step is what counts; see README "Benchmarks"):

- no 9-channel ``unfold`` / ``fold``: the 9 neighbour values are one ``as_strided`` view of the padded value
  map (strides (row, col, row, col): out[a, i, j] = V_pad[i + a // 3, j + a % 3]), copied once by ``reshape``;
  the SVF step gathers the same way from the padded moved mass (strides (3 plane - row, plane - col, row, col)
  read plane a at (i + 2 - a // 3, j + 2 - a % 3), i.e. the source cell of move a into (i, j)), then one sum;
- off-grid moves come from the ``NEG_VALUE`` padding, not from a mask;
- r(s) cancels in the policy (softmax over a of r(s) + V(s') = softmax of V(s')), so it is added to the
  1-plane value only; the temperature is folded into the values (iterate U = V / tau, r / tau once), so
  tau != 1 costs no per-step op;
- one fused ``log_softmax`` gives pi and the logsumexp (V^k = r + V^{k+1}(s) - tau log pi^k(stay | s));
- the SVF clamps log pi at ``EXP_FLOOR`` before ``exp``: torch's (and onnxruntime's) vectorised exp falls
  to a slow path for inputs below about -87.3 (the ``NEG_VALUE`` of the invalid moves; 5-100x slower per
  vector), and no probability changes by more than exp(-87) ~ 1.6e-38 (invalid moves are never read by the
  gather: their target is off the grid).

Per step: 5 kernels for the VI (pad, neighbour copy, log_softmax, + r, - log pi(stay)) and 6 for the SVF (clamp,
exp, scale by P, pad, gather copy, sum); the only Python loops are over the K steps. Without autograd
(``SoftValueIteration`` at inference) ``soft_vi_svf_inference`` runs the same kernels into buffers allocated once
per call (bit-identical results, no per-step allocation). Always float32 (autocast off); invalid entries are a
large finite negative (``NEG_VALUE``) so no inf / NaN reaches the gradients.

The planner (no autograd, no ``log_policy``) runs neither: ``vtt_ros.model.fused_vi`` does the same maths in
exponential space, where the recursion is linear (two 3x3 box sums per step, no exp), in one compiled call.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model import fused_vi
from vtt_ros.model.grid import NUM_ACTIONS, STAY_ACTION

NEG_VALUE = -1.0e30  # log-probability / value of invalid moves (exp() == 0 in float32, finite)
EXP_FLOOR = -87.0  # log pi clamped here before exp (exp(-87) = 1.6e-38, below it exp has a slow path)


def valid_moves(height: int, width: int, device: torch.device | None = None) -> torch.Tensor:
    """bool ``[9, H, W]``: action a from cell (i, j) stays on the grid."""
    rows = torch.arange(height, device=device).view(1, height, 1)
    cols = torch.arange(width, device=device).view(1, 1, width)
    a = torch.arange(NUM_ACTIONS, device=device).view(NUM_ACTIONS, 1, 1)
    r2, c2 = rows + a // 3 - 1, cols + a % 3 - 1
    return (r2 >= 0) & (r2 < height) & (c2 >= 0) & (c2 < width)


def gather_neighbours(padded: torch.Tensor) -> torch.Tensor:
    """``[B, H + 2, W + 2]`` -> contiguous ``[B, 9, H, W]``: out[:, a, i, j] = padded[:, i + a // 3, j + a % 3]."""
    b, hp, wp = padded.shape
    s_b, s_r, s_c = padded.stride()
    view = padded.as_strided((b, 3, 3, hp - 2, wp - 2), (s_b, s_r, s_c, s_r, s_c), padded.storage_offset())
    return view.reshape(b, NUM_ACTIONS, hp - 2, wp - 2)


def neighbour_values(values: torch.Tensor) -> torch.Tensor:
    """``[B, H, W]`` -> ``[B, 9, H, W]`` with out[:, a, i, j] = values[:, i + dr_a, j + dc_a] (0 off the grid)."""
    return gather_neighbours(F.pad(values, (1, 1, 1, 1)))


def arrivals(moved: torch.Tensor) -> torch.Tensor:
    """``[B, 9, H, W]`` mass leaving (i, j) by action a -> ``[B, H, W]`` mass arriving per cell (off-grid: lost).

    The adjoint of ``neighbour_values``: out[i, j] = sum_a moved[a, i - dr_a, j - dc_a].
    """
    b, _, h, w = moved.shape
    padded = F.pad(moved, (1, 1, 1, 1))  # [B, 9, H + 2, W + 2], zero mass off the grid
    s_b, s_a, s_r, s_c = padded.stride()
    view = padded.as_strided((b, 3, 3, h, w), (s_b, 3 * s_a - s_r, s_a - s_c, s_r, s_c),
                             padded.storage_offset() + 2 * s_r + 2 * s_c)
    return view.reshape(b, NUM_ACTIONS, h, w).sum(dim=1)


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
        scaled = temperature != 1.0
        # U = V / tau: pi^k = softmax_a U^{k+1}(T(s, a)), U^k = r / tau + logsumexp_a U^{k+1}(T(s, a))
        step_reward = reward / temperature if scaled else reward
        value = goal_miss_value * (1.0 - goal)
        if scaled:
            value = value / temperature
        log_policies = []
        for _ in range(horizon):
            log_policy = torch.log_softmax(gather_neighbours(F.pad(value, (1, 1, 1, 1), value=NEG_VALUE)), dim=1)
            value = (value + step_reward) - log_policy[:, STAY_ACTION]  # stay is always valid
            log_policies.append(log_policy)
        log_policies.reverse()
        return torch.stack(log_policies, dim=1), (value * temperature if scaled else value)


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
            occupancy = arrivals(step_log_policy.clamp(min=EXP_FLOOR).exp() * occupancy[:, None])
            svf.append(occupancy)
        return torch.stack(svf, dim=1)


def soft_vi_svf_inference(reward: torch.Tensor, goal: torch.Tensor, start_cell: torch.Tensor, horizon: int,
                          goal_miss_value: float = -50.0,
                          temperature: float = 1.0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``soft_value_iteration`` + ``propagate_svf`` without autograd: the same kernels writing into buffers
    allocated once per call (``out=`` / in place), so a step allocates nothing. Same results, same shapes:
    (log_policy ``[B, K, 9, H, W]``, svf ``[B, K, H, W]``, value ``[B, H, W]``)."""
    assert reward.dim() == 3 and goal.shape == reward.shape and start_cell.shape == (reward.shape[0], 2)
    assert horizon >= 1
    with torch.autocast(device_type=reward.device.type, enabled=False), torch.no_grad():
        reward, goal = reward.float(), goal.float()
        b, h, w = reward.shape
        kw = {"dtype": torch.float32, "device": reward.device}
        scaled = temperature != 1.0
        step_reward = reward / temperature if scaled else reward
        padded = torch.full((b, h + 2, w + 2), NEG_VALUE, **kw)
        value = padded[:, 1:-1, 1:-1]  # U^k, written in place; the NEG_VALUE border stays
        s_b, s_r, s_c = padded.stride()
        neighbours = padded.as_strided((b, 3, 3, h, w), (s_b, s_r, s_c, s_r, s_c))
        q = torch.empty(b, NUM_ACTIONS, h, w, **kw)
        log_policy = torch.empty(b, horizon, NUM_ACTIONS, h, w, **kw)
        steps = log_policy.unbind(dim=1)
        total = torch.empty(b, h, w, **kw)
        torch.mul(1.0 - goal, goal_miss_value, out=value)
        if scaled:
            value.div_(temperature)
        for k in range(horizon - 1, -1, -1):
            q.view(b, 3, 3, h, w).copy_(neighbours)
            torch.log_softmax(q, 1, out=steps[k])
            torch.add(value, step_reward, out=total)
            torch.sub(total, steps[k][:, STAY_ACTION], out=value)
        value = value * temperature if scaled else value.clone()

        moved = torch.zeros(b, NUM_ACTIONS, h + 2, w + 2, **kw)  # zero mass off the grid
        moved_inner = moved[:, :, 1:-1, 1:-1]
        s_b, s_a, s_r, s_c = moved.stride()
        sources = moved.as_strided((b, 3, 3, h, w), (s_b, 3 * s_a - s_r, s_a - s_c, s_r, s_c), 2 * s_r + 2 * s_c)
        policy = torch.empty(b, NUM_ACTIONS, h, w, **kw)
        gathered = torch.empty(b, NUM_ACTIONS, h, w, **kw)
        svf = torch.zeros(b, horizon, h, w, **kw)
        occupancy = torch.zeros(b, 1, h, w, **kw)
        occupancy.view(b, h * w).scatter_(1, (start_cell[:, 0] * w + start_cell[:, 1]).long()[:, None], 1.0)
        for k, step in enumerate(steps):
            # clamp and exp on a contiguous buffer: in place on the strided interior they are 1.5x slower
            torch.clamp(step, min=EXP_FLOOR, out=policy)
            torch.mul(policy.exp_(), occupancy, out=moved_inner)
            gathered.view(b, 3, 3, h, w).copy_(sources)
            occupancy = svf[:, k:k + 1]
            torch.sum(gathered, 1, keepdim=True, out=occupancy)
        return log_policy, svf, value


class SoftValueIteration(nn.Module):
    """Goal-conditioned soft VI + SVF propagation; no learnable weights.

    forward(reward [B, H, W], goal [B, H, W], start_cell long [B, 2], temperature=1.0)
        -> (log_policy [B, K, 9, H, W] or None, svf [B, K, H, W], value [B, H, W] or None)

    ``temperature``: tau of the soft max (1 = as trained; an inference-time argument, e.g. planner_node's
    ``vi_temperature``, never a weight or a state of the module).

    Without a gradient to track (inference, or neither reward nor goal requires grad) it runs
    ``soft_vi_svf_inference`` (same results, no per-step allocations). With ``need_log_policy = False`` (the
    planner's setting; training and validation keep True) it runs the compiled exponential-space kernel
    (``vtt_ros.model.fused_vi``, 20-30x faster) and returns ``log_policy = None``, and with ``need_value = False``
    too (the planner uses neither) ``value = None``; when the kernel is not installed or reports an underflow
    it falls back to ``soft_vi_svf_inference`` (which returns all three). ``last_implementation`` says which ran
    ("fused" / "torch") and ``fused_fallbacks`` counts the kernel's underflow fallbacks.
    """

    def __init__(self, horizon: int, goal_miss_value: float = -50.0) -> None:
        super().__init__()
        self.horizon = horizon
        self.goal_miss_value = goal_miss_value
        self.need_log_policy = True
        self.need_value = True
        self.last_implementation = "torch"
        self.fused_fallbacks = 0

    def forward(self, reward: torch.Tensor, goal: torch.Tensor, start_cell: torch.Tensor,
                temperature: float = 1.0) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor | None]:
        if not (torch.is_grad_enabled() and (reward.requires_grad or goal.requires_grad)):
            if not self.need_log_policy and fused_vi.available():
                fused = fused_vi.soft_vi_svf(reward, goal, start_cell, self.horizon, self.goal_miss_value,
                                             temperature, with_value=self.need_value)
                if fused is not None:
                    self.last_implementation = "fused"
                    return None, fused[0], fused[1]
                self.fused_fallbacks += reward.device.type == "cpu"
            self.last_implementation = "torch"
            return soft_vi_svf_inference(reward, goal, start_cell, self.horizon, self.goal_miss_value,
                                         temperature)
        log_policy, value = soft_value_iteration(reward, goal, self.horizon, self.goal_miss_value, temperature)
        return log_policy, propagate_svf(log_policy, start_cell), value
