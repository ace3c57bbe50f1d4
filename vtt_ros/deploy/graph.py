"""Export-friendly view of a planner model: the same weights, soft VI / SVF rewritten with fixed convolutions.

The training implementation (:mod:`vtt_ros.model.value_iteration`) gathers the 9 neighbour values and the SVF
arrivals with ``as_strided`` views; ONNX has no strided views, a ``Gather`` with index tables runs 2-3x slower
in onnxruntime than convolutions, and ``F.fold`` has no ONNX op before opset 18. For deployment both become one
fixed one-hot 3x3 convolution each:

- neighbour values ``U(T(s, a))`` = ``conv2d(pad(U [B, 1, h, w]), E [9, 1, 3, 3])`` with
  ``E[a, 0, a // 3, a % 3] = 1``; their max is one ``max_pool2d`` (3x3, stride 1) of the same padded map;
- SVF step ``P'(s') = sum_{s, a: T(s, a) = s'} pi(a|s) P(s)`` = ``conv_transpose2d(pi * P, E, padding=1)``
  (the adjoint, identical to ``fold`` + crop).

Invalid moves: the value map is padded with ``NEG_VALUE`` (not 0) before the tap convolution, so an off-grid
neighbour is ``NEG_VALUE`` in float32, with no mask constant in the graph; ``logsumexp`` is the max-shifted
form (the stay action is always valid, the max is finite). As in the training code, r(s) is added to the
1-plane value only (it cancels in the policy), the shifted values are clamped at ``EXP_FLOOR`` before ``Exp``
(onnxruntime's exp is slow below -87 too; the invalid moves' 1.6e-38 is lost in the sum and lands off the grid),
and pi = e / z is applied as e * (P / z) (a 1-plane division). The policy of each step is used by the SVF pass
and never stacked into ``[B, K, 9, h, w]``: the deployed graph does not output ``log_policy``.

Temperature: the recursion runs in U = V / tau (r / tau once, V^0 = tau U^0), so tau is a graph input
(``vi_temperature``, float32 ``[1]``) at the cost of two 1-plane multiplications, not a per-step op.

``ExportGraph(model)(bev uint8 [B, C, H, W], states float32 [B, S], vi_temperature float32 [1])`` returns the
tuple named by ``output_names(model)``: waypoints ``[B, T, 4]``, controls ``[B, T, 2]``, cost_logits
``[B, T, hc, wc]``, svf ``[B, K, h, w]``, value ``[B, h, w]`` (the heads a model kind has); kinds without a
soft VI (``bc``) have no ``vi_temperature`` input.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.deploy.runtime import INPUT_NAMES, TEMPERATURE_INPUT
from vtt_ros.model.encoder import BevEncoder, multi_head_attention
from vtt_ros.model.grid import NUM_ACTIONS
from vtt_ros.model.output import PlannerModel
from vtt_ros.model.synthetic import synthetic_sample
from vtt_ros.model.value_iteration import EXP_FLOOR, NEG_VALUE, SoftValueIteration

OUTPUT_FIELDS = ("waypoints", "controls", "cost_logits", "svf", "value")


def one_hot_taps() -> torch.Tensor:
    """``[9, 1, 3, 3]`` float: tap (a // 3, a % 3) of filter a is 1 (action a = (drow, dcol) + 1)."""
    taps = torch.zeros(NUM_ACTIONS, 1, 3, 3)
    for a in range(NUM_ACTIONS):
        taps[a, 0, a // 3, a % 3] = 1.0
    return taps


class ConvSoftValueIteration(nn.Module):
    """Drop-in for :class:`SoftValueIteration` on a fixed ``h x w`` grid (same maths, conv form, no log_policy).

    forward(reward [B, h, w], goal [B, h, w], start_cell long [B, 2], temperature=1.0)
        -> (None, svf [B, K, h, w], value [B, h, w])

    ``temperature``: a float, or a float tensor (the ``vi_temperature`` graph input when exported), as the
    ``temperature`` argument of ``SoftValueIteration``.
    """

    def __init__(self, horizon: int, goal_miss_value: float, height: int, width: int) -> None:
        super().__init__()
        self.horizon, self.goal_miss_value = horizon, goal_miss_value
        self.height, self.width = height, width
        self.register_buffer("taps", one_hot_taps(), persistent=False)

    def step_policies(self, reward: torch.Tensor, goal: torch.Tensor,
                      temperature: float | torch.Tensor = 1.0) -> tuple[list[tuple[torch.Tensor, torch.Tensor]],
                                                                     torch.Tensor]:
        """Backward soft VI in U = V / tau: ((e^k, z^k) for k = 0 .. K-1, V^0 ``[B, h, w]``).

        pi^k = e^k / z^k with e^k ``[B, 9, h, w]`` = exp(U^{k+1}(T(s, a)) - max_a), z^k ``[B, 1, h, w]`` their sum
        (the division is left to the SVF step, where it touches one plane: pi * P = e * (P / z)).
        """
        inv_tau = 1.0 / temperature
        step_reward = (reward * inv_tau)[:, None]  # r / tau, once
        value = (self.goal_miss_value * (1.0 - goal) * inv_tau)[:, None]  # U^K [B, 1, h, w]
        steps = []
        for _ in range(self.horizon):
            off_grid = F.pad(value, (1, 1, 1, 1), value=NEG_VALUE)  # off-grid moves: value -1e30 (= invalid)
            neighbours = F.conv2d(off_grid, self.taps)  # [B, 9, h, w]; one-hot taps: exact, 0 * -1e30 = 0
            best = F.max_pool2d(off_grid, 3, stride=1)  # = max over the 9 neighbours (one MaxPool node)
            shifted = torch.exp((neighbours - best).clamp(min=EXP_FLOOR))  # off exp's slow path; see EXP_FLOOR
            total = shifted.sum(dim=1, keepdim=True)
            value = (step_reward + best) + torch.log(total)  # U^k = r / tau + logsumexp
            steps.append((shifted, total))
        steps.reverse()
        return steps, (value * temperature)[:, 0]

    def propagate(self, steps: list[tuple[torch.Tensor, torch.Tensor]], start_cell: torch.Tensor) -> torch.Tensor:
        """Forward SVF from ``start_cell`` (long ``[B, 2]``) -> ``[B, K, h, w]``."""
        b, h, w = start_cell.shape[0], self.height, self.width
        flat_index = (start_cell[:, 0] * w + start_cell[:, 1])[:, None]
        cells = torch.arange(h * w, device=start_cell.device)[None]
        occupancy = (cells == flat_index).float().view(b, 1, h, w)
        svf = []
        for shifted, total in steps:
            occupancy = F.conv_transpose2d(shifted * (occupancy / total), self.taps, padding=1)
            svf.append(occupancy)
        return torch.cat(svf, dim=1)

    def forward(self, reward: torch.Tensor, goal: torch.Tensor, start_cell: torch.Tensor,
                temperature: float | torch.Tensor = 1.0) -> tuple[None, torch.Tensor, torch.Tensor]:
        steps, value = self.step_policies(reward.float(), goal.float(), temperature)
        return None, self.propagate(steps, start_cell), value


class _FusedAttention(torch.autograd.Function):
    """``multi_head_attention`` that exports as onnxruntime's ``com.microsoft.MultiHeadAttention`` (one fused CPU
    kernel; paper size, 1 thread: 13 ms vs 19 ms for the MatMul / Softmax / MatMul the exporter writes for SDPA)."""

    @staticmethod
    def forward(ctx: object, query: torch.Tensor, key: torch.Tensor, value: torch.Tensor,  # noqa: ARG004
                heads: int) -> torch.Tensor:
        return multi_head_attention(query, key, value, heads)

    @staticmethod
    def symbolic(g: object, query: object, key: object, value: object, heads: int) -> object:
        out = g.op("com.microsoft::MultiHeadAttention", query, key, value, num_heads_i=heads)
        out.setType(query.type())  # same shape and dtype as the query
        return out


def fused_attention(query: torch.Tensor, key: torch.Tensor, value: torch.Tensor, heads: int) -> torch.Tensor:
    """``[B, N, D]`` q, k, v -> ``[B, N, D]``, as ``multi_head_attention`` (exported as one fused node)."""
    return _FusedAttention.apply(query, key, value, heads)


class ExportGraph(nn.Module):
    """A deep copy of ``model`` whose soft VI is :class:`ConvSoftValueIteration`; forward returns a tuple.

    forward(bev uint8 ``[B, C, H, W]``, states float32 ``[B, S]``, vi_temperature float32 ``[1]`` (optional,
    default 1)) -> tensors in ``output_names(model)`` order. ``input_names`` are the graph's inputs.
    """

    def __init__(self, model: PlannerModel) -> None:
        super().__init__()
        self.model = copy.deepcopy(model).eval()
        planner = getattr(self.model, "planner", None)
        self.vi: ConvSoftValueIteration | None = None
        if planner is not None and isinstance(getattr(planner, "vi", None), SoftValueIteration):
            grid = self.model.cfg.vi_grid
            self.vi = ConvSoftValueIteration(planner.vi.horizon, planner.vi.goal_miss_value, grid.height, grid.width)
            planner.vi = self.vi
        for module in self.model.modules():
            if isinstance(module, BevEncoder):
                module.attention = fused_attention
        self.names = output_names(model)
        self.input_names = INPUT_NAMES + ((TEMPERATURE_INPUT,) if self.vi is not None else ())

    def freeze_pools(self, bev: torch.Tensor, states: torch.Tensor) -> None:
        """Replace every ``AdaptiveAvgPool2d`` by the equal fixed ``AvgPool2d`` for the sizes seen on one frame.

        The tracer cannot export adaptive pooling when the input size is not static (after the VI's ``Pad``).
        """
        sizes: dict[str, tuple[int, int]] = {}
        pools = {name: m for name, m in self.model.named_modules() if isinstance(m, nn.AdaptiveAvgPool2d)}

        def record(name: str) -> object:
            def hook(_module: nn.Module, args: tuple[torch.Tensor, ...]) -> None:
                sizes[name] = tuple(args[0].shape[-2:])
            return hook

        hooks = [m.register_forward_pre_hook(record(name)) for name, m in pools.items()]
        with torch.no_grad():
            self.model(bev, states)
        for hook in hooks:
            hook.remove()
        for name, pool in pools.items():
            fixed = _fixed_pool(sizes[name], pool.output_size)
            parent_name, _, child = name.rpartition(".")
            setattr(self.model.get_submodule(parent_name), child, fixed)

    def forward(self, bev: torch.Tensor, states: torch.Tensor,
                vi_temperature: torch.Tensor | None = None) -> tuple[torch.Tensor, ...]:
        out = self.model(bev, states, 1.0 if vi_temperature is None else vi_temperature)
        return tuple(getattr(out, name) for name in self.names)


def _fixed_pool(in_hw: tuple[int, int], out_size: int | tuple[int, int]) -> nn.AvgPool2d:
    out_hw = (out_size, out_size) if isinstance(out_size, int) else tuple(out_size)
    if any(i % o for i, o in zip(in_hw, out_hw, strict=True)):
        raise ValueError(f"adaptive pool {tuple(in_hw)} -> {out_hw} is not a whole-kernel pool")
    kernel = tuple(i // o for i, o in zip(in_hw, out_hw, strict=True))
    return nn.AvgPool2d(kernel, stride=kernel)


def output_names(model: PlannerModel) -> tuple[str, ...]:
    """The ``PlannerOutput`` fields the model kind fills, in ``OUTPUT_FIELDS`` order."""
    kind = model.cfg.kind
    if kind == "bc":
        return ("waypoints",)
    if kind == "p2t":
        return ("waypoints", "controls", "svf", "value")
    return OUTPUT_FIELDS


def sample_frames(model: PlannerModel, count: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` synthetic (bev uint8 ``[1, C, H, W]``, states float32 ``[1, S]``) frames for the model's geometry."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(count):
        sample = synthetic_sample(model.cfg, rng)
        frames.append((sample["bev"][None], sample["states"][None].astype(np.float32)))
    return frames
