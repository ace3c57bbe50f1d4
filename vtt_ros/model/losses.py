"""Training losses (paper eq. 6-10) for every model kind.

``compute_losses(output, batch, cfg, weights=None)`` returns a dict of scalar tensors: one entry per term and
``'total'`` = sum of weight * term. A term is 0 (and skipped) when its weight is 0 or the model kind lacks the
head it supervises (bc: no grid, no controls, no cost maps; p2t: no cost maps).

Batch keys (B samples, T = cfg.num_waypoints, K = cfg.vi_horizon, (hc, wc) = cfg.cost_grid, see ``targets``):

- ``bev``               ``[B, C, H, W]`` uint8 or float 0..1 (drivable area and obstacles for the aux losses)
- ``expert_waypoints``  ``[B, T, 4]`` float (x_m, y_m, yaw_rad, v_mps), ego frame
- ``waypoint_valid``    ``[B, T]`` bool, optional (default all valid): e.g. the log ended early
- ``expert_controls``   ``[B, T, 2]`` float (accel_mps2, curvature_1pm)        (needed when control_l2 > 0)
- ``grid_cells``        ``[B, K, 2]`` long (row, col) on the VI grid             (needed when policy_nll > 0)
- ``grid_actions``      ``[B, K]`` long in 0..8
- ``grid_valid``        ``[B, K]`` bool
- ``cost_targets``      ``[B, T, hc, wc]`` float 0..1 expert future footprint  (needed when cost_focal > 0)
- ``future_obstacles``  ``[B, T, H, W]`` uint8 / float 0..1, optional: obstacle occupancy at each waypoint time;
                        without it the collision loss uses the BEV's t-0 s obstacle channel for every step.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from vtt_ros.model.config import LossWeights, ModelConfig
from vtt_ros.model.encoder import normalize_bev
from vtt_ros.model.output import PlannerOutput
from vtt_ros.model.raster import footprint_overlap, gaussian_footprint

LOSS_NAMES = ("policy_nll", "state_l1", "control_l2", "control_reg", "cost_focal", "offroad", "collision")


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1.0)


def wrap_angle(angle_rad: torch.Tensor) -> torch.Tensor:
    """Angle difference wrapped to (-pi, pi]."""
    return torch.atan2(torch.sin(angle_rad), torch.cos(angle_rad))


def policy_nll(log_policy: torch.Tensor, cells: torch.Tensor, actions: torch.Tensor,
               valid: torch.Tensor) -> torch.Tensor:
    """Mean -log pi^k(a_k | s_k) over valid expert steps (paper eq. 7, MaxEnt IRL).

    log_policy ``[B, K, 9, h, w]``; cells ``[B, K, 2]`` long; actions ``[B, K]`` long; valid ``[B, K]`` bool.
    """
    b, k, n_actions, h, w = log_policy.shape
    assert cells.shape == (b, k, 2) and actions.shape == (b, k) and valid.shape == (b, k), (
        log_policy.shape, cells.shape, actions.shape, valid.shape)
    rows, cols = cells[..., 0], cells[..., 1]
    in_range = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w) & (actions >= 0) & (actions < n_actions)
    assert bool(in_range.all()), "grid_cells / grid_actions outside the VI grid (see targets.grid_path)"
    index = (actions * h + rows) * w + cols
    picked = log_policy.reshape(b, k, -1).gather(2, index[..., None].long())[..., 0]
    return _masked_mean(-picked, valid)


def state_l1(waypoints: torch.Tensor, expert: torch.Tensor, valid: torch.Tensor,
             component_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)) -> torch.Tensor:
    """Weighted L1 on (x, y, wrapped yaw, v), summed over components, mean over valid steps.

    waypoints, expert ``[B, T, 4]``; valid ``[B, T]``.
    """
    assert waypoints.shape == expert.shape and waypoints.shape[-1] == 4, (waypoints.shape, expert.shape)
    diff = waypoints - expert
    diff = torch.cat([diff[..., :2], wrap_angle(diff[..., 2:3]), diff[..., 3:]], dim=-1).abs()
    return _masked_mean((diff * diff.new_tensor(component_weights)).sum(-1), valid)


def control_l2(controls: torch.Tensor, target: torch.Tensor | None, valid: torch.Tensor,
               bounds: tuple[float, float]) -> torch.Tensor:
    """Squared error of (accel, curvature), each divided by its bound, summed; mean over valid steps.

    controls ``[B, T, 2]``; target ``[B, T, 2]`` or None (then the regulariser |u|^2 of paper eq. 8).
    """
    assert controls.dim() == 3 and controls.shape[-1] == 2, controls.shape
    error = controls if target is None else controls - target
    return _masked_mean((error / error.new_tensor(bounds)).square().sum(-1), valid)


def focal_loss(logits: torch.Tensor, target: torch.Tensor, valid: torch.Tensor, alpha: float = 0.25,
               gamma: float = 2.0) -> torch.Tensor:
    """Sigmoid focal loss (Lin et al.) of cost maps, summed over pixels and divided by the number of target
    pixels (at least 1), averaged over valid (sample, step) maps. logits, target ``[B, T, h, w]``; valid ``[B, T]``.
    """
    assert logits.shape == target.shape and valid.shape == logits.shape[:2], (logits.shape, target.shape)
    target = target.to(logits.dtype)
    prob = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    p_t = prob * target + (1.0 - prob) * (1.0 - target)
    alpha_t = alpha * target + (1.0 - alpha) * (1.0 - target)
    per_map = (alpha_t * (1.0 - p_t).pow(gamma) * ce).sum(dim=(-2, -1)) / target.sum(dim=(-2, -1)).clamp(min=1.0)
    return _masked_mean(per_map, valid)


def _aux_masks(batch: dict[str, torch.Tensor], cfg: ModelConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """(non-drivable ``[B, 1, h, w]``, obstacles ``[B, T or 1, h, w]``) on ``cfg.aux_grid``, values 0..1."""
    bev = normalize_bev(batch["bev"])
    s = cfg.aux_raster_stride
    drivable = bev[:, cfg.drivable_channel:cfg.drivable_channel + 1]
    obstacles = normalize_bev(batch["future_obstacles"]) if "future_obstacles" in batch else \
        bev[:, cfg.obstacle_channel:cfg.obstacle_channel + 1]
    if s > 1:
        drivable, obstacles = F.avg_pool2d(drivable, s), F.avg_pool2d(obstacles, s)
    return 1.0 - drivable, obstacles


def compute_losses(output: PlannerOutput, batch: dict[str, torch.Tensor], cfg: ModelConfig,
                   weights: LossWeights | None = None) -> dict[str, torch.Tensor]:
    """All loss terms and ``'total'`` (see the module docstring for the batch keys). ``weights`` defaults to
    ``cfg.loss``."""
    w = cfg.loss if weights is None else weights
    waypoints = output.waypoints
    b, t, _ = waypoints.shape
    expert = batch["expert_waypoints"].to(waypoints.dtype)
    assert expert.shape == (b, t, 4), f"expert_waypoints {tuple(expert.shape)}, expected {(b, t, 4)}"
    valid = batch.get("waypoint_valid", torch.ones(b, t, dtype=torch.bool, device=waypoints.device)).bool()
    zero = waypoints.new_zeros(())
    losses = dict.fromkeys(LOSS_NAMES, zero)
    bounds = (cfg.max_accel_mps2, cfg.max_curvature_1pm)

    if w.policy_nll > 0 and output.log_policy is not None:
        losses["policy_nll"] = policy_nll(output.log_policy, batch["grid_cells"], batch["grid_actions"],
                                          batch["grid_valid"].bool())
    if w.state_l1 > 0:
        losses["state_l1"] = state_l1(waypoints, expert, valid, w.state_weights)
    if w.control_l2 > 0 and output.controls is not None:
        losses["control_l2"] = control_l2(output.controls, batch["expert_controls"].to(waypoints.dtype), valid,
                                          bounds)
    if w.control_reg > 0 and output.controls is not None:
        losses["control_reg"] = control_l2(output.controls, None, valid, bounds)
    if w.cost_focal > 0 and output.cost_logits is not None:
        losses["cost_focal"] = focal_loss(output.cost_logits, batch["cost_targets"], valid, w.focal_alpha,
                                          w.focal_gamma)
    if w.offroad > 0 or w.collision > 0:
        footprint = gaussian_footprint(waypoints, cfg.aux_grid, cfg.vehicle_length_m, cfg.vehicle_width_m,
                                       cfg.rear_overhang_m, cfg.footprint_sigma_scale)
        off_road, obstacles = _aux_masks(batch, cfg)
        if w.offroad > 0:
            losses["offroad"] = _masked_mean(footprint_overlap(footprint, off_road.to(footprint.dtype)), valid)
        if w.collision > 0:
            losses["collision"] = _masked_mean(footprint_overlap(footprint, obstacles.to(footprint.dtype)), valid)

    total = zero
    for name in LOSS_NAMES:
        weight = getattr(w, name)
        if weight > 0:
            assert math.isfinite(weight)
            total = total + weight * losses[name]
    losses["total"] = total
    return losses
