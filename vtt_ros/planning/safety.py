"""Rule-based safety gate on the planned trajectory and the comfortable safe-stop fallback (ROS-free).

The paper's point: explicit cost maps and a BEV make rule-based intervention easy. The gate checks a plan in the
ego frame against (1) kinematic limits, (2) the drivable area of the BEV raster, (3) predicted object boxes.
On a violation the planner publishes a stop instead (:func:`choose_safe_stop`) and reports the reasons. The stop
is checked against the same predictions: a comfortable stop that ends in a crossing car's path (a vetoed left
turn) is replaced by a firmer one that stops short of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.footprint import footprint_pixels, lookup
from vtt_ros.geometry import boxes_corners, boxes_overlap, footprint_boxes, wrap_angle
from vtt_ros.planning.prediction import PredictedObjects


@dataclass
class SafetyLimits:
    """Thresholds of the gate (all tunable at run time through planner_node parameters)."""

    max_accel_mps2: float = 4.5
    max_decel_mps2: float = 8.0
    max_curvature_1pm: float = 0.25
    max_speed_mps: float = 25.0
    max_offroad_fraction: float = 0.3  # of footprint samples outside the drivable area, per waypoint
    offroad_horizon_s: float = 3.0  # only the first seconds are checked against the map (it may end)
    collision_horizon_s: float = 3.0
    # a predicted contact vetoes the plan only when it is the ego's fault, as the hybrid scorer judges it (PDM's
    # at-fault rule): not a faster object hitting the standing ego, not one hitting it from behind, not one that
    # overlaps the ego already. A stop cannot avoid those (it invites the rear-end), so vetoing them only stops
    # the car where it should not. False: every overlap vetoes.
    collision_at_fault_only: bool = True
    standing_mps: float = 0.5  # an ego waypoint slower than this is standing
    rear_end_heading_rad: float = 0.7854  # "from behind" only for an object heading the ego's way within this
    safe_stop_decel_mps2: float = 3.0
    # the firmest stop tried when the comfortable one overlaps a predicted object; at most the controller's
    # limits.max_decel_mps2 (6.0), or the car cannot follow it. Equal to safe_stop_decel_mps2: never firmer.
    firm_stop_decel_mps2: float = 6.0
    firm_stop_levels: int = 3  # decelerations tried above the comfortable one, evenly spaced up to the firmest


@dataclass
class GateResult:
    """Verdict of the gate: ``ok`` and, if not, human-readable reasons (for /diagnostics)."""

    ok: bool
    reasons: list[str] = field(default_factory=list)
    max_offroad_fraction: float = 0.0
    first_collision_s: float | None = None


def check_trajectory(traj_ego: np.ndarray, v0_mps: float, dt_s: float, raster: np.ndarray, cfg: BevConfig,
                     predicted: PredictedObjects | None, limits: SafetyLimits) -> GateResult:
    """Run all checks on a plan.

    Args:
        traj_ego: ``[T, 4]`` waypoints (x m, y m, yaw rad, v m/s) in the ego frame at ``dt_s * (k + 1)``.
        v0_mps: current ego speed.
        raster: the BEV ``uint8 [C, H, W]`` the plan was made from.
        predicted: the objects at the waypoint times (ego frame), or None.
    """
    if not np.all(np.isfinite(traj_ego)):
        return GateResult(False, ["non-finite waypoint"], 1.0, None)
    reasons = _kinematic_violations(traj_ego, v0_mps, dt_s, limits)
    times = dt_s * np.arange(1, len(traj_ego) + 1)
    offroad = _offroad_fractions(traj_ego, raster, cfg)
    checked = times <= limits.offroad_horizon_s + 1e-9
    worst = float(offroad[checked].max()) if checked.any() else 0.0
    if worst > limits.max_offroad_fraction:
        reasons.append(f"off-road: {worst:.0%} of the footprint leaves the drivable area within "
                       f"{limits.offroad_horizon_s:g} s")
    first_hit = None
    if predicted is not None:
        first_hit = (first_at_fault_s(traj_ego, dt_s, cfg, predicted, limits) if limits.collision_at_fault_only
                     else first_overlap_s(traj_ego, dt_s, cfg, predicted.boxes, limits.collision_horizon_s))
    if first_hit is not None:
        reasons.append(f"collision: footprint overlaps a predicted object at t = {first_hit:.1f} s")
    return GateResult(not reasons, reasons, worst, first_hit)


def first_at_fault_s(traj_ego: np.ndarray, dt_s: float, cfg: BevConfig, predicted: PredictedObjects,
                     limits: SafetyLimits) -> float | None:
    """Time, s, of the first predicted contact within the collision horizon that is the ego's fault; None if none.

    Each object is judged at its first contact with the plan (the hybrid scorer's rule): not the ego's fault
    when the ego stands there (slower than ``standing_mps``) and the object is faster (a creeping ego that rolls
    into a standing truck is at fault: seen in closed loop), when the object comes from behind (its centre
    behind the ego's, heading the ego's way within ``rear_end_heading_rad``, at least as fast as the ego), or
    when it overlaps the ego already now (nothing a plan can change)."""
    if predicted.boxes.shape[1] == 0:
        return None
    ego_now = _footprint(np.zeros(4), cfg)
    judged = boxes_overlap(np.broadcast_to(ego_now, predicted.now.shape), predicted.now)  # touching now
    times = dt_s * np.arange(1, len(traj_ego) + 1)
    for k in np.flatnonzero(times <= limits.collision_horizon_s + 1e-9):
        ego_box = _footprint(traj_ego[k], cfg)
        hits = ~judged & boxes_overlap(np.broadcast_to(ego_box, predicted.boxes[k].shape), predicted.boxes[k])
        for i in np.flatnonzero(hits):
            judged[i] = True  # judged once, at its first contact
            if not _not_at_fault(traj_ego[k], ego_box, predicted, k, i, limits):
                return float(times[k])
    return None


def _not_at_fault(waypoint: np.ndarray, ego_box: np.ndarray, predicted: PredictedObjects, k: int, i: int,
                  limits: SafetyLimits) -> bool:
    """Whether object ``i``'s first contact at waypoint ``k`` is not the ego's fault (see :func:`first_at_fault_s`)."""
    v_ego = float(waypoint[3])
    if v_ego < limits.standing_mps and predicted.speed_mps[i] > v_ego:
        return True  # standing, and the object closes in; an ego creeping into a standing object is at fault
    rel = predicted.boxes[k, i].mean(axis=0) - ego_box.mean(axis=0)
    along = np.cos(waypoint[2]) * rel[0] + np.sin(waypoint[2]) * rel[1]  # object centre ahead of the ego's (+)
    same_way = abs(float(wrap_angle(predicted.heading_rad[i] - waypoint[2]))) < limits.rear_end_heading_rad
    return bool(along < 0.0 and same_way and predicted.speed_mps[i] >= v_ego)


def first_overlap_s(traj_ego: np.ndarray, dt_s: float, cfg: BevConfig, predicted_boxes: np.ndarray | None,
                    horizon_s: float) -> float | None:
    """Time, s, of the first waypoint up to ``horizon_s`` whose ego footprint overlaps a predicted box
    (``[T, N, 4, 2]``, ego frame, at the waypoint times ``dt_s * (k + 1)``); None when none does."""
    if predicted_boxes is None or predicted_boxes.shape[1] == 0:
        return None
    times = dt_s * np.arange(1, len(traj_ego) + 1)
    for k in np.flatnonzero(times <= horizon_s + 1e-9):
        if _overlaps_any(_footprint(traj_ego[k], cfg), predicted_boxes[k]):
            return float(times[k])
    return None


@dataclass
class StopChoice:
    """The stop that replaces a vetoed plan: ``trajectory [T, 4]`` (ego frame), its deceleration, the time of
    its first predicted overlap (None: none within the collision horizon) and, when it is not the comfortable
    stop, why (for the log and /diagnostics)."""

    trajectory: np.ndarray
    decel_mps2: float
    first_collision_s: float | None
    note: str | None = None


def stop_decels_mps2(limits: SafetyLimits) -> list[float]:
    """The decelerations a stop may use, softest first: the comfortable one, then ``firm_stop_levels`` evenly
    spaced up to ``firm_stop_decel_mps2`` (none when that is not firmer)."""
    soft, firm = limits.safe_stop_decel_mps2, limits.firm_stop_decel_mps2
    if firm <= soft or limits.firm_stop_levels < 1:
        return [soft]
    return [soft, *np.linspace(soft, firm, limits.firm_stop_levels + 1)[1:].tolist()]


def choose_safe_stop(path_ego: np.ndarray | None, v0_mps: float, dt_s: float, steps: int, cfg: BevConfig,
                     predicted_boxes: np.ndarray | None, limits: SafetyLimits) -> StopChoice:
    """The comfortable stop along ``path_ego`` unless it overlaps a predicted object within the collision
    horizon; then the softest firmer stop (:func:`stop_decels_mps2`) that does not. When every one overlaps, the
    one whose first overlap comes latest, the softer on a tie: braking harder cannot help against a car closing
    from behind, so the comfortable stop stays. ``predicted_boxes``: ``[T, N, 4, 2]`` corners at the waypoint
    times (ego frame), or None. Every overlap counts here, the ego's fault or not: a stop that stands in a crossing
    car's path is what this choice is for."""
    candidates = []
    for decel in stop_decels_mps2(limits):
        traj = safe_stop(path_ego, v0_mps, dt_s, steps, decel)
        hit = first_overlap_s(traj, dt_s, cfg, predicted_boxes, limits.collision_horizon_s)
        candidates.append(StopChoice(traj, decel, hit))
        if hit is None:
            break
    chosen = max(candidates, key=lambda c: (c.first_collision_s is None, c.first_collision_s or 0.0,
                                            -c.decel_mps2))
    comfortable = candidates[0]
    if chosen is not comfortable:
        chosen.note = (f"firm stop at {chosen.decel_mps2:.1f} m/s^2: the {comfortable.decel_mps2:.1f} m/s^2 stop "
                       f"would overlap a predicted object at t = {comfortable.first_collision_s:.1f} s")
        if chosen.first_collision_s is not None:
            chosen.note += f" (this one at t = {chosen.first_collision_s:.1f} s)"
    elif len(candidates) > 1:
        chosen.note = (f"comfortable stop although it overlaps a predicted object at t = "
                       f"{comfortable.first_collision_s:.1f} s: no firmer stop avoids it or delays it")
    return chosen


def _kinematic_violations(traj: np.ndarray, v0_mps: float, dt_s: float, limits: SafetyLimits) -> list[str]:
    reasons = []
    speeds = np.concatenate([[v0_mps], traj[:, 3]])
    accel = np.diff(speeds) / dt_s
    if accel.max() > limits.max_accel_mps2:
        reasons.append(f"acceleration {accel.max():.1f} m/s^2 > {limits.max_accel_mps2}")
    if -accel.min() > limits.max_decel_mps2:
        reasons.append(f"deceleration {-accel.min():.1f} m/s^2 > {limits.max_decel_mps2}")
    if traj[:, 3].max() > limits.max_speed_mps:
        reasons.append(f"speed {traj[:, 3].max():.1f} m/s > {limits.max_speed_mps}")
    xy = np.vstack([[0.0, 0.0], traj[:, :2]])
    yaw = np.concatenate([[0.0], traj[:, 2]])
    step_m = np.hypot(*np.diff(xy, axis=0).T)
    dyaw = np.abs(wrap_angle(np.diff(yaw)))
    moving = step_m > 0.2  # curvature is meaningless while standing
    if moving.any():
        kappa = (dyaw[moving] / step_m[moving]).max()
        if kappa > limits.max_curvature_1pm:
            reasons.append(f"curvature {kappa:.2f} 1/m > {limits.max_curvature_1pm}")
    return reasons


def _footprint(waypoint: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """Ego box corners ``[4, 2]`` at a waypoint (rear-axle pose) in the ego frame."""
    v = cfg.vehicle
    box = footprint_boxes(waypoint[None, :2], waypoint[None, 2], v.length_m, v.width_m, v.center_offset_m)
    return boxes_corners(box)[0]


def _offroad_fractions(traj: np.ndarray, raster: np.ndarray, cfg: BevConfig, samples: int = 5) -> np.ndarray:
    """Per waypoint: fraction of a ``samples x samples`` grid over the footprint that is off the drivable area.

    Points outside the raster count as off-road (unknown is not drivable).
    """
    pix, inside = footprint_pixels(traj, cfg, samples)
    on_road = lookup(raster[cfg.channel_index("drivable_area")], pix, inside, outside_value=False)
    return 1.0 - on_road.mean(axis=-1)


def _overlaps_any(box: np.ndarray, others: np.ndarray) -> bool:
    """Separating-axis test of one convex quad ``[4, 2]`` against ``[N, 4, 2]``, all N at once."""
    if len(others) == 0:
        return False
    return bool(boxes_overlap(np.broadcast_to(box, others.shape), others).any())


def safe_stop(path_ego: np.ndarray | None, v0_mps: float, dt_s: float, steps: int, decel_mps2: float) -> np.ndarray:
    """A comfortable stop along a path: speed ``max(0, v0 - decel * t)``, positions by arc length.

    Args:
        path_ego: ``[M, 4]`` the last valid plan (ego frame) whose geometry to follow, or None (straight ahead).
    Returns:
        ``[steps, 4]`` waypoints (x, y, yaw, v) at ``dt_s * (k + 1)``.
    """
    t = dt_s * np.arange(1, steps + 1)
    v0 = max(0.0, float(v0_mps))
    t_stop = v0 / decel_mps2 if decel_mps2 > 0 else 0.0
    te = np.minimum(t, t_stop)
    dist = v0 * te - 0.5 * decel_mps2 * te ** 2
    speed = np.maximum(0.0, v0 - decel_mps2 * t)
    if path_ego is None or len(path_ego) == 0 or not np.all(np.isfinite(path_ego)):
        return np.stack([dist, np.zeros(steps), np.zeros(steps), speed], axis=1)
    xy = np.vstack([[0.0, 0.0], path_ego[:, :2]])
    yaw = np.concatenate([[0.0], path_ego[:, 2]])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    beyond = dist > arc[-1]  # past the end of the path: continue straight along its last heading
    x = np.interp(dist, arc, xy[:, 0]) + np.where(beyond, (dist - arc[-1]) * np.cos(yaw[-1]), 0.0)
    y = np.interp(dist, arc, xy[:, 1]) + np.where(beyond, (dist - arc[-1]) * np.sin(yaw[-1]), 0.0)
    heading = np.interp(dist, arc, np.unwrap(yaw))
    return np.stack([x, y, heading, speed], axis=1)
