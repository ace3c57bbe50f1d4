"""Perturbation augmentation (ChauffeurNet / nuPlan style): shift and rotate the ego, re-draw the BEV around the
perturbed pose, and use a feasible recovery trajectory that rejoins the expert path as the target (ROS-free).

The recovery is the closest kinematically feasible trajectory (OSQP, :func:`vtt_ros.traj.feasible_trajectory`,
|kappa| <= 0.2 1/m, |a| <= 4 m/s^2) to a reference that starts at the perturbed pose along its heading and
blends linearly into the expert's future positions within ``rejoin_s``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from vtt_ros.bev.rasterizer import BevRasterizer, BevScene
from vtt_ros.geometry import ego_to_world, world_to_ego, wrap_angle
from vtt_ros.scene import EgoState
from vtt_ros.traj.feasible import FeasibilityLimits, feasible_trajectory, measure_motion
from vtt_ros.units import NS_PER_S


@dataclass
class Augmentation:
    """How often and how much to perturb."""

    probability: float = 0.5
    max_lateral_m: float = 1.5
    max_longitudinal_m: float = 1.0
    max_yaw_rad: float = 0.25
    rejoin_s: float = 3.0
    min_speed_mps: float = 3.0  # a (nearly) standing car is not perturbed: too slow to recover in rejoin_s
    limits: FeasibilityLimits = field(default_factory=FeasibilityLimits)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))


def perturb_pose(ego: EgoState, aug: Augmentation) -> EgoState:
    """The ego moved by a random offset in its own frame and turned by a random yaw."""
    dx = aug.rng.uniform(-aug.max_longitudinal_m, aug.max_longitudinal_m)
    dy = aug.rng.uniform(-aug.max_lateral_m, aug.max_lateral_m)
    dyaw = aug.rng.uniform(-aug.max_yaw_rad, aug.max_yaw_rad)
    x_m, y_m = ego_to_world(np.array([[dx, dy]]), ego.x_m, ego.y_m, ego.yaw_rad)[0]
    return dataclasses.replace(ego, x_m=x_m, y_m=y_m, yaw_rad=ego.yaw_rad + dyaw)


def recovery_trajectory(start: EgoState, expert_xy_m: np.ndarray, expert_speed_mps: np.ndarray, dt_s: float,
                        aug: Augmentation) -> np.ndarray | None:
    """Feasible recovery in the perturbed ego frame, ``[T, 4]`` (x, y, yaw, v) at dt*(k+1), or None if the
    solver's answer violates the bounds.

    Args:
        expert_xy_m: ``[T, 2]`` expert positions (map) at dt*(k+1); expert_speed_mps: ``[T]``.
    """
    steps = len(expert_xy_m)
    t = dt_s * np.arange(0, steps + 1)
    heading = np.array([np.cos(start.yaw_rad), np.sin(start.yaw_rad)])
    straight = np.array([start.x_m, start.y_m]) + np.outer(start.speed_mps * t, heading)
    expert = np.vstack([[start.x_m, start.y_m], expert_xy_m])
    blend = np.minimum(1.0, t / aug.rejoin_s)[:, None]
    ref = (1 - blend) * straight + blend * expert
    speed = np.concatenate([[start.speed_mps], expert_speed_mps])
    try:
        traj = feasible_trajectory(ref, dt_s, speed, aug.limits, pin_start=True)
    except ValueError:
        return None
    # measured from the perturbed pose itself: the smoother pins the start position, not the start heading
    yaw = np.concatenate([[start.yaw_rad], traj.yaw_rad[1:]])
    peaks = measure_motion(traj.x_m, traj.y_m, yaw, dt_s).max_abs()
    if peaks["accel_mps2"] > aug.limits.max_accel_mps2 * 1.05 or \
            peaks["curvature_1pm"] > aug.limits.max_curvature_1pm * 1.05:
        return None
    local = world_to_ego(traj.xy[1:], start)
    rel_yaw = wrap_angle(traj.yaw_rad[1:] - start.yaw_rad)
    return np.column_stack([local, rel_yaw, traj.speed_mps[1:]]).astype(np.float32)


def perturb_sample(scene: BevScene, ego_log: list[EgoState], spec: object, aug: Augmentation,
                   rasterizer: BevRasterizer) -> tuple[EgoState, np.ndarray, np.ndarray] | None:
    """A perturbed copy of one sample: (perturbed ego, its raster, its recovery target) or None."""
    now = scene.ego
    if now.speed_mps < aug.min_speed_mps:
        return None
    stamps = np.array([e.stamp_ns for e in ego_log], dtype=np.int64)
    times = now.stamp_ns + (np.arange(1, spec.horizon_steps + 1) * spec.dt_s * NS_PER_S).astype(np.int64)
    if times[-1] > stamps[-1]:
        return None
    xy = np.stack([np.interp(times, stamps, [e.x_m for e in ego_log]),
                   np.interp(times, stamps, [e.y_m for e in ego_log])], axis=1)
    speed = np.interp(times, stamps, [e.speed_mps for e in ego_log])
    start = perturb_pose(now, aug)
    target = recovery_trajectory(start, xy, speed, spec.dt_s, aug)
    if target is None:
        return None
    raster = rasterizer.rasterize(dataclasses.replace(scene, ego=start))
    return start, raster, target
