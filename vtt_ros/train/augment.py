"""Perturbation augmentation (ChauffeurNet / nuPlan style), ROS-free.

Pose perturbation: shift and rotate the ego, re-draw the BEV around the perturbed pose, and use a feasible
recovery trajectory that rejoins the expert path as the target. The recovery is the closest kinematically feasible
trajectory (OSQP, :func:`vtt_ros.traj.feasible_trajectory`, |kappa| <= 0.2 1/m, |a| <= 4 m/s^2) to a reference
that starts at the perturbed pose along its heading and blends linearly into the expert's future positions within
``rejoin_s``.

Speed perturbation (the longitudinal counterpart): the same pose and BEV, the ego slower than the expert was
(a random fraction of its speed, down to standing), and as the target the expert's own path driven with a speed
that accelerates back to the expert's speed (``slow_recovery_accel_mps2``) and never exceeds it at the same time,
so the target stays behind the expert along its path. Why: a network trained on the expert's states only has never
seen the ego slower than the traffic allows; in closed loop its plans then keep the ego creeping at the speed it
has (issue 14: the vtt backend at 0.1-0.5 m/s for 15 s behind a lead that had left). Copies are made only where
the expert keeps moving through the horizon: where it stops, the time-capped target would stop short of the
expert's stopping point and teach stopping early.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from vtt_ros.bev.rasterizer import BevRasterizer, BevScene
from vtt_ros.geometry import ego_to_world, world_to_ego, wrap_angle
from vtt_ros.scene import EgoState
from vtt_ros.traj.feasible import FeasibilityLimits, KinematicTrajectory, feasible_trajectory, measure_motion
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
    slow_probability: float = 0.0  # chance of a slowed copy per sample (0: none, the caches before issue 14's)
    slow_max_ratio: float = 0.7  # the slowed speed: uniform in [0, this] x the expert's speed now
    slow_min_expert_mps: float = 1.0  # the expert must move now and through the whole horizon
    slow_recovery_accel_mps2: float = 2.0  # how the target speeds up again (a comfortable start, under |a| <= 4)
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
    return _checked_target(traj, start, dt_s, aug)


def _checked_target(traj: KinematicTrajectory, start: EgoState, dt_s: float, aug: Augmentation,
                    min_step_m: float = 0.05) -> np.ndarray | None:
    """The smoothed trajectory as a target ``[T, 4]`` in ``start``'s frame (without its first, pinned sample),
    or None when it breaks the acceleration or curvature bound (curvature over steps of >= ``min_step_m``)."""
    # measured from the start pose itself: the smoother pins the start position, not the start heading
    yaw = np.concatenate([[start.yaw_rad], traj.yaw_rad[1:]])
    peaks = measure_motion(traj.x_m, traj.y_m, yaw, dt_s, min_step_m=min_step_m).max_abs()
    if peaks["accel_mps2"] > aug.limits.max_accel_mps2 * 1.05 or \
            peaks["curvature_1pm"] > aug.limits.max_curvature_1pm * 1.05:
        return None
    local = world_to_ego(traj.xy[1:], start)
    rel_yaw = wrap_angle(traj.yaw_rad[1:] - start.yaw_rad)
    return np.column_stack([local, rel_yaw, traj.speed_mps[1:]]).astype(np.float32)


def _expert_future(now: EgoState, ego_log: list[EgoState], spec: object,
                   min_speed_mps: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The expert's positions ``[T, 2]`` (map) and speeds ``[T]`` at dt*(k+1) after ``now``; None when the ego is
    slower than ``min_speed_mps`` now or the log ends within the horizon."""
    if now.speed_mps < min_speed_mps:
        return None
    stamps = np.array([e.stamp_ns for e in ego_log], dtype=np.int64)
    times = now.stamp_ns + (np.arange(1, spec.horizon_steps + 1) * spec.dt_s * NS_PER_S).astype(np.int64)
    if times[-1] > stamps[-1]:
        return None
    xy = np.stack([np.interp(times, stamps, [e.x_m for e in ego_log]),
                   np.interp(times, stamps, [e.y_m for e in ego_log])], axis=1)
    return xy, np.interp(times, stamps, [e.speed_mps for e in ego_log])


def perturb_sample(scene: BevScene, ego_log: list[EgoState], spec: object, aug: Augmentation,
                   rasterizer: BevRasterizer) -> tuple[EgoState, np.ndarray, np.ndarray] | None:
    """A perturbed copy of one sample: (perturbed ego, its raster, its recovery target) or None."""
    now = scene.ego
    future = _expert_future(now, ego_log, spec, aug.min_speed_mps)
    if future is None:
        return None
    xy, speed = future
    start = perturb_pose(now, aug)
    target = recovery_trajectory(start, xy, speed, spec.dt_s, aug)
    if target is None:
        return None
    raster = rasterizer.rasterize(dataclasses.replace(scene, ego=start))
    return start, raster, target


def slowed_recovery(now: EgoState, path_xy_m: np.ndarray, expert_speed_mps: np.ndarray, slow_speed_mps: float,
                    dt_s: float, aug: Augmentation) -> np.ndarray | None:
    """The expert's path from ``now``'s pose, driven from ``slow_speed_mps`` back up to the expert's speed;
    ``[T, 4]`` (x, y, yaw, v) in the ego frame at dt*(k+1), or None when the smoothed answer breaks the bounds.

    Speed: ``min(slow + a * t, expert speed at t)`` (``a`` = ``slow_recovery_accel_mps2``), integrated along the
    expert's polyline; never faster than the expert at the same time, so never ahead of it on its path.

    Args:
        path_xy_m: ``[P, 2]`` the expert's path (map) from ``now``'s position to where it is after the horizon,
            as densely as the log has it (the chord of 0.5 s steps would cut corners and kink the start).
        expert_speed_mps: ``[T]`` the expert's speed at dt*(k+1).
    """
    steps = len(expert_speed_mps)
    path = np.asarray(path_xy_m, dtype=float)
    path_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    fine_dt_s = dt_s / 10  # integrate the speed finely; the targets are read every dt_s
    t_fine = fine_dt_s * np.arange(0, 10 * steps + 1)
    expert_t = dt_s * np.arange(0, steps + 1)
    expert_v = np.interp(t_fine, expert_t, np.concatenate([[now.speed_mps], expert_speed_mps]))
    speed = np.minimum(slow_speed_mps + aug.slow_recovery_accel_mps2 * t_fine, expert_v)
    s_fine = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * fine_dt_s)])
    s = np.minimum(s_fine[::10], path_s[-1])
    ref = np.stack([np.interp(s, path_s, path[:, 0]), np.interp(s, path_s, path[:, 1])], axis=1)
    try:
        traj = feasible_trajectory(ref, dt_s, speed[::10], aug.limits, pin_start=True,
                                   ref_yaw_rad=np.full(steps + 1, now.yaw_rad))
    except ValueError:
        return None
    # curvature over steps of >= 1 m only: from standing, the first step is 0.25 m and the smoother's few
    # hundredths of a radian at its pinned start would read as a sharp turn
    return _checked_target(traj, now, dt_s, aug, min_step_m=1.0)


def slow_sample(now: EgoState, ego_log: list[EgoState], spec: object,
                aug: Augmentation) -> tuple[EgoState, np.ndarray] | None:
    """A slowed copy of one sample: (the ego at a lower speed, its target) or None (the expert stops or
    stands, or the log ends within the horizon). The pose, hence the BEV, is the sample's own."""
    future = _expert_future(now, ego_log, spec, aug.slow_min_expert_mps)
    if future is None:
        return None
    xy, speed = future
    if speed.min() < aug.slow_min_expert_mps:
        return None
    end_ns = now.stamp_ns + int(round(spec.horizon_steps * spec.dt_s * NS_PER_S))
    inside = [(e.x_m, e.y_m) for e in ego_log if now.stamp_ns < e.stamp_ns < end_ns]
    path = np.array([(now.x_m, now.y_m), *inside, tuple(xy[-1])], dtype=float)
    ratio = aug.rng.uniform(0.0, aug.slow_max_ratio)
    # the yaw rate of the same path at the lower speed
    slowed = dataclasses.replace(now, speed_mps=ratio * now.speed_mps, yaw_rate_radps=ratio * now.yaw_rate_radps)
    target = slowed_recovery(now, path, speed, slowed.speed_mps, spec.dt_s, aug)
    return None if target is None else (slowed, target)
