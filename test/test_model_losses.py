"""Each loss term, the Gaussian footprint raster, and compute_losses' total / skipping rules."""

from __future__ import annotations

import math

import pytest
import torch

from vtt_ros.model import LOSS_NAMES, PlannerOutput, compute_losses, preset
from vtt_ros.model.losses import control_l2, focal_loss, policy_nll, state_l1
from vtt_ros.model.raster import footprint_overlap, gaussian_footprint
from vtt_ros.model.synthetic import synthetic_batch

CFG = preset("tiny")


pytestmark = pytest.mark.usefixtures("single_torch_thread")


def test_policy_nll_picks_the_expert_actions():
    torch.manual_seed(0)
    log_policy = torch.log_softmax(torch.randn(2, 3, 9, 4, 5), dim=2)
    cells = torch.tensor([[[1, 2], [0, 3], [3, 4]], [[2, 2], [2, 2], [0, 0]]])
    actions = torch.tensor([[1, 5, 8], [4, 0, 7]])
    valid = torch.tensor([[True, True, False], [True, False, False]])
    expected = -(log_policy[0, 0, 1, 1, 2] + log_policy[0, 1, 5, 0, 3] + log_policy[1, 0, 4, 2, 2]) / 3
    assert policy_nll(log_policy, cells, actions, valid) == pytest.approx(float(expected), abs=1e-6)
    assert policy_nll(log_policy, cells, actions, torch.zeros(2, 3, dtype=torch.bool)) == 0.0
    certain = torch.full((1, 1, 9, 4, 5), -1e30)
    certain[0, 0, 1] = 0.0
    assert policy_nll(certain, cells[:1, :1], actions[:1, :1], valid[:1, :1]) == 0.0


def test_state_l1_exact_zero_wraps_yaw_and_weights_components():
    wp = torch.tensor([[[1.0, 2.0, 0.1, 5.0]]])
    assert state_l1(wp, wp.clone(), torch.ones(1, 1, dtype=torch.bool)) == 0.0
    wrapped = wp.clone()
    wrapped[..., 2] += 2 * math.pi
    assert state_l1(wp, wrapped, torch.ones(1, 1, dtype=torch.bool)) == pytest.approx(0.0, abs=1e-5)
    other = wp + torch.tensor([1.0, -2.0, 0.5, 3.0])
    assert state_l1(wp, other, torch.ones(1, 1, dtype=torch.bool)) == pytest.approx(6.5)
    assert state_l1(wp, other, torch.ones(1, 1, dtype=torch.bool), (1, 1, 0, 0)) == pytest.approx(3.0)


def test_control_l2_normalised_by_bounds_and_regulariser():
    pred = torch.tensor([[[2.0, 0.1], [0.0, 0.0]]])
    target = torch.tensor([[[0.0, 0.0], [0.0, 0.0]]])
    valid = torch.tensor([[True, False]])
    assert control_l2(pred, target, valid, (4.0, 0.2)) == pytest.approx(0.25 + 0.25)
    assert control_l2(pred, None, valid, (4.0, 0.2)) == pytest.approx(0.5)
    assert control_l2(pred, pred.clone(), valid, (4.0, 0.2)) == 0.0


def test_focal_loss_rewards_correct_maps_and_reduces_to_bce():
    target = torch.zeros(1, 2, 6, 6)
    target[0, :, 2, 3] = 1.0
    good = torch.where(target > 0, 6.0, -6.0)
    valid = torch.ones(1, 2, dtype=torch.bool)
    assert focal_loss(good, target, valid) < 0.01 * focal_loss(-good, target, valid)
    logits = torch.randn(1, 2, 6, 6)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="sum") / 2
    assert focal_loss(logits, target, valid, alpha=0.5, gamma=0.0) == pytest.approx(0.5 * float(bce), rel=1e-5)
    assert focal_loss(logits, target, torch.zeros(1, 2, dtype=torch.bool)) == 0.0


def _road_bev(cfg):
    bev = torch.zeros(1, cfg.in_channels, cfg.bev_height_px, cfg.bev_width_px)
    bev[:, cfg.drivable_channel, :, 58:71] = 1.0  # 10 m wide road straight ahead (y in -5.2 .. +4.8 m)
    return bev


def test_gaussian_footprint_peaks_at_box_centre_and_is_rotated():
    grid = CFG.aux_grid
    wp = torch.tensor([[[10.0, 0.0, 0.0, 5.0], [10.0, 0.0, math.pi / 2, 5.0]]])
    fp = gaussian_footprint(wp, grid, 4.8, 1.9, 1.0)
    assert fp.shape == (1, 2, grid.height, grid.width) and fp.max() <= 1.0
    r, c = grid.ego_to_cell(torch.tensor([11.4]).numpy(), torch.tensor([0.0]).numpy())
    assert fp[0, 0].argmax() == r[0] * grid.width + c[0]
    rows = torch.arange(grid.height, dtype=torch.float32).view(-1, 1)
    cols = torch.arange(grid.width, dtype=torch.float32).view(1, -1)

    def spread(m):  # weighted variance along rows and along columns
        m = m / m.sum()
        mr, mc = (m * rows).sum(), (m * cols).sum()
        return float((m * (rows - mr) ** 2).sum()), float((m * (cols - mc) ** 2).sum())

    var_r0, var_c0 = spread(fp[0, 0])
    var_r1, var_c1 = spread(fp[0, 1])
    assert var_r0 > 1.5 * var_c0  # heading up (forward): long along the rows
    assert var_c1 > 1.5 * var_r1  # heading left: long along the columns
    assert var_r0 == pytest.approx(var_c1, rel=0.05)


def test_offroad_loss_is_low_on_the_road_high_off_it_and_its_gradient_points_back():
    batch = {"bev": _road_bev(CFG)}
    cfg = preset("tiny", loss={"policy_nll": 0, "state_l1": 0, "control_l2": 0, "cost_focal": 0, "collision": 0})
    on = torch.tensor([[[10.0, 0.0, 0.0, 5.0]] * 12])
    off = torch.tensor([[[10.0, 15.0, 0.0, 5.0]] * 12])
    batch["expert_waypoints"] = on.clone()
    loss_on = compute_losses(PlannerOutput(waypoints=on), batch, cfg)["offroad"]
    assert loss_on < 0.05
    assert compute_losses(PlannerOutput(waypoints=off), batch, cfg)["offroad"] > 0.95
    edge = torch.tensor([[[10.0, 5.6, 0.0, 5.0]] * 12], requires_grad=True)  # road edge at y = 5.2 m
    loss = compute_losses(PlannerOutput(waypoints=edge), batch, cfg)["total"]
    assert 0.2 < loss < 0.8
    loss.backward()
    assert (edge.grad[..., 1] > 0).all()  # increasing y (further left, off the road) increases the loss


def test_collision_loss_uses_future_obstacles_per_step_or_the_current_channel():
    cfg = preset("tiny", loss={"policy_nll": 0, "state_l1": 0, "control_l2": 0, "cost_focal": 0, "offroad": 0})
    wp = torch.tensor([[[8.0 * (t + 1) * 0.5, 0.0, 0.0, 8.0] for t in range(12)]])
    future = torch.zeros(1, 12, 128, 128)
    future[0, 5, 50:66, 54:74] = 1.0  # x = 19.2 .. 32 m: covers the box at t = 3 s (axle at x = 24 m)
    batch = {"bev": _road_bev(cfg), "expert_waypoints": wp, "future_obstacles": future}
    out = PlannerOutput(waypoints=wp)
    per_step_total = compute_losses(out, batch, cfg)["collision"]
    fp = gaussian_footprint(wp, cfg.aux_grid, 4.8, 1.9, 1.0)
    masks = torch.nn.functional.avg_pool2d(future, 2)
    overlap = footprint_overlap(fp, masks)
    assert overlap[0, 5] > 0.9 and overlap[0, 0] < 0.01
    assert per_step_total == pytest.approx(float(overlap.mean()), rel=1e-5)
    del batch["future_obstacles"]
    batch["bev"][:, cfg.obstacle_channel, 50:66, 54:74] = 1.0  # fallback: the t-0 s channel for every step
    assert compute_losses(out, batch, cfg)["collision"] > per_step_total


def test_total_is_weighted_sum_and_missing_heads_are_skipped():
    cfg = preset("tiny", loss={"control_reg": 0.3, "offroad": 2.0})
    batch = synthetic_batch(cfg, 2)
    torch.manual_seed(0)
    t, k, hc = cfg.num_waypoints, cfg.vi_horizon, cfg.cost_grid.height
    h = cfg.vi_grid.height
    full = PlannerOutput(waypoints=batch["expert_waypoints"] + torch.randn(2, t, 4),
                         controls=torch.randn(2, t, 2) * 0.1, cost_logits=torch.randn(2, t, hc, hc),
                         log_policy=torch.log_softmax(torch.randn(2, k, 9, h, h), dim=2))
    losses = compute_losses(full, batch, cfg)
    assert set(losses) == {*LOSS_NAMES, "total"}
    assert all(losses[name] > 0 for name in LOSS_NAMES)
    expected = sum(getattr(cfg.loss, name) * losses[name] for name in LOSS_NAMES)
    assert losses["total"] == pytest.approx(float(expected), rel=1e-6)
    bc_like = compute_losses(PlannerOutput(waypoints=full.waypoints), batch, cfg)
    for name in ("policy_nll", "control_l2", "control_reg", "cost_focal"):
        assert bc_like[name] == 0.0
    assert bc_like["state_l1"] == losses["state_l1"]
    del batch["grid_actions"]
    with pytest.raises(KeyError):
        compute_losses(full, batch, cfg)
