"""Export-friendly view of a planner model: the same weights, soft VI / SVF rewritten with fixed convolutions.

The training implementation (:mod:`vtt_ros.model.value_iteration`) gathers the 9 neighbour values with
``F.unfold`` and scatters the SVF with ``F.fold``. ONNX has no ``fold`` before opset 18 and onnxruntime runs
``Col2Im`` slowly, so for deployment both become one fixed one-hot 3x3 convolution each:

- neighbour values ``V(T(s, a))`` = ``conv2d(pad(V [B, 1, h, w]), E [9, 1, 3, 3])`` with
  ``E[a, 0, a // 3, a % 3] = 1`` (what ``unfold`` gathers);
- SVF step ``P'(s') = sum_{s, a: T(s, a) = s'} pi(a|s) P(s)`` = ``conv_transpose2d(pi * P, E, padding=1)``
  (the adjoint, identical to ``fold`` + crop).

Invalid moves: the value map is padded with ``NEG_VALUE`` (not 0) before the tap convolution, so an off-grid
neighbour's Q is ``r + NEG_VALUE`` = ``NEG_VALUE`` in float32, exactly what ``masked_fill`` gives, with no mask
constant in the graph; ``logsumexp`` is the max-shifted form (the stay action is always valid, max is finite).
The policy of each step is used by the SVF pass and never stacked into ``[B, K, 9, h, w]``: the deployed graph
does not output ``log_policy`` (the training loss needs it, the planner does not).

``ExportGraph(model)(bev uint8 [B, C, H, W], states float32 [B, S])`` returns the tuple named by
``output_names(model)``: waypoints ``[B, T, 4]``, controls ``[B, T, 2]``, cost_logits ``[B, T, hc, wc]``,
svf ``[B, K, h, w]``, value ``[B, h, w]`` (the heads a model kind has).
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import nn

from vtt_ros.model.grid import NUM_ACTIONS
from vtt_ros.model.output import PlannerModel
from vtt_ros.model.value_iteration import NEG_VALUE, SoftValueIteration

OUTPUT_FIELDS = ("waypoints", "controls", "cost_logits", "svf", "value")


def one_hot_taps() -> torch.Tensor:
    """``[9, 1, 3, 3]`` float: tap (a // 3, a % 3) of filter a is 1 (action a = (drow, dcol) + 1)."""
    taps = torch.zeros(NUM_ACTIONS, 1, 3, 3)
    for a in range(NUM_ACTIONS):
        taps[a, 0, a // 3, a % 3] = 1.0
    return taps


class ConvSoftValueIteration(nn.Module):
    """Drop-in for :class:`SoftValueIteration` on a fixed ``h x w`` grid (same maths, conv form, no log_policy).

    forward(reward [B, h, w], goal [B, h, w], start_cell long [B, 2]) -> (None, svf [B, K, h, w], value [B, h, w])
    """

    def __init__(self, horizon: int, goal_miss_value: float, height: int, width: int) -> None:
        super().__init__()
        self.horizon, self.goal_miss_value = horizon, goal_miss_value
        self.height, self.width = height, width
        self.register_buffer("taps", one_hot_taps(), persistent=False)

    def step_policies(self, reward: torch.Tensor, goal: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """Backward soft VI: (pi^0 .. pi^{K-1}, each ``[B, 9, h, w]`` probabilities; V^0 ``[B, h, w]``)."""
        value = (self.goal_miss_value * (1.0 - goal))[:, None]  # [B, 1, h, w]
        reward = reward[:, None]
        policies = []
        for _ in range(self.horizon):
            off_grid = F.pad(value, (1, 1, 1, 1), value=NEG_VALUE)  # off-grid moves: value -1e30 (= invalid)
            q = reward + F.conv2d(off_grid, self.taps)  # [B, 9, h, w]; one-hot taps: exact, 0 * -1e30 = 0
            q_max = q.amax(dim=1, keepdim=True)
            shifted = torch.exp(q - q_max)
            total = shifted.sum(dim=1, keepdim=True)
            value = q_max + torch.log(total)
            policies.append(shifted / total)
        policies.reverse()
        return policies, value[:, 0]

    def propagate(self, policies: list[torch.Tensor], start_cell: torch.Tensor) -> torch.Tensor:
        """Forward SVF from ``start_cell`` (long ``[B, 2]``) -> ``[B, K, h, w]``."""
        b, h, w = start_cell.shape[0], self.height, self.width
        flat_index = (start_cell[:, 0] * w + start_cell[:, 1])[:, None]
        cells = torch.arange(h * w, device=start_cell.device)[None]
        occupancy = (cells == flat_index).float().view(b, 1, h, w)
        svf = []
        for policy in policies:
            occupancy = F.conv_transpose2d(policy * occupancy, self.taps, padding=1)
            svf.append(occupancy)
        return torch.cat(svf, dim=1)

    def forward(self, reward: torch.Tensor, goal: torch.Tensor,
                start_cell: torch.Tensor) -> tuple[None, torch.Tensor, torch.Tensor]:
        policies, value = self.step_policies(reward.float(), goal.float())
        return None, self.propagate(policies, start_cell), value


class ExportGraph(nn.Module):
    """A deep copy of ``model`` whose soft VI is :class:`ConvSoftValueIteration`; forward returns a tuple.

    forward(bev uint8 ``[B, C, H, W]``, states float32 ``[B, S]``) -> tensors in ``output_names(model)`` order.
    """

    def __init__(self, model: PlannerModel) -> None:
        super().__init__()
        self.model = copy.deepcopy(model).eval()
        planner = getattr(self.model, "planner", None)
        if planner is not None and isinstance(getattr(planner, "vi", None), SoftValueIteration):
            grid = self.model.cfg.vi_grid
            planner.vi = ConvSoftValueIteration(planner.vi.horizon, planner.vi.goal_miss_value,
                                                grid.height, grid.width)
        self.names = output_names(model)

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

    def forward(self, bev: torch.Tensor, states: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(bev, states)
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
