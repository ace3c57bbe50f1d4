"""Closest kinematically feasible trajectory to a reference (OSQP), ROS-free and generic.

Given reference positions ``[T, 2]`` sampled every ``dt_s`` (and optionally reference speeds), return the
trajectory of a kinematic bicycle's reference point (rear axle) that stays closest to it while satisfying

- ``|curvature| <= max_curvature_1pm``            (path bound, e.g. 0.2 1/m)
- ``|longitudinal accel| <= max_accel_mps2``        (e.g. 4 m/s^2)
- ``|lateral accel| = v^2 |curvature| <= max_lat_accel_mps2`` (e.g. 4 m/s^2)
- forward motion only (``v >= 0``), no position jumps.

The problem is split into two QPs solved with OSQP:

1. **Path** (spatial): the reference path resampled every ``ds_m`` is smoothed into points ``p_i`` minimising
   ``|p - r|^2 + w |p_{i-1} - 2 p_i + p_{i+1}|^2`` subject to the linearised curvature bound
   ``|n_i . (p_{i-1} - 2 p_i + p_{i+1})| <= kappa_max ds^2`` and forward progress along the tangent ``t_i``
   (sequential QP: normals / tangents are re-linearised a few times, with a trust region).
2. **Speed** (temporal): arc length ``s_t`` along that path minimising ``|s - s_ref|^2`` plus a small speed and
   jerk term, with ``0 <= v <= sqrt(a_lat_max / |kappa(s)|)`` and ``|a| <= a_max`` as linear constraints
   (the speed cap is re-evaluated at the solution once).

Emergency braking: none is kept. Where the reference brakes harder than ``max_accel_mps2`` (SUMO's IDM may
use up to its emergency deceleration), the result brakes earlier within the bound and lags the reference a
little; callers that keep such events must label them themselves.

The perturbation augmentation reuses :func:`feasible_trajectory` with a shifted start pose as the reference's
first sample (see ``start_pose`` handling: the first point is pinned when ``pin_start`` is set).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp


@dataclass
class FeasibilityLimits:
    """Bounds of the kinematic bicycle; ``margin`` < 1 keeps solutions strictly inside them."""

    max_curvature_1pm: float = 0.2
    max_accel_mps2: float = 4.0
    max_lat_accel_mps2: float = 4.0
    margin: float = 0.9


@dataclass
class KinematicTrajectory:
    """A time-sampled rear-axle trajectory with its accelerations and curvatures, every array [T] (SI units).

    Not ``scene.Trajectory`` (a stamped plan as the planner publishes it): this one is what the expert and
    the augmentations generate, before it is stamped."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    curvature_1pm: np.ndarray

    @property
    def yaw_rate_radps(self) -> np.ndarray:
        """Yaw rate = speed * curvature, [T] rad/s."""
        return self.speed_mps * self.curvature_1pm

    @property
    def xy(self) -> np.ndarray:
        """Positions [T, 2] m."""
        return np.stack([self.x_m, self.y_m], axis=1)


@dataclass
class MotionStats:
    """Motion measured from poses alone (finite differences); arrays of shape [T-1] or [T-2]."""

    step_m: np.ndarray  # [T-1] distance between consecutive poses
    curvature_1pm: np.ndarray  # [T-1] yaw change / distance, NaN where the car (almost) stands
    accel_mps2: np.ndarray  # [T-2] change of position-derived speed
    lat_accel_mps2: np.ndarray  # [T-1] speed * yaw rate

    def max_abs(self) -> dict[str, float]:
        """Maximum absolute value of each quantity (NaNs ignored)."""
        def peak(values: np.ndarray) -> float:
            finite = values[np.isfinite(values)]
            return float(np.max(np.abs(finite))) if finite.size else 0.0
        return {"step_m": peak(self.step_m), "curvature_1pm": peak(self.curvature_1pm),
                "accel_mps2": peak(self.accel_mps2), "lat_accel_mps2": peak(self.lat_accel_mps2)}


# targets near a turn may cut its inside but not swing outward within this many metres of it (about 2 s at
# turning speeds: the part of a plan the turn-bulge measure, metrics/turns.py, looks at)
TURN_NO_OUTWARD_M = 20.0


def measure_motion(x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray, dt_s: float,
                   min_step_m: float = 0.05) -> MotionStats:
    """Curvature, longitudinal and lateral acceleration measured from poses sampled every ``dt_s``.

    Curvature is only measured between poses at least ``min_step_m`` apart (heading noise at standstill is
    not curvature).
    """
    step = np.hypot(np.diff(x_m), np.diff(y_m))
    dyaw = wrap_angle(np.diff(yaw_rad))
    curvature = np.where(step >= min_step_m, dyaw / np.maximum(step, 1e-9), np.nan)
    speed = step / dt_s
    accel = np.diff(speed) / dt_s
    lat = speed * dyaw / dt_s
    return MotionStats(step, curvature, accel, lat)


def wrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi


def feasible_trajectory(ref_xy: np.ndarray, dt_s: float, ref_speed_mps: np.ndarray | None = None,
                        limits: FeasibilityLimits | None = None, ds_m: float = 0.5,
                        pin_start: bool = False, ref_yaw_rad: np.ndarray | None = None,
                        no_outward_m: float | None = None) -> KinematicTrajectory:
    """Closest feasible trajectory to reference positions ``ref_xy`` [T, 2] m sampled every ``dt_s`` s.

    ``ref_speed_mps`` [T] (optional) adds a weak speed-tracking term; ``pin_start`` keeps the first position
    exactly; ``ref_yaw_rad`` [T] gives the heading while the reference stands still; ``no_outward_m`` keeps the
    path from swinging out of turns (see :func:`smooth_path`). Returns a :class:`KinematicTrajectory` with the
    same number of samples.
    """
    limits = limits or FeasibilityLimits()
    ref_xy = np.asarray(ref_xy, dtype=float)
    if ref_xy.ndim != 2 or ref_xy.shape[1] != 2 or len(ref_xy) < 2:
        raise ValueError(f"ref_xy must have shape [T>=2, 2], got {ref_xy.shape}")
    if not np.all(np.isfinite(ref_xy)):
        raise ValueError("ref_xy contains NaN or infinite values")
    ref_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref_xy, axis=0).T))])
    if ref_s[-1] < 2 * ds_m:
        return _standing(ref_xy, dt_s, ref_yaw_rad)
    path_ref = resample_path(ref_xy, ref_s, ds_m)
    path = smooth_path(path_ref, ds_m, limits, pin_start=pin_start, no_outward_m=no_outward_m)
    path_s, heading, curvature = path_geometry(path)
    # path point i was fitted to path_ref point i, so map reference arc length through the point index
    ref_grid = np.linspace(0.0, ref_s[-1], len(path_ref))
    s_ref = np.interp(ref_s, ref_grid, path_s)
    v_ref = ref_speed_mps if ref_speed_mps is not None else np.gradient(ref_s, dt_s)
    s = solve_speed(s_ref, np.asarray(v_ref, float), dt_s, path_s, curvature, limits)
    return _sample(path, path_s, heading, curvature, s, dt_s)


def _standing(ref_xy: np.ndarray, dt_s: float, ref_yaw_rad: np.ndarray | None) -> KinematicTrajectory:
    count = len(ref_xy)
    delta = ref_xy[-1] - ref_xy[0]
    yaw = float(ref_yaw_rad[0]) if ref_yaw_rad is not None else float(np.arctan2(delta[1], delta[0]))
    zeros = np.zeros(count)
    return KinematicTrajectory(np.arange(count) * dt_s, np.full(count, ref_xy[0, 0]), np.full(count, ref_xy[0, 1]),
                      np.full(count, yaw), zeros.copy(), zeros.copy(), zeros.copy())


def resample_path(xy: np.ndarray, s: np.ndarray, ds_m: float) -> np.ndarray:
    """Points every ``ds_m`` metres along the polyline ``xy`` [N, 2] with cumulative arc length ``s`` [N]."""
    keep = np.concatenate([[True], np.diff(s) > 1e-6])
    xy, s = xy[keep], s[keep]
    count = max(3, int(np.ceil(s[-1] / ds_m)) + 1)
    grid = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(grid, s, xy[:, 0]), np.interp(grid, s, xy[:, 1])], axis=1)


def _second_difference(count: int) -> sp.csc_matrix:
    ones = np.ones(count - 2)
    return sp.diags([ones, -2 * ones, ones], [0, 1, 2], shape=(count - 2, count)).tocsc()


def smooth_path(path_ref: np.ndarray, ds_m: float, limits: FeasibilityLimits, pin_start: bool = False,
                start_yaw_rad: float | None = None, iterations: int = 15, heading_weight: float = 100.0,
                trust_rad: float = 0.6, no_outward_m: float | None = None) -> np.ndarray:
    """Closest polyline [M, 2] to ``path_ref`` [M, 2] (uniformly spaced) with |curvature| <= the bound.

    Sequential QP in heading space. Variables: points ``p_i``, segment headings ``theta_i`` and one common
    segment length ``h``. Constraints: linearised ``p_{i+1} - p_i = h (cos theta_i, sin theta_i)`` and the exact
    linear curvature bound ``|theta_{i+1} - theta_i| <= kappa_max h``. The result is re-integrated from the
    headings, so the curvature bound holds exactly whatever the linearisation error.

    ``no_outward_m``: where the reference turns within that many metres ahead (or half of it behind), the path
    may cut the turn's inside but not leave the reference towards its outside (by more than
    :data:`OUTWARD_TOLERANCE_M`). Without it the least-squares fit of a corner tighter than the curvature bound
    swings out before the corner, so that it can turn later, and overshoots after it (the outward bulge a
    learned planner then copies). When that constraint cannot be met (e.g. a start pinned outside), the path
    is solved without it.
    """
    if no_outward_m is not None:
        signs = turn_signs_near(path_ref, no_outward_m)
        if np.any(signs):
            bounded = _smooth_path(path_ref, ds_m, limits, pin_start, start_yaw_rad, iterations, heading_weight,
                                   trust_rad, signs)
            if bounded is not None:
                return bounded
    return _smooth_path(path_ref, ds_m, limits, pin_start, start_yaw_rad, iterations, heading_weight, trust_rad,
                        None)


OUTWARD_TOLERANCE_M = 0.05
MIN_TURN_AHEAD_RAD = 0.15


def turn_signs_near(path_ref: np.ndarray, window_m: float) -> np.ndarray:
    """Int [M]: +1 where the polyline [M, 2] (uniformly spaced) turns left by more than
    :data:`MIN_TURN_AHEAD_RAD` between ``window_m / 2`` behind and ``window_m`` ahead of the point (and right by
    at most half of that), -1 right, 0 neither (an S-bend has no outside)."""
    seg = np.diff(path_ref, axis=0)
    theta = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    step = max(float(np.mean(np.hypot(seg[:, 0], seg[:, 1]))), 1e-9)
    ahead, behind = max(1, int(round(window_m / step))), max(1, int(round(0.5 * window_m / step)))
    signs = np.zeros(len(path_ref), dtype=int)
    for i in range(len(path_ref)):
        window = theta[max(0, i - behind):min(len(theta), i + ahead + 1)] - theta[max(0, i - behind)]
        turn = window[-1]
        # the other way at most half as much: a turn with a small kink before it (SUMO's reference point
        # slides outward as a junction begins) still has an outside; an S-bend (a lane change) has none
        against = window.max() if turn < 0 else -window.min()
        if abs(turn) > MIN_TURN_AHEAD_RAD and against <= 0.5 * abs(turn):
            signs[i] = int(np.sign(turn))
    return signs


def _smooth_path(path_ref: np.ndarray, ds_m: float, limits: FeasibilityLimits, pin_start: bool,
                 start_yaw_rad: float | None, iterations: int, heading_weight: float, trust_rad: float,
                 outward_signs: np.ndarray | None) -> np.ndarray | None:
    """:func:`smooth_path` with (``outward_signs`` [M]) or without the no-outward constraint; None when the
    constrained problem has no solution."""
    seg = np.diff(path_ref, axis=0)
    theta = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    if start_yaw_rad is not None:
        theta = theta + np.round((start_yaw_rad - theta[0]) / (2 * np.pi)) * 2 * np.pi
    step = float(np.mean(np.hypot(seg[:, 0], seg[:, 1])))
    origin = path_ref[0].copy()
    kappa_max = limits.max_curvature_1pm * limits.margin
    theta = _feasible_headings(theta, kappa_max * step, start_yaw_rad)
    for iteration in range(iterations):
        solution = _heading_qp(path_ref, theta, step, kappa_max, pin_start, start_yaw_rad, heading_weight,
                               trust_rad, outward_signs)
        if solution is None:
            if outward_signs is not None and iteration == 0:
                return None
            break
        new_theta, new_step, origin = solution
        change = float(np.max(np.abs(new_theta - theta)))
        theta, step = new_theta, new_step
        if change < 1e-3:
            break
    path = _integrate(origin, clip_turns(theta, kappa_max * step), step)
    if outward_signs is not None:
        offset = _signed_offsets(path_ref, path)  # > 0 left of the reference
        if np.any(outward_signs * offset < -(OUTWARD_TOLERANCE_M + 0.2)):
            return None  # the SQP did not converge to a path that honours the constraint
    return path


def _signed_offsets(path_ref: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed normal offset [M] (m, > 0 left) of ``points`` [M, 2] from their nearest reference segment."""
    _, normal, anchor = _nearest_reference(path_ref, points)
    return np.sum(normal * (points - anchor), axis=1)


def clip_turns(theta: np.ndarray, max_turn_rad: float) -> np.ndarray:
    """Headings [N] whose consecutive changes are clipped to ``max_turn_rad`` (exact, forward pass)."""
    out = np.array(theta, dtype=float)
    for i in range(1, len(out)):
        out[i] = out[i - 1] + float(np.clip(out[i] - out[i - 1], -max_turn_rad, max_turn_rad))
    return out


def _feasible_headings(theta_ref: np.ndarray, max_turn_rad: float, start_yaw_rad: float | None) -> np.ndarray:
    """Closest heading sequence to ``theta_ref`` whose consecutive changes are at most ``max_turn_rad``."""
    segs = len(theta_ref)
    if segs < 2:
        return theta_ref.copy()
    d_theta = sp.diags([-np.ones(segs - 1), np.ones(segs - 1)], [0, 1], shape=(segs - 1, segs))
    box = sp.identity(segs, format="csc")
    lower_box, upper_box = np.full(segs, -np.inf), np.full(segs, np.inf)
    if start_yaw_rad is not None:
        lower_box[0] = upper_box[0] = theta_ref[0] + float(wrap_angle(start_yaw_rad - theta_ref[0]))
    constraints = sp.vstack([d_theta, box], format="csc")
    lower = np.concatenate([np.full(segs - 1, -0.99 * max_turn_rad), lower_box])
    upper = np.concatenate([np.full(segs - 1, 0.99 * max_turn_rad), upper_box])
    solution = _solve_qp(sp.identity(segs, format="csc"), -theta_ref, constraints, lower, upper)
    return theta_ref.copy() if solution is None else solution


def _integrate(origin: np.ndarray, theta: np.ndarray, step_m: float) -> np.ndarray:
    steps = step_m * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return origin + np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def _path_distance_cost(path_ref: np.ndarray, current: np.ndarray, index_weight: float = 0.05,
                        window: int = 40) -> tuple[sp.csc_matrix, np.ndarray]:
    """Quadratic cost on points [M, 2]: squared normal distance to the nearest reference segment (free to
    slide along the path) plus a weak pull towards the same-index reference point. Returns (H, g) over
    ``[x_0..x_M-1, y_0..y_M-1]``."""
    _, normal, anchor = _nearest_reference(path_ref, current, window)
    nxx, nxy, nyy = normal[:, 0] ** 2, normal[:, 0] * normal[:, 1], normal[:, 1] ** 2
    hessian = sp.bmat([[sp.diags(nxx + index_weight), sp.diags(nxy)], [sp.diags(nxy), sp.diags(nyy + index_weight)]],
                      format="csc")
    proj = np.sum(normal * anchor, axis=1)
    gradient = -np.concatenate([normal[:, 0] * proj + index_weight * path_ref[:, 0],
                                normal[:, 1] * proj + index_weight * path_ref[:, 1]])
    return hessian, gradient


def _nearest_reference(path_ref: np.ndarray, current: np.ndarray,
                       window: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point of ``current`` [M, 2]: index [M] of the nearest reference point (within ``window`` of
    its own index), that point's unit left normal [M, 2] and position [M, 2]."""
    count = len(path_ref)
    offsets = np.arange(-window, window + 1)
    candidates = np.clip(np.arange(count)[:, None] + offsets[None, :], 0, count - 1)
    dist = np.hypot(path_ref[candidates, 0] - current[:, :1], path_ref[candidates, 1] - current[:, 1:])
    nearest = candidates[np.arange(count), np.argmin(dist, axis=1)]
    _, ref_normal = _frames(path_ref)
    return nearest, ref_normal[nearest], path_ref[nearest]


def _outward_rows(path_ref: np.ndarray, current: np.ndarray, signs: np.ndarray,
                  nvar: int) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """Rows ``sign_i * n_i . p_i >= sign_i * n_i . a_i - tol`` for every point with a turn ahead (linearised
    at ``current``: nearest reference point ``a_i`` and its normal ``n_i``)."""
    count = len(path_ref)
    _, normal, anchor = _nearest_reference(path_ref, current)
    rows = np.flatnonzero(signs)
    coef_x, coef_y = signs[rows] * normal[rows, 0], signs[rows] * normal[rows, 1]
    matrix = sp.csc_matrix((np.concatenate([coef_x, coef_y]),
                            (np.tile(np.arange(len(rows)), 2), np.concatenate([rows, count + rows]))),
                           shape=(len(rows), nvar))
    lower = signs[rows] * np.sum(normal[rows] * anchor[rows], axis=1) - OUTWARD_TOLERANCE_M
    return matrix, lower, np.full(len(rows), np.inf)


def _heading_qp(path_ref: np.ndarray, theta_lin: np.ndarray, step_lin: float, kappa_max: float, pin_start: bool,
                start_yaw_rad: float | None, heading_weight: float, trust_rad: float,
                outward_signs: np.ndarray | None = None) -> tuple[np.ndarray, float, np.ndarray] | None:
    count, segs = len(path_ref), len(path_ref) - 1
    ix, iy, it, ih = 0, count, 2 * count, 2 * count + segs  # variable offsets: x, y, theta, h
    nvar = ih + 1
    d_theta = sp.diags([-np.ones(segs - 1), np.ones(segs - 1)], [0, 1], shape=(segs - 1, segs))
    xy_hessian, xy_gradient = _path_distance_cost(path_ref, _integrate(path_ref[0], theta_lin, step_lin))
    hessian = sp.block_diag([xy_hessian, heading_weight * (d_theta.T @ d_theta), sp.csc_matrix((1, 1))],
                            format="csc")
    gradient = np.concatenate([xy_gradient, np.zeros(segs + 1)])
    cos_t, sin_t = np.cos(theta_lin), np.sin(theta_lin)
    diff = sp.diags([-np.ones(segs), np.ones(segs)], [0, 1], shape=(segs, count))
    dyn_x = sp.hstack([diff, sp.csc_matrix((segs, count)), sp.diags(step_lin * sin_t),
                       sp.csc_matrix(-cos_t[:, None])])
    dyn_y = sp.hstack([sp.csc_matrix((segs, count)), diff, sp.diags(-step_lin * cos_t),
                       sp.csc_matrix(-sin_t[:, None])])
    rhs_x = step_lin * sin_t * theta_lin
    rhs_y = -step_lin * cos_t * theta_lin
    zeros_xy = sp.csc_matrix((segs - 1, 2 * count))
    kappa_col = sp.csc_matrix(np.full((segs - 1, 1), -kappa_max))
    curv_up = sp.hstack([zeros_xy, d_theta, kappa_col])
    curv_down = sp.hstack([zeros_xy, -d_theta, kappa_col])
    box = sp.identity(nvar, format="csc")
    lower_box = np.full(nvar, -np.inf)
    upper_box = np.full(nvar, np.inf)
    lower_box[it:ih], upper_box[it:ih] = theta_lin - trust_rad, theta_lin + trust_rad
    lower_box[ih], upper_box[ih] = 0.5 * step_lin, 1.5 * step_lin
    if pin_start:
        lower_box[[ix, iy]] = upper_box[[ix, iy]] = path_ref[0]
    if start_yaw_rad is not None:
        lower_box[it] = upper_box[it] = theta_lin[0] + float(wrap_angle(start_yaw_rad - theta_lin[0]))
    blocks = [dyn_x, dyn_y, curv_up, curv_down, box]
    lower = np.concatenate([rhs_x, rhs_y, np.full(2 * (segs - 1), -np.inf), lower_box])
    upper = np.concatenate([rhs_x, rhs_y, np.zeros(2 * (segs - 1)), upper_box])
    if outward_signs is not None:
        rows, row_lower, row_upper = _outward_rows(path_ref, _integrate(path_ref[0], theta_lin, step_lin),
                                                   outward_signs, nvar)
        blocks.append(rows)
        lower, upper = np.concatenate([lower, row_lower]), np.concatenate([upper, row_upper])
    constraints = sp.vstack(blocks, format="csc")
    solution = _solve_qp(hessian, gradient, constraints, lower, upper)
    if solution is None:
        return None
    return solution[it:ih], float(solution[ih]), np.array([solution[ix], solution[iy]])


def _arc_length(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def _frames(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tangent = np.gradient(points, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return tangent, normal


def path_geometry(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length [M] m, heading [M] rad and signed curvature [M] 1/m of a polyline [M, 2]."""
    s = _arc_length(path)
    seg = np.diff(path, axis=0)
    seg_heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    heading = np.concatenate([seg_heading[:1], 0.5 * (seg_heading[:-1] + seg_heading[1:]), seg_heading[-1:]])
    seg_len = np.maximum(np.diff(s), 1e-9)
    vertex_curv = np.diff(seg_heading) / (0.5 * (seg_len[:-1] + seg_len[1:]))
    curvature = np.concatenate([vertex_curv[:1], vertex_curv, vertex_curv[-1:]])
    return s, heading, curvature


def solve_speed(s_ref: np.ndarray, v_ref: np.ndarray, dt_s: float, path_s: np.ndarray, curvature: np.ndarray,
                limits: FeasibilityLimits, speed_weight: float = 0.05, jerk_weight: float = 0.5) -> np.ndarray:
    """Arc-length profile s [T] m closest to ``s_ref`` with bounded speed, accel and lateral accel.

    The QP works on differences (``Δs``, ``Δ²s``, ``Δ³s``) to stay well conditioned; a final exact pass
    (:func:`enforce_speed_limits`) guarantees the bounds even when OSQP stops at moderate accuracy.
    """
    count = len(s_ref)
    abs_curv = np.maximum.reduce([np.abs(curvature), np.roll(np.abs(curvature), 1), np.roll(np.abs(curvature), -1)])
    s = np.clip(s_ref, 0.0, path_s[-1])
    if count < 4:
        return enforce_speed_limits(s, dt_s, path_s, abs_curv, limits)
    d1 = sp.diags([-np.ones(count - 1), np.ones(count - 1)], [0, 1], shape=(count - 1, count))
    d2 = _second_difference(count)
    d3 = sp.diags([-np.ones(count - 3), 3 * np.ones(count - 3), -3 * np.ones(count - 3), np.ones(count - 3)],
                  [0, 1, 2, 3], shape=(count - 3, count))
    hessian = (sp.identity(count) + speed_weight * (d1.T @ d1) / dt_s**2 + jerk_weight * (d3.T @ d3) / dt_s**2)
    v_mid = 0.5 * (v_ref[:-1] + v_ref[1:])
    gradient = -(s_ref + speed_weight * (d1.T @ v_mid) / dt_s)
    step_accel = limits.max_accel_mps2 * limits.margin * dt_s**2
    for _ in range(2):
        kappa = np.interp(0.5 * (s[:-1] + s[1:]), path_s, abs_curv)
        v_cap = np.sqrt(limits.max_lat_accel_mps2 * limits.margin / np.maximum(kappa, 1e-6))
        constraints = sp.vstack([d1, d2, sp.identity(count)], format="csc")
        lower = np.concatenate([np.zeros(count - 1), np.full(count - 2, -step_accel), np.zeros(count)])
        upper = np.concatenate([v_cap * dt_s, np.full(count - 2, step_accel), np.full(count, path_s[-1])])
        lower[-count] = upper[-count] = s[0]  # the trajectory starts where the reference starts
        solution = _solve_qp(hessian.tocsc(), gradient, constraints, lower, upper)
        if solution is None:
            break
        s = np.maximum.accumulate(np.clip(solution, 0.0, path_s[-1]))
    return enforce_speed_limits(s, dt_s, path_s, abs_curv, limits)


def enforce_speed_limits(s: np.ndarray, dt_s: float, path_s: np.ndarray, abs_curvature: np.ndarray,
                         limits: FeasibilityLimits, passes: int = 4) -> np.ndarray:
    """Lower the speeds of profile ``s`` [T] until lateral and longitudinal accel bounds hold exactly.

    Speeds only ever decrease (cap, forward accel pass, backward decel pass), so the result is the closest
    profile of that kind; the first sample's position is kept.
    """
    a_step = limits.max_accel_mps2 * limits.margin * dt_s
    lat_max = limits.max_lat_accel_mps2 * limits.margin
    for _ in range(passes):
        speed = np.diff(s) / dt_s
        kappa = np.interp(0.5 * (s[:-1] + s[1:]), path_s, abs_curvature)
        speed = np.minimum(np.maximum(speed, 0.0), np.sqrt(lat_max / np.maximum(kappa, 1e-6)))
        for i in range(1, len(speed)):
            speed[i] = min(speed[i], speed[i - 1] + a_step)
        for i in range(len(speed) - 2, -1, -1):
            speed[i] = min(speed[i], speed[i + 1] + a_step)
        s = np.minimum(s[0] + np.concatenate([[0.0], np.cumsum(speed * dt_s)]), path_s[-1])
    return s


def _solve_qp(hessian: sp.csc_matrix, gradient: np.ndarray, constraints: sp.csc_matrix, lower: np.ndarray,
              upper: np.ndarray, max_iter: int = 4000) -> np.ndarray | None:
    """Solve with OSQP; an approximate solution (iteration limit) is returned too, callers make it exact."""
    solver = osqp.OSQP()
    solver.setup(sp.triu(hessian, format="csc"), gradient, constraints, lower, upper, verbose=False,
                 eps_abs=1e-4, eps_rel=1e-4, max_iter=max_iter, polishing=False, adaptive_rho_interval=25)
    result = solver.solve(raise_error=False)
    if result.x is None or "infeasible" in str(result.info.status) or not np.all(np.isfinite(result.x)):
        return None
    return np.asarray(result.x, dtype=float)


def _sample(path: np.ndarray, path_s: np.ndarray, heading: np.ndarray, curvature: np.ndarray, s: np.ndarray,
            dt_s: float) -> KinematicTrajectory:
    x = np.interp(s, path_s, path[:, 0])
    y = np.interp(s, path_s, path[:, 1])
    yaw = wrap_angle(np.interp(s, path_s, heading))
    speed = np.gradient(s, dt_s)
    accel = np.gradient(speed, dt_s)
    kappa = np.interp(s, path_s, curvature)
    return KinematicTrajectory(np.arange(len(s)) * dt_s, x, y, yaw, speed, accel, kappa)
