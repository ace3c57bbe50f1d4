"""Proposal scoring, one small vectorised function per term (the pdm_scorer pattern).

Multiplicative terms (a proposal failing one is not admissible): ``no_at_fault_collision``, ``drivable_area``,
``driving_direction`` (1, 0.5 or 0 by the distance driven against the lane), ``red_light``. Weighted terms, each in
0..1: ``progress`` along the route, ``ttc``, ``comfort``, ``lane_keeping``, ``speed_limit`` and ``learned_cost``: one
minus the expected cost of the proposal's footprint under VTT's temporal cost maps, blended with the route SVF as a
prior. ``total = prod(multiplicative) * weighted mean``; a term without inputs (no cost maps) is left out of the mean.

Shapes: ``P`` proposals, ``T`` waypoints at ``dt_s * (k + 1)``, ``N`` objects; map frame unless said.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from vtt_ros.geometry import (
    LaneSurface,
    boxes_corners,
    ego_to_pixel,
    ego_to_world,
    on_road,
    point_segment_components,
    project,
    segments_cross,
    wrap_angle,
)
from vtt_ros.geometry.rectangles import rectangles_overlap
from vtt_ros.geometry.road import spatial_chunks
from vtt_ros.planning.backends import BackendOutput
from vtt_ros.planning.hybrid.forecast import Forecast
from vtt_ros.planning.hybrid.lanes import LaneGraph
from vtt_ros.scene import EgoState, VehicleGeometry

MULTIPLICATIVE = ("no_at_fault_collision", "drivable_area", "driving_direction", "red_light")
WEIGHTED = ("progress", "ttc", "comfort", "lane_keeping", "speed_limit", "learned_cost")


@dataclass
class ScoreWeights:
    """Weights of the weighted terms and the thresholds of the scorer (units in the names)."""

    progress: float = 5.0
    ttc: float = 5.0
    comfort: float = 2.0
    lane_keeping: float = 2.0
    speed_limit: float = 2.0
    learned_cost: float = 4.0
    svf_prior: float = 0.3  # share of the learned term given to the route SVF (0: cost maps only)
    outside_cost: float = 0.5  # cost of footprint samples outside the cost maps
    progress_min_m: float = 5.0  # when no admissible proposal gets this far, progress scores 1 for all
    stopped_mps: float = 0.5  # an ego slower than this ends standing (selection) and has no time to collision
    standing_mps: float = 0.05  # an ego slower than this at first contact did not cause it (creeping does)
    rear_end_heading_rad: float = math.pi / 4  # a hit from behind is not at fault only from an object going this way
    collision_substeps: int = 4  # collision boxes per waypoint interval (0.125 s at 0.5 s waypoints)
    ttc_horizons_s: tuple[float, ...] = (0.5, 1.0)
    wrong_way_ok_m: float = 2.0  # driving-direction: 1 below this distance against the lane ...
    wrong_way_max_m: float = 6.0  # ... 0.5 below this, else 0
    road_tolerance_m: float = 0.3
    max_accel_mps2: float = 2.4  # comfort bounds (nuPlan's)
    max_decel_mps2: float = 4.05
    max_jerk_mps3: float = 8.37
    max_yaw_rate_radps: float = 0.95
    max_yaw_accel_radps2: float = 1.93
    speed_excess_scale_mps: float = 2.0  # mean excess over the limit that scores 0

    def weighted(self) -> dict[str, float]:
        """{term: weight} of the weighted terms."""
        return {name: float(getattr(self, name)) for name in WEIGHTED}

    def to_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class LocalLanes:
    """Lane segments near the ego: ``start``/``end`` ``[S, 2]``, ``half_width_m``, ``heading_rad``,
    ``speed_limit_mps`` ``[S]``."""

    start: np.ndarray
    end: np.ndarray
    half_width_m: np.ndarray
    heading_rad: np.ndarray
    speed_limit_mps: np.ndarray

    @classmethod
    def around(cls, graph: LaneGraph, xy: np.ndarray, radius_m: float) -> LocalLanes:
        """The segments of ``graph`` with a point within ``radius_m`` of ``xy [2]`` (m)."""
        start, end = graph.seg_start, graph.seg_end
        length = np.hypot(end[:, 0] - start[:, 0], end[:, 1] - start[:, 1])
        near = np.minimum(np.hypot(start[:, 0] - xy[0], start[:, 1] - xy[1]),
                          np.hypot(end[:, 0] - xy[0], end[:, 1] - xy[1])) <= radius_m + length
        return cls(start[near], end[near], graph.seg_half_width[near], graph.seg_heading[near],
                   graph.seg_speed_limit[near])


@dataclass
class ScoringContext:
    """Everything the terms need besides the proposals."""

    ego: EgoState
    geometry: VehicleGeometry
    forecast: Forecast
    lanes: LocalLanes
    surface: LaneSurface | None  # None: no map, every point is drivable
    route_xy: np.ndarray | None
    red_lines: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]  # (p0, p1, lane direction or None)
    backend: BackendOutput | None
    raster: object | None  # BEV geometry (resolution_m, ego_row, ego_col) of the backend's cost maps
    dt_s: float = 0.5
    use_learned_cost: bool = True


@dataclass
class Scores:
    """Per-term scores ``{term: [P]}``, ``total [P]``, ``admissible [P]`` (all multiplicative terms > 0)."""

    terms: dict[str, np.ndarray]
    total: np.ndarray
    admissible: np.ndarray


@dataclass
class _Kinematics:
    """The proposals in map: rear axle ``xy [P, T, 2]``, ``yaw [P, T]``, speed ``v [P, T]``, boxes ``[P, T, 5]``."""

    xy: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    boxes: np.ndarray


def score(trajs_ego: np.ndarray, ctx: ScoringContext, weights: ScoreWeights) -> Scores:
    """Score proposals ``[P, T, 4]`` (ego frame) in ``ctx``."""
    kin = _to_map(trajs_ego, ctx)
    lookup = lane_lookup(ctx.lanes, kin.xy.reshape(-1, 2), kin.yaw.reshape(-1))
    shape = kin.v.shape
    terms = {
        "no_at_fault_collision": no_at_fault_collision(kin, ctx, weights),
        "drivable_area": drivable_area(kin, ctx, weights),
        "driving_direction": driving_direction(kin, ctx, lookup[2].reshape(shape), weights),
        "red_light": red_light(kin, ctx),
    }
    mult = np.prod(np.stack([terms[n] for n in MULTIPLICATIVE]), axis=0)
    terms["progress"] = progress(kin, ctx, mult > 0, weights)
    terms["ttc"] = time_to_collision(kin, ctx, weights)
    terms["comfort"] = comfort(trajs_ego, ctx, weights)
    terms["lane_keeping"] = lane_keeping(lookup[0].reshape(shape), lookup[3].reshape(shape))
    terms["speed_limit"] = speed_limit(kin.v, lookup[1].reshape(shape), weights)
    learned = learned_cost(trajs_ego, ctx, weights) if ctx.use_learned_cost else None
    w = weights.weighted()
    if learned is None:
        w.pop("learned_cost")
    else:
        terms["learned_cost"] = learned
    norm = sum(w.values())
    weighted = sum(w[n] * terms[n] for n in w) / norm if norm > 0 else np.ones(len(trajs_ego))
    return Scores(terms, mult * weighted, mult > 0)


def _to_map(trajs_ego: np.ndarray, ctx: ScoringContext) -> _Kinematics:
    p, t = trajs_ego.shape[:2]
    e, g = ctx.ego, ctx.geometry
    xy = ego_to_world(trajs_ego[..., :2].reshape(-1, 2), e.x_m, e.y_m, e.yaw_rad).reshape(p, t, 2)
    yaw = trajs_ego[..., 2] + e.yaw_rad
    centre = xy + g.center_offset_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    boxes = np.concatenate([centre, yaw[..., None], np.broadcast_to([g.length_m, g.width_m], (p, t, 2))], axis=-1)
    return _Kinematics(xy, yaw, trajs_ego[..., 3], boxes)


def _ego_box_now(ctx: ScoringContext) -> np.ndarray:
    e, g = ctx.ego, ctx.geometry
    c = np.array([e.x_m, e.y_m]) + g.center_offset_m * np.array([math.cos(e.yaw_rad), math.sin(e.yaw_rad)])
    return np.array([c[0], c[1], e.yaw_rad, g.length_m, g.width_m])


def overlaps(ego_boxes: np.ndarray, obj_boxes: np.ndarray) -> np.ndarray:
    """bool ``[P, T, N]``: ego boxes ``[P, T, 5]`` overlap object boxes ``[N, T, 5]`` at the same step.

    A bounding-circle test first, the separating-axis test (:func:`rectangles_overlap`, elementwise) only on the
    pairs that pass it."""
    p, t = ego_boxes.shape[:2]
    n = obj_boxes.shape[0]
    out = np.zeros((p, t, n), dtype=bool)
    if n == 0 or p == 0:
        return out
    obj = obj_boxes.transpose(1, 0, 2)  # [T, N, 5]
    reach = 0.5 * (np.hypot(ego_boxes[..., 3], ego_boxes[..., 4])[..., None] + np.hypot(obj[..., 3], obj[..., 4]))
    dx = ego_boxes[..., None, 0] - obj[None, ..., 0]
    dy = ego_boxes[..., None, 1] - obj[None, ..., 1]
    ip, it, io = np.nonzero(dx * dx + dy * dy <= reach * reach)
    if len(ip):
        out[ip, it, io] = rectangles_overlap(ego_boxes[ip, it], obj[it, io])
    return out


def no_at_fault_collision(kin: _Kinematics, ctx: ScoringContext, weights: ScoreWeights) -> np.ndarray:
    """0 when the proposal collides through its own fault, else 1. ``[P]``

    Checked between the waypoints too (:func:`first_contacts`, ``collision_substeps`` boxes per interval, from
    now): at 0.5 s steps a crossing car (two boxes closing at 10 m/s move 5 m a step) slips between two samples.
    Judged at each object's first contact. Not the ego's fault: touching while standing, being hit from behind
    (an object behind the ego, heading the ego's way within ``rear_end_heading_rad``, faster than the ego) and
    objects that already overlap the ego now (nothing the plan can change). A car crossing the ego's path that
    meets the ego's side is not "from behind", whatever its speed."""
    fc = ctx.forecast
    out = np.ones(len(kin.v))
    if not len(fc) or not len(kin.v):
        return out
    ego_now = _ego_box_now(ctx)
    ego_boxes = np.concatenate([np.broadcast_to(ego_now, (len(kin.v), 1, 5)), kin.boxes], axis=1)  # [P, T+1, 5]
    obj_boxes = np.concatenate([fc.current[:, None], fc.boxes], axis=1)  # [N, T+1, 5]
    speed = np.concatenate([np.full((len(kin.v), 1), ctx.ego.speed_mps), kin.v], axis=1)  # [P, T+1]
    near = objects_near(ego_boxes, obj_boxes)  # an object that never comes near any proposal touches none
    ip, io, ego, obj, v_ego = first_contacts(ego_boxes, obj_boxes[near], speed, weights.collision_substeps)
    io = near[io]
    keep = ~rectangles_overlap(ego_now, fc.current)[io]  # overlapping now: nothing the plan can change
    ip, io, ego, obj, v_ego = ip[keep], io[keep], ego[keep], obj[keep], v_ego[keep]
    rel = obj[:, :2] - ego[:, :2]
    along = np.cos(ego[:, 2]) * rel[:, 0] + np.sin(ego[:, 2]) * rel[:, 1]  # object centre ahead of the ego's (+)
    standing = v_ego < weights.standing_mps
    same_way = np.abs(wrap_angle(obj[:, 2] - ego[:, 2])) < weights.rear_end_heading_rad
    rear_ended = (along < 0.0) & same_way & (v_ego <= fc.speed_mps[io])
    fault = ~(standing | rear_ended)
    out[ip[fault]] = 0.0
    return out


def objects_near(ego: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """Indices ``[N']`` of the objects ``obj [N, K, 5]`` whose box centres come within the two largest
    bounding-circle radii of the bounds of all proposals' centres ``ego [P, K, 5]``: every object that can touch a
    proposal, at a sample or between two (a centre moving linearly stays inside its samples' bounds)."""
    lo, hi = ego[..., :2].reshape(-1, 2).min(axis=0), ego[..., :2].reshape(-1, 2).max(axis=0)
    grow = 0.5 * (np.hypot(ego[..., 3], ego[..., 4]).max() + np.hypot(obj[..., 3], obj[..., 4]).max(axis=1))
    o_lo, o_hi = obj[..., :2].min(axis=1), obj[..., :2].max(axis=1)  # [N, 2]
    apart = (o_hi < lo - grow[:, None]) | (o_lo > hi + grow[:, None])
    return np.flatnonzero(~apart.any(axis=1))


def first_contacts(ego_boxes: np.ndarray, obj_boxes: np.ndarray, speed_mps: np.ndarray,
                   substeps: int) -> tuple[np.ndarray, ...]:
    """Each (proposal, object) pair's first contact after now, between the samples too.

    ``ego_boxes [P, K, 5]``, ``obj_boxes [N, K, 5]`` at the same K times (index 0 = now, not tested), the ego
    ``speed_mps [P, K]``. Inside each interval the boxes move linearly and are tested at ``substeps`` fractions
    (1 = the samples only). Only pairs whose bounding circles come close enough during an interval (closest
    approach of the linearly moving centres) are tested, so the sub-step tests cost little.
    Returns ``ip, io [C]`` (the pairs that touch), the ego and object boxes ``[C, 5]`` and the ego speed ``[C]`` at
    first contact.
    """
    dx = ego_boxes[:, None, :, 0] - obj_boxes[None, :, :, 0]  # [P, N, K]; x and y apart: contiguous and fast
    dy = ego_boxes[:, None, :, 1] - obj_boxes[None, :, :, 1]
    x0, y0 = dx[..., :-1], dy[..., :-1]
    mx, my = dx[..., 1:] - x0, dy[..., 1:] - y0  # change of the offset over each interval
    u = np.clip(-(x0 * mx + y0 * my) / np.maximum(mx * mx + my * my, 1e-12), 0.0, 1.0)
    closest = np.hypot(x0 + u * mx, y0 + u * my)  # [P, N, K - 1]
    reach = 0.5 * (np.hypot(ego_boxes[:, None, 1:, 3], ego_boxes[:, None, 1:, 4])
                   + np.hypot(obj_boxes[None, :, 1:, 3], obj_boxes[None, :, 1:, 4]))
    ip, io, ik = np.nonzero(closest <= reach)
    empty = np.zeros(0, dtype=int)
    if not len(ip):
        return empty, empty, np.zeros((0, 5)), np.zeros((0, 5)), np.zeros(0)
    frac = np.arange(1, substeps + 1) / substeps  # [S]: the interval's end is the next sample
    ego = _lerp_boxes(ego_boxes[ip, ik], ego_boxes[ip, ik + 1], frac)  # [C, S, 5]
    obj = _lerp_boxes(obj_boxes[io, ik], obj_boxes[io, ik + 1], frac)
    touch = rectangles_overlap(ego, obj)  # [C, S]
    hit = touch.any(axis=1)
    if not hit.any():
        return empty, empty, np.zeros((0, 5)), np.zeros((0, 5)), np.zeros(0)
    ip, io, ik, touch, ego, obj = ip[hit], io[hit], ik[hit], touch[hit], ego[hit], obj[hit]
    js = np.argmax(touch, axis=1)
    when = ik * substeps + js  # sub-step index of the contact: the smallest one per pair decides
    order = np.lexsort((when, io, ip))
    ip, io, ik, js, ego, obj = ip[order], io[order], ik[order], js[order], ego[order], obj[order]
    first = np.ones(len(ip), dtype=bool)
    first[1:] = (ip[1:] != ip[:-1]) | (io[1:] != io[:-1])
    ip, io, ik, js, ego, obj = ip[first], io[first], ik[first], js[first], ego[first], obj[first]
    rows = np.arange(len(ip))
    v = speed_mps[ip, ik] + frac[js] * (speed_mps[ip, ik + 1] - speed_mps[ip, ik])
    return ip, io, ego[rows, js], obj[rows, js], v


def _lerp_boxes(a: np.ndarray, b: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Boxes ``[C, 5]`` -> ``[C, S, 5]`` at fractions ``frac [S]`` from ``a`` to ``b`` (yaw the shortest way round,
    sizes of ``a``)."""
    step = b - a
    step[:, 2] = wrap_angle(step[:, 2])
    out = a[:, None] + frac[None, :, None] * step[:, None]
    out[..., 3:] = a[:, None, 3:]
    return out


def drivable_area(kin: _Kinematics, ctx: ScoringContext, weights: ScoreWeights) -> np.ndarray:
    """0 when at some waypoint more footprint corners leave the road (lanes and drivable polygons) than leave it
    now, else 1 (an ego already partly off the road can still drive back). ``[P]``"""
    if ctx.surface is None:
        return np.ones(len(kin.v))
    now = boxes_corners(_ego_box_now(ctx)[None])[0]  # [4, 2]
    corners = np.concatenate([boxes_corners(kin.boxes.reshape(-1, 5)).reshape(-1, 2), now])  # [P*T*4 + 4, 2]
    off = ~on_road(ctx.surface, corners, weights.road_tolerance_m, chunk=600)
    count = off[:-4].reshape(kin.v.shape + (4,)).sum(axis=-1)  # [P, T]
    return (count.max(axis=1) <= off[-4:].sum()).astype(np.float64)


def lane_lookup(lanes: LocalLanes, xy: np.ndarray, yaw: np.ndarray, chunk: int = 256,
                max_pairs: int = 100_000) -> tuple[np.ndarray, ...]:
    """Per point ``[Q]``: distance to the nearest lane segment heading within 90 deg of ``yaw`` (inf if none within
    a lane width), that segment's speed limit (inf if none), wrong-way (on some lane but on none in its direction),
    that segment's half width.

    Points are taken in one pass when they times the segments near them are at most ``max_pairs``, else in
    spatially compact chunks, each against only the segments near its bounding box."""
    q = len(xy)
    dist_out, limit_out = np.full(q, np.inf), np.full(q, np.inf)
    wrong_out, half_out = np.zeros(q, dtype=bool), np.ones(q)
    if len(lanes.start) == 0 or q == 0:
        return dist_out, limit_out, wrong_out, half_out
    reach = 2.0 * lanes.half_width_m
    lo = np.minimum(lanes.start, lanes.end) - reach[:, None]
    hi = np.maximum(lanes.start, lanes.end) + reach[:, None]

    def near_box(pts: np.ndarray) -> np.ndarray:
        box_lo, box_hi = pts.min(axis=0), pts.max(axis=0)
        return np.flatnonzero((hi[:, 0] >= box_lo[0]) & (lo[:, 0] <= box_hi[0]) & (hi[:, 1] >= box_lo[1])
                              & (lo[:, 1] <= box_hi[1]))

    # one pass when small enough (the answers do not depend on the chunks: segments beyond reach never count)
    one_pass = q * max(1, len(near_box(xy))) <= max_pairs
    for idx in [np.arange(q)] if one_pass else spatial_chunks(xy, chunk):
        pts, ang = xy[idx], yaw[idx]
        near = near_box(pts)
        if len(near) == 0:
            continue
        _, gx, gy = point_segment_components(pts, lanes.start[near], lanes.end[near])  # [C, S] each
        dist = np.sqrt(gx * gx + gy * gy)
        half = lanes.half_width_m[near][None]
        aligned = np.cos(lanes.heading_rad[near][None] - ang[:, None]) > 0.0
        on = dist <= half
        wrong_out[idx] = on.any(axis=1) & ~(on & aligned).any(axis=1)
        masked = np.where(aligned & (dist <= 2.0 * half), dist, np.inf)
        best = np.argmin(masked, axis=1)
        rows = np.arange(len(idx))
        found = np.isfinite(masked[rows, best])
        dist_out[idx] = masked[rows, best]
        limit_out[idx] = np.where(found, lanes.speed_limit_mps[near][best], np.inf)
        half_out[idx] = np.where(found, lanes.half_width_m[near][best], 1.0)
    return dist_out, limit_out, wrong_out, half_out


def driving_direction(kin: _Kinematics, ctx: ScoringContext, wrong_way: np.ndarray,
                      weights: ScoreWeights) -> np.ndarray:
    """1 / 0.5 / 0 by the distance (m) driven on lanes of the opposite direction only. ``wrong_way [P, T]``."""
    start = np.broadcast_to([ctx.ego.x_m, ctx.ego.y_m], (len(kin.xy), 1, 2))
    step = np.linalg.norm(np.diff(np.concatenate([start, kin.xy], axis=1), axis=1), axis=2)  # [P, T]
    against = np.sum(step * wrong_way, axis=1)
    return np.where(against < weights.wrong_way_ok_m, 1.0, np.where(against < weights.wrong_way_max_m, 0.5, 0.0))


def red_light(kin: _Kinematics, ctx: ScoringContext) -> np.ndarray:
    """0 when the front bumper crosses a red stop line (in its lane's direction) within the horizon, else 1.

    ``ctx.red_lines`` holds only the lines that bind: red, not yet passed, not in the dilemma zone."""
    out = np.ones(len(kin.v))
    if not ctx.red_lines:
        return out
    g, e = ctx.geometry, ctx.ego
    front = g.length_m - g.rear_overhang_m
    xy = kin.xy + front * np.stack([np.cos(kin.yaw), np.sin(kin.yaw)], axis=-1)
    start = np.array([e.x_m, e.y_m]) + front * np.array([math.cos(e.yaw_rad), math.sin(e.yaw_rad)])
    path = np.concatenate([np.broadcast_to(start, (len(xy), 1, 2)), xy], axis=1)  # [P, T + 1, 2]
    p0, p1 = path[:, :-1].reshape(-1, 2), path[:, 1:].reshape(-1, 2)
    for q0, q1, direction in ctx.red_lines:
        cross = segments_cross(p0, p1, q0[None], q1[None])[:, 0]
        if direction is not None:
            cross &= (p1 - p0) @ direction > 0.0
        out[cross.reshape(len(xy), -1).any(axis=1)] = 0.0
    return out


def progress(kin: _Kinematics, ctx: ScoringContext, admissible: np.ndarray, weights: ScoreWeights) -> np.ndarray:
    """Progress along the route (forward ego-frame distance without one), over the best admissible progress."""
    if ctx.route_xy is not None and len(ctx.route_xy) >= 2:
        e = ctx.ego
        s_end, _ = project(kin.xy[:, -1], ctx.route_xy)
        s_now, _ = project(np.array([[e.x_m, e.y_m]]), ctx.route_xy)
        gain = s_end - s_now[0]
    else:
        rel = kin.xy[:, -1] - [ctx.ego.x_m, ctx.ego.y_m]
        gain = rel @ np.array([math.cos(ctx.ego.yaw_rad), math.sin(ctx.ego.yaw_rad)])
    gain = np.maximum(gain, 0.0)
    best = float(gain[admissible].max()) if admissible.any() else 0.0
    if best < weights.progress_min_m:
        return np.ones(len(gain))
    return np.clip(gain / best, 0.0, 1.0)


def time_to_collision(kin: _Kinematics, ctx: ScoringContext, weights: ScoreWeights) -> np.ndarray:
    """0 when the ego, moving on at its speed and heading for one of ``ttc_horizons_s``, would hit an object ahead
    of it (at that later time), else 1. ``[P]``"""
    fc = ctx.forecast
    out = np.ones(len(kin.v))
    if not len(fc):
        return out
    t = kin.v.shape[1]
    shifts = [(h, max(1, int(round(h / ctx.dt_s)))) for h in weights.ttc_horizons_s]
    shifts = [(h, k) for h, k in shifts if k < t]
    if not shifts:
        return out
    # every horizon in one overlap test (one numpy pass instead of one per horizon): the moved ego boxes of all
    # horizons side by side along the time axis, each against the objects ``shift`` steps later
    moved, objects, step = [], [], []
    for horizon, shift in shifts:
        box = kin.boxes[:, :-shift].copy()
        travel = kin.v[:, :-shift] * horizon
        box[..., 0] += travel * np.cos(box[..., 2])
        box[..., 1] += travel * np.sin(box[..., 2])
        moved.append(box)
        objects.append(fc.boxes[:, shift:])
        step.append(np.arange(t - shift))
    moved_all = np.concatenate(moved, axis=1)  # [P, sum(T - shift), 5]
    hit = overlaps(moved_all, np.concatenate(objects, axis=1))
    ip, it, io = np.nonzero(hit)
    if not len(ip):
        return out
    offset = np.concatenate([np.full(t - shift, shift) for _, shift in shifts])  # [sum(T - shift)]
    at = np.concatenate(step)[it]  # the waypoint each moved box started from
    rel = fc.boxes[io, at + offset[it], :2] - moved_all[ip, it, :2]
    yaw = moved_all[ip, it, 2]
    ahead = np.cos(yaw) * rel[:, 0] + np.sin(yaw) * rel[:, 1] > 0.0
    bad = ahead & (kin.v[ip, at] >= weights.stopped_mps)
    out[ip[bad]] = 0.0
    return out


def comfort(trajs_ego: np.ndarray, ctx: ScoringContext, weights: ScoreWeights) -> np.ndarray:
    """Share of the comfort bounds (acceleration, jerk, yaw rate, yaw acceleration) the proposal keeps. ``[P]``"""
    dt = ctx.dt_s
    v = np.concatenate([np.full((len(trajs_ego), 1), max(0.0, ctx.ego.speed_mps)), trajs_ego[..., 3]], axis=1)
    yaw = np.concatenate([np.zeros((len(trajs_ego), 1)), trajs_ego[..., 2]], axis=1)
    accel = np.diff(v, axis=1) / dt
    jerk = np.diff(accel, axis=1) / dt
    yaw_rate = wrap_angle(np.diff(yaw, axis=1)) / dt
    yaw_accel = np.diff(yaw_rate, axis=1) / dt
    checks = [
        (accel <= weights.max_accel_mps2).all(axis=1) & (accel >= -weights.max_decel_mps2).all(axis=1),
        (np.abs(jerk) <= weights.max_jerk_mps3).all(axis=1),
        (np.abs(yaw_rate) <= weights.max_yaw_rate_radps).all(axis=1),
        (np.abs(yaw_accel) <= weights.max_yaw_accel_radps2).all(axis=1),
    ]
    return np.mean(np.stack(checks).astype(np.float64), axis=0)


def lane_keeping(lateral_m: np.ndarray, half_width_m: np.ndarray) -> np.ndarray:
    """Mean over waypoints of ``1 - distance to the lane centre / half the lane width`` (1 where no lane in the
    ego's direction is near: junctions, open areas). ``lateral_m [P, T]``."""
    per_point = np.where(np.isfinite(lateral_m), np.clip(1.0 - lateral_m / half_width_m, 0.0, 1.0), 1.0)
    return per_point.mean(axis=1)


def speed_limit(v: np.ndarray, limit_mps: np.ndarray, weights: ScoreWeights) -> np.ndarray:
    """1 minus the mean speed excess over the local limit, scaled by ``speed_excess_scale_mps``. ``[P]``"""
    excess = np.where(np.isfinite(limit_mps), np.maximum(0.0, v - limit_mps), 0.0)
    return np.clip(1.0 - excess.mean(axis=1) / weights.speed_excess_scale_mps, 0.0, 1.0)


def learned_cost(trajs_ego: np.ndarray, ctx: ScoringContext, weights: ScoreWeights) -> np.ndarray | None:
    """``1 - expected cost`` of the footprint under the temporal cost maps (waypoint k reads map k), blended with
    the route SVF at the rear axle as a prior. None without cost maps. ``[P]``

    Cell geometry as the planner publishes it (``PlanningPipeline._grid``): a cost cell covers ``stride x stride``
    BEV pixels, so BEV pixel (col, row) lies in cell ``floor((col + 0.5) / stride)``."""
    out = ctx.backend
    if out is None or out.cost_maps is None or ctx.raster is None:
        return None
    maps = np.asarray(out.cost_maps, dtype=np.float64)
    p, t = trajs_ego.shape[:2]
    samples = _footprint_samples(trajs_ego, ctx.geometry)  # [P, T, S, 2]
    k = np.minimum(np.arange(t), len(maps) - 1)
    cost = _grid_values(maps, samples, np.broadcast_to(k[None, :, None], samples.shape[:3]), out.grid_stride_px,
                        ctx.raster, weights.outside_cost)
    value = 1.0 - cost.mean(axis=(1, 2))
    if out.route_svf is None or weights.svf_prior <= 0:
        return value
    svf = _grid_values(np.asarray(out.route_svf, dtype=np.float64)[None], trajs_ego[..., None, :2],
                       np.zeros((p, t, 1), dtype=int), out.svf_stride_px, ctx.raster, 0.0)
    return (1.0 - weights.svf_prior) * value + weights.svf_prior * svf.mean(axis=(1, 2))


def _footprint_samples(trajs_ego: np.ndarray, geometry: VehicleGeometry, n: int = 3) -> np.ndarray:
    """Ego-frame points ``[P, T, n*n, 2]`` on an ``n x n`` grid over the vehicle box at each waypoint."""
    u = (np.arange(n) + 0.5) / n - 0.5
    along = (geometry.center_offset_m + u[:, None] * geometry.length_m + 0.0 * u[None, :]).ravel()
    across = (0.0 * u[:, None] + u[None, :] * geometry.width_m).ravel()
    x, y, yaw = trajs_ego[..., 0:1], trajs_ego[..., 1:2], trajs_ego[..., 2:3]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([x + c * along - s * across, y + s * along + c * across], axis=-1)


def _grid_values(maps: np.ndarray, points: np.ndarray, layer: np.ndarray, stride: float, raster: object,
                 outside: float) -> np.ndarray:
    """Values of ``maps [L, h, w]`` at ego-frame ``points [..., 2]`` on ``layer [...]``; ``outside`` off the grid."""
    pix = ego_to_pixel(points.reshape(-1, 2), raster)
    col = np.floor((pix[:, 0] + 0.5) / stride).astype(np.int64)
    row = np.floor((pix[:, 1] + 0.5) / stride).astype(np.int64)
    lay = layer.reshape(-1)
    inside = (row >= 0) & (row < maps.shape[1]) & (col >= 0) & (col < maps.shape[2])
    vals = np.full(len(col), outside, dtype=np.float64)
    vals[inside] = maps[lay[inside], row[inside], col[inside]]
    return vals.reshape(points.shape[:-1])
