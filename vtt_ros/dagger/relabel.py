"""The DAgger expert: relabel a state the policy visited with a feasible trajectory back to the expert's route.

Which expert, and why. The issue offers two: the SUMO driver taking over from the saved simulation state, or
the OSQP recovery optimiser rejoining the route at the expert's speed profile. This module is the second:

- it is the expert the perturbation augmentation already trains on (:func:`vtt_ros.train.augment.
  recovery_trajectory`, |kappa| <= 0.2 1/m, |a| <= 4 m/s^2), so DAgger labels and augmentation labels agree
  and every label is kinematically feasible by construction (checked, a violating answer is dropped);
- SUMO's driver cannot take over from a drifted state: it lives on lanes, so a car placed off the lane centre
  or at a heading error is snapped back by ``moveToXY`` (a lateral jump, not a drivable trajectory), and
  libsumo runs one simulation per process, so forking the world for a 6 s look-ahead at every labelled state
  would need a save/load of the whole SUMO state per sample (hundreds per log);
- it needs only the visited pose and the expert log: relabelling is deterministic, cheap (one small QP) and
  can be redone from the bags alone.

Its limit, stated: the label follows the *log's* speed profile, not the reacting traffic of the rollout. The
expert instant is chosen by route progress and time (:meth:`ExpertPath.anchor`): among the moments the expert
was at the visited station, the one closest to the visited time, so a policy that stops where the expert
waited (a red light, a queue) is labelled with the wait, and one that is late is labelled with the expert's
departure. Labels whose footprint hits another agent *of the rollout* within ``collision_check_s`` are dropped
(:func:`vtt_ros.dagger.samples.relabelled_samples`), so the reacting traffic never gets a crash as a target.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import osqp

from vtt_ros.geometry import segment_projections, world_to_ego, wrap_angle
from vtt_ros.scene import EgoState
from vtt_ros.train.augment import Augmentation, recovery_trajectory
from vtt_ros.train.samples import SampleSpec
from vtt_ros.traj.feasible import (
    TURN_NO_OUTWARD_M,
    FeasibilityLimits,
    measure_motion,
    path_geometry,
    resample_path,
    smooth_path,
    solve_speed,
)
from vtt_ros.units import NS_PER_S


@dataclass
class RelabelConfig:
    """How visited states are relabelled (units in the names)."""

    spec: SampleSpec = field(default_factory=SampleSpec)  # sample stamps, horizon, dt: the training samples'
    max_offset_m: float = 4.0  # farther from the expert's path: no label (not recoverable within rejoin_s)
    max_heading_error_rad: float = 0.8
    rejoin_s: float = 3.0  # the recovery blends into the expert's positions within this time
    search_back_m: float = 10.0  # station search window around the previous station (paths may cross themselves)
    search_ahead_m: float = 40.0
    station_tolerance_m: float = 0.3  # "the expert was here": within this arc-length distance
    collision_check_s: float = 3.0  # drop labels that hit an agent of the rollout within this horizon
    limits: FeasibilityLimits = field(default_factory=FeasibilityLimits)


@dataclass
class Label:
    """One relabelled state: the target in the visited ego frame, where it joins, and why it may be missing."""

    target: np.ndarray | None  # [T, 4] (x m, y m, yaw rad, v m/s) at dt*(k+1), ego frame of the visited state
    station_m: float  # arc length of the visited state along the expert's path
    offset_m: float  # distance to the expert's path
    heading_error_rad: float
    anchor_ns: int  # the expert instant the label rejoins from
    reason: str = ""  # why there is no target ("" when there is one)


class ExpertPath:
    """The expert log's ego track as a path with time: arc length, stations, speeds (ROS-free)."""

    def __init__(self, ego: list[EgoState]) -> None:
        if len(ego) < 2:
            raise ValueError("an expert path needs at least two ego states")
        self.stamps_ns = np.array([e.stamp_ns for e in ego], dtype=np.int64)
        self.xy = np.array([[e.x_m, e.y_m] for e in ego], dtype=np.float64)
        self.speed_mps = np.array([e.speed_mps for e in ego], dtype=np.float64)
        self.yaw_rad = np.unwrap([e.yaw_rad for e in ego])
        steps = np.hypot(*np.diff(self.xy, axis=0).T)
        self.station_m = np.concatenate([[0.0], np.cumsum(steps)])  # [N] monotone non-decreasing

    @property
    def end_ns(self) -> int:
        return int(self.stamps_ns[-1])

    def locate(self, ego: EgoState, near_station_m: float | None = None,
               cfg: RelabelConfig | None = None) -> tuple[float, float, float]:
        """(station m, distance m, heading error rad) of ``ego`` on the path; ``near_station_m`` limits the
        search to a window around a previous station (a path that crosses or doubles back on itself)."""
        cfg = cfg or RelabelConfig()
        s, dist = segment_projections(np.array([[ego.x_m, ego.y_m]]), self.xy)
        s, dist = s[0], dist[0]  # [N-1] per segment
        if near_station_m is not None:
            lo, hi = near_station_m - cfg.search_back_m, near_station_m + cfg.search_ahead_m
            seg_lo, seg_hi = self.station_m[:-1], self.station_m[1:]
            inside = (seg_hi >= lo) & (seg_lo <= hi)
            if inside.any():
                dist = np.where(inside, dist, np.inf)
        moving = np.diff(self.station_m) > 1e-6  # zero-length segments (standing) carry no heading
        dist = np.where(moving | ~moving.any(), dist, np.inf)
        best = int(np.argmin(dist))
        heading = np.arctan2(*(self.xy[best + 1] - self.xy[best])[::-1]) if moving[best] else self.yaw_rad[best]
        error = float(wrap_angle(ego.yaw_rad - heading))
        return float(s[best]), float(dist[best]), error

    def anchor(self, station_m: float, stamp_ns: int, tolerance_m: float = 0.3) -> int:
        """The expert instant (an index) to rejoin from: the moment the expert was at ``station_m`` that is
        closest to ``stamp_ns`` (it may have stood there a while); the first one after it if it passed between
        two samples."""
        first = int(np.searchsorted(self.station_m, station_m - tolerance_m, side="left"))
        last = int(np.searchsorted(self.station_m, station_m + tolerance_m, side="right")) - 1
        first = min(first, len(self.station_m) - 1)
        last = max(first, last)
        now = int(np.searchsorted(self.stamps_ns, stamp_ns))
        return int(np.clip(now, first, last))

    def future(self, index: int, spec: SampleSpec) -> tuple[np.ndarray, np.ndarray] | None:
        """Expert positions ``[T, 2]`` (map) and speeds ``[T]`` at ``dt*(k+1)`` after sample ``index``, or None
        past the end of the log."""
        times = self.stamps_ns[index] + (np.arange(1, spec.horizon_steps + 1) * spec.dt_s * NS_PER_S).astype(np.int64)
        if times[-1] > self.stamps_ns[-1]:
            return None
        xy = np.stack([np.interp(times, self.stamps_ns, self.xy[:, 0]),
                       np.interp(times, self.stamps_ns, self.xy[:, 1])], axis=1)
        return xy, np.interp(times, self.stamps_ns, self.speed_mps)


def relabel_state(ego: EgoState, expert: ExpertPath, cfg: RelabelConfig | None = None,
                  near_station_m: float | None = None) -> Label:
    """The expert's answer for a visited state: a feasible recovery that rejoins the expert's path and follows
    its speed profile from the anchored instant (:meth:`ExpertPath.anchor`), or a Label with ``target=None`` and
    the reason (too far, heading off, past the log's end, solver answer out of bounds)."""
    cfg = cfg or RelabelConfig()
    station, offset, heading_error = expert.locate(ego, near_station_m, cfg)
    index = expert.anchor(station, ego.stamp_ns, cfg.station_tolerance_m)
    label = Label(None, station, offset, heading_error, int(expert.stamps_ns[index]))
    if offset > cfg.max_offset_m:
        label.reason = f"{offset:.1f} m from the expert's path (> {cfg.max_offset_m} m)"
        return label
    if abs(heading_error) > cfg.max_heading_error_rad:
        label.reason = f"heading {heading_error:+.2f} rad off the path (> {cfg.max_heading_error_rad} rad)"
        return label
    future = expert.future(index, cfg.spec)
    if future is None:
        label.reason = "the expert log ends within the horizon"
        return label
    xy, speed = future
    aug = Augmentation(rejoin_s=cfg.rejoin_s, limits=cfg.limits)
    try:
        label.target = recovery_trajectory(ego, xy, speed, cfg.spec.dt_s, aug)
    except (osqp.OSQPException, ArithmeticError) as err:  # a degenerate QP (OSQP refuses its data): no label
        label.reason = f"recovery QP failed: {type(err).__name__}: {err}"
        return label
    if label.target is None:  # e.g. a standing car beside the path: the smoother's free start heading fails
        label.target = heading_pinned_recovery(ego, xy, speed, cfg)
    if label.target is None:
        label.reason = "no recovery within the kinematic bounds"
    return label


def heading_pinned_recovery(start: EgoState, expert_xy_m: np.ndarray, expert_speed_mps: np.ndarray,
                            cfg: RelabelConfig) -> np.ndarray | None:
    """The same recovery as :func:`vtt_ros.train.augment.recovery_trajectory` (reference blended from the start
    pose into the expert's positions within ``rejoin_s``), but with the path's start *heading* pinned too.

    The augmentation's smoother pins only the start position; from a standing or slow car beside the path the
    blended reference points sideways, the smoothed path starts at another heading and the bounds check (which
    measures from the visited pose) rejects it. Pinning the heading makes the path leave along the car's axis
    and curve back within |kappa| <= bound. Returns ``[T, 4]`` in the start's ego frame or None.
    """
    dt_s, limits = cfg.spec.dt_s, cfg.limits
    t = dt_s * np.arange(0, len(expert_xy_m) + 1)
    heading = np.array([np.cos(start.yaw_rad), np.sin(start.yaw_rad)])
    straight = np.array([start.x_m, start.y_m]) + np.outer(start.speed_mps * t, heading)
    blend = np.minimum(1.0, t / cfg.rejoin_s)[:, None]
    ref = (1 - blend) * straight + blend * np.vstack([[start.x_m, start.y_m], expert_xy_m])
    speed = np.concatenate([[start.speed_mps], expert_speed_mps])
    ref_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref, axis=0).T))])
    ds_m = 0.5
    if ref_s[-1] < 4 * ds_m:
        return None  # (almost) standing: the augmentation's recovery already handles it
    try:
        path_ref = resample_path(ref, ref_s, ds_m)
        path = smooth_path(path_ref, ds_m, limits, pin_start=True, start_yaw_rad=start.yaw_rad,
                           no_outward_m=TURN_NO_OUTWARD_M)  # the label must not teach a turn bulge either
        path_s, path_heading, curvature = path_geometry(path)
        s_ref = np.interp(ref_s, np.linspace(0.0, ref_s[-1], len(path_ref)), path_s)
        s = solve_speed(s_ref, speed, dt_s, path_s, curvature, limits)
    except (ValueError, ArithmeticError, osqp.OSQPException):
        return None
    x, y = np.interp(s, path_s, path[:, 0]), np.interp(s, path_s, path[:, 1])
    yaw = np.interp(s, path_s, path_heading)
    yaw[0] = start.yaw_rad
    peaks = measure_motion(x, y, yaw, dt_s).max_abs()
    if not np.all(np.isfinite([x, y, yaw])) or peaks["accel_mps2"] > limits.max_accel_mps2 * 1.05 or \
            peaks["curvature_1pm"] > limits.max_curvature_1pm * 1.05:
        return None
    local = world_to_ego(np.stack([x[1:], y[1:]], axis=1), start)
    rel_yaw = wrap_angle(yaw[1:] - start.yaw_rad)
    return np.column_stack([local, rel_yaw, np.gradient(s, dt_s)[1:]]).astype(np.float32)
