"""Resample a planned :class:`~vtt_ros.scene.Trajectory` (``map`` frame) onto the MPC time grid.

The MPC grid is ``now + k * dt_s`` for ``k = 0..N``. The trajectory's samples are at ``stamp_ns + t_s[i]``
(VTT: every 0.5 s), so the grid may start before the first sample (a plan stamped in the future, or a plan
whose first pose is 0.5 s after the plan time) or run past the last one (an old plan). Outside the samples the
reference is extrapolated at constant speed along the end yaw, so it stays continuous; the caller decides
staleness (see :attr:`Reference.beyond_end_s`).

Positions are interpolated with a cubic Hermite spline whose tangents are ``speed * (cos yaw, sin yaw)``; yaw
(unwrapped) and speed linearly. The reference inputs (accel, steering) come from finite differences of speed and
yaw along the grid, so the linearisation point is close to dynamically consistent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.control.bicycle import steering_from_curvature
from vtt_ros.scene import Trajectory
from vtt_ros.units import NS_PER_S

MIN_ARC_M = 1e-3  # below this step length the reference curvature is taken as 0


@dataclass
class Reference:
    """Reference on the MPC grid. ``t_s [N+1]`` s from now; ``states [N+1, 4]`` (x, y, yaw unwrapped, v);
    ``inputs [N, 2]`` (accel m/s^2, steering rad); ``beyond_end_s``: how far the grid runs past the last sample."""

    t_s: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    beyond_end_s: float

    @property
    def horizon_steps(self) -> int:
        return len(self.inputs)


def resample(traj: Trajectory, now_ns: int, dt_s: float, horizon_steps: int, wheelbase_m: float,
             max_steer_rad: float) -> Reference:
    """Reference for ``now_ns + k * dt_s``, ``k = 0..horizon_steps`` (see the module docstring)."""
    if len(traj) < 2:
        raise ValueError(f"reference needs at least 2 trajectory samples, got {len(traj)}")
    t_rel = np.arange(horizon_steps + 1) * dt_s
    t_query = (now_ns - traj.stamp_ns) / NS_PER_S + t_rel  # on the trajectory's own time axis
    yaw_unwrapped = np.unwrap(traj.yaw_rad)
    xy = _interpolate_xy(traj.t_s, traj.xy_m, yaw_unwrapped, traj.speed_mps, t_query)
    yaw = np.interp(t_query, traj.t_s, yaw_unwrapped)
    speed = np.maximum(np.interp(t_query, traj.t_s, traj.speed_mps), 0.0)
    states = np.column_stack([xy, yaw, speed])
    inputs = reference_inputs(states, dt_s, wheelbase_m, max_steer_rad)
    return Reference(t_rel, states, inputs, float(t_query[-1] - traj.t_s[-1]))


def reference_inputs(states: np.ndarray, dt_s: float, wheelbase_m: float, max_steer_rad: float) -> np.ndarray:
    """Accel and steering that move ``states [N+1, 4]`` along themselves -> ``[N, 2]``."""
    accel = np.diff(states[:, 3]) / dt_s
    arc_m = np.hypot(*np.diff(states[:, :2], axis=0).T)
    dyaw = np.diff(states[:, 2])
    curvature = np.where(arc_m > MIN_ARC_M, dyaw / np.maximum(arc_m, MIN_ARC_M), 0.0)
    steer = np.clip(steering_from_curvature(curvature, wheelbase_m), -max_steer_rad, max_steer_rad)
    return np.column_stack([accel, steer])


def _interpolate_xy(t_s: np.ndarray, xy_m: np.ndarray, yaw_rad: np.ndarray, speed_mps: np.ndarray,
                    t_query: np.ndarray) -> np.ndarray:
    """Cubic Hermite positions at ``t_query [M]`` inside ``t_s``, constant-velocity extrapolation outside."""
    tangents = speed_mps[:, None] * np.column_stack([np.cos(yaw_rad), np.sin(yaw_rad)])  # [S, 2] m/s
    i = np.clip(np.searchsorted(t_s, t_query, side="right") - 1, 0, len(t_s) - 2)
    h = t_s[i + 1] - t_s[i]
    s = np.clip((t_query - t_s[i]) / h, 0.0, 1.0)[:, None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    out = h00 * xy_m[i] + h10 * h[:, None] * tangents[i] + h01 * xy_m[i + 1] + h11 * h[:, None] * tangents[i + 1]
    before, after = t_query < t_s[0], t_query > t_s[-1]
    out[before] = xy_m[0] + (t_query[before] - t_s[0])[:, None] * tangents[0]
    out[after] = xy_m[-1] + (t_query[after] - t_s[-1])[:, None] * tangents[-1]
    return out
