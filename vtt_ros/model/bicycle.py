"""Differentiable kinematic bicycle (rear-axle reference point) in the ego frame (REP 103: x forward, y left).

Per step (paper eq. 5), starting from (0, 0, 0, v0):

    x += v cos(yaw) dt;  y += v sin(yaw) dt;  yaw += v kappa dt;  v = max(v + a dt, 0)

The speed floor uses a straight-through clamp: forward value max(v, 0), gradient of the identity, so a
prediction that brakes below 0 m/s still gets a gradient toward the expert's speed.
"""

from __future__ import annotations

import torch


def bound_controls(raw: torch.Tensor, max_accel_mps2: float, max_curvature_1pm: float) -> torch.Tensor:
    """``raw [..., 2]`` (unbounded) -> (accel_mps2, curvature_1pm) with |a| <= a_max, |kappa| <= kappa_max (tanh)."""
    assert raw.shape[-1] == 2, raw.shape
    bounds = raw.new_tensor([max_accel_mps2, max_curvature_1pm])
    return torch.tanh(raw) * bounds


def _nonneg_straight_through(v: torch.Tensor) -> torch.Tensor:
    return v + (v.clamp(min=0.0) - v).detach()


def rollout(controls: torch.Tensor, speed0_mps: torch.Tensor, dt_s: float) -> torch.Tensor:
    """Integrate controls.

    Args:
        controls: ``[B, T, 2]`` (accel_mps2, curvature_1pm) applied during steps 0..T-1.
        speed0_mps: ``[B]`` initial speed (>= 0).
        dt_s: step length.

    Returns:
        waypoints ``[B, T, 4]`` (x_m, y_m, yaw_rad, v_mps) at t = dt, 2 dt, ..., T dt.
    """
    assert controls.dim() == 3 and controls.shape[-1] == 2, controls.shape
    assert speed0_mps.shape == controls.shape[:1], (speed0_mps.shape, controls.shape)
    b = controls.shape[0]
    x = controls.new_zeros(b)
    y = controls.new_zeros(b)
    yaw = controls.new_zeros(b)
    v = speed0_mps.to(controls.dtype).clamp(min=0.0)
    out = []
    for t in range(controls.shape[1]):
        accel, curvature = controls[:, t, 0], controls[:, t, 1]
        x = x + v * torch.cos(yaw) * dt_s
        y = y + v * torch.sin(yaw) * dt_s
        yaw = yaw + v * curvature * dt_s
        v = _nonneg_straight_through(v + accel * dt_s)
        out.append(torch.stack([x, y, yaw, v], dim=-1))
    return torch.stack(out, dim=1)
