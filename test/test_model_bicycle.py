"""Kinematic bicycle rollout, control bounds, and expert-control inversion."""

from __future__ import annotations

import math

import numpy as np
import torch

from vtt_ros.model.bicycle import bound_controls, rollout
from vtt_ros.model.targets import expert_controls


def test_constant_velocity_straight_line():
    wp = rollout(torch.zeros(1, 12, 2), torch.tensor([10.0]), 0.5)
    assert wp.shape == (1, 12, 4)
    assert torch.allclose(wp[0, :, 0], torch.arange(1, 13) * 5.0)
    assert torch.allclose(wp[0, :, 1:3], torch.zeros(12, 2)) and torch.allclose(wp[0, :, 3], torch.full((12,), 10.0))


def test_constant_curvature_stays_near_circle_and_turns_left():
    kappa, v = 0.05, 5.0
    wp = rollout(torch.tensor([[[0.0, kappa]] * 12]), torch.tensor([v]), 0.5)
    radius = 1.0 / kappa
    dist_to_centre = torch.hypot(wp[0, :, 0], wp[0, :, 1] - radius)
    assert (dist_to_centre - radius).abs().max() < 1.5  # forward Euler (paper eq. 5) drifts outward (~6 %)
    assert (wp[0, 1:, 1] > 0).all() and wp[0, -1, 2] == torch.tensor(12 * v * kappa * 0.5)  # y lags one step


def test_speed_never_negative_but_gradient_survives_the_floor():
    accel = torch.full((1, 12, 1), -4.0, requires_grad=True)
    controls = torch.cat([accel, torch.zeros(1, 12, 1)], dim=-1)
    wp = rollout(controls, torch.tensor([3.0]), 0.5)
    assert (wp[..., 3] >= 0).all() and wp[0, -1, 3] == 0.0
    assert wp[0, -1, 0] > 0 and wp[0, -1, 0] < 3.0  # stopped after ~0.75 s
    wp[0, -1, 3].backward()
    assert accel.grad[0, -1, 0] > 0  # straight-through: braking less raises the final speed


def test_bounds_are_respected():
    controls = bound_controls(torch.tensor([[[100.0, -100.0], [0.0, 0.0]]]), 4.0, 0.2)
    assert torch.allclose(controls[0, 0], torch.tensor([4.0, -0.2])) and (controls[0, 1] == 0).all()


def test_expert_controls_invert_the_rollout():
    rng = np.random.default_rng(0)
    true = np.stack([rng.uniform(-2, 2, 12), rng.uniform(-0.05, 0.05, 12)], axis=-1).astype(np.float32)
    wp = rollout(torch.as_tensor(true)[None], torch.tensor([8.0]), 0.5)[0].numpy()
    recovered = expert_controls(wp, 8.0, 0.5, 4.0, 0.2)
    assert recovered.shape == (12, 2) and np.allclose(recovered, true, atol=1e-4)
    again = rollout(torch.as_tensor(recovered)[None], torch.tensor([8.0]), 0.5)[0].numpy()
    assert np.abs(again - wp).max() < 1e-3


def test_expert_controls_clip_and_handle_standstill():
    wp = np.zeros((12, 4), dtype=np.float32)
    wp[:, 2] = math.pi / 2  # turns 90 deg in the first step, then stands still
    controls = expert_controls(wp, 10.0, 0.5, 4.0, 0.2)
    assert controls[0, 0] == -4.0  # -20 m/s^2 clipped to the bound
    assert controls[0, 1] == np.float32(0.2)  # 1.57 rad / (10 m/s * 0.5 s) = 0.31 1/m clipped
    assert (controls[1:] == 0).all()  # at rest: no accel, curvature undefined -> 0
