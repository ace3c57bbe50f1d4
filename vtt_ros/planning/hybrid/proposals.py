"""Proposals for one frame, all rolled out through the kinematic bicycle so the MPC can track them.

- ``vtt``: the learned trajectory (when a backend output is given);
- ``lane``: the ego lane and, where the route allows, its neighbours, at a few lateral offsets, times several
  speed profiles: an IDM towards a fraction of the target speed (lane limit, capped for curves) behind the lead
  agent of that path or a red / yellow stop line that can still be stopped for;
- ``previous``: the previously selected plan, shifted to the current time;
- ``stop``: a comfortable and a firm stop along the ego lane.

Every proposal is a reference path plus a reference speed; :func:`rollout` drives the bicycle along it
(pure pursuit, speed tracking) with ``|curvature| <= max_curvature_1pm`` and ``|accel| <= max_abs_accel_mps2``.
Output waypoints ``[P, T, 4]`` (x m, y m, yaw rad, v m/s) in the ego frame at ``dt_s * (k + 1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vtt_ros.control.bicycle import rk4_components
from vtt_ros.geometry import crossing_arc, dedupe, point_at, project, world_to_ego, wrap_angle
from vtt_ros.planning.hybrid.forecast import Forecast
from vtt_ros.planning.hybrid.lanes import LaneGraph
from vtt_ros.scene import EgoState, LaneMap, LightState, TrafficLightsFrame, Trajectory, VehicleGeometry

PATH_LENGTH_M = 150.0  # reference paths are sampled this far (6 s at 25 m/s)


@dataclass
class ProposalConfig:
    """Proposal generation and rollout parameters (units in the names)."""

    steps: int = 12
    dt_s: float = 0.5
    substep_s: float = 0.25  # bicycle integration step (RK4)
    lateral_offsets_m: tuple[float, ...] = (0.0, -0.5, 0.5)  # centre first: it wins ties
    speed_fractions: tuple[float, ...] = (1.0, 0.8, 0.6, 0.4, 0.2)  # of the target speed
    neighbour_lanes: bool = True
    idm_accel_mps2: float = 1.5  # IDM a
    idm_decel_mps2: float = 2.0  # IDM b (comfortable)
    time_headway_s: float = 1.5
    min_gap_m: float = 2.0
    accel_exponent: float = 4.0
    max_lat_accel_mps2: float = 2.0  # curve speed
    lookahead_m: float = 80.0  # leaders, stop lines and curves farther along a path are ignored
    corridor_margin_m: float = 0.3  # an object is on a path when its centre is within half widths + this
    stop_margin_m: float = 1.0  # the front bumper stops this far before a red line
    max_stop_decel_mps2: float = 4.0  # a line needing more to stop for is passed (dilemma zone)
    default_speed_limit_mps: float = 13.89
    stop_decel_mps2: float = 3.0
    hard_stop_decel_mps2: float = 4.0
    max_curvature_1pm: float = 0.2
    max_abs_accel_mps2: float = 4.0
    path_step_m: float = 1.0
    pursuit_base_m: float = 3.0  # pure-pursuit look-ahead = base + gain * v, m
    pursuit_gain_s: float = 0.6
    route_corridor_m: float = 5.0  # a neighbour lane is allowed when it stays this close to the route


@dataclass
class ProposalSet:
    """Rolled-out proposals: ``trajectories [P, T, 4]`` ego frame; one label, kind and limiter per proposal."""

    trajectories: np.ndarray
    labels: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)  # "vtt", "lane", "previous", "stop"
    limiters: list[str] = field(default_factory=list)  # what bounds the speed: "free", "lead:<id>", "red_light:<id>"

    def __len__(self) -> int:
        return len(self.labels)


@dataclass
class _Reference:
    path_ego: np.ndarray  # [K, 2] any polyline, ego frame
    v_ref: np.ndarray  # [n_sub + 1] m/s at substep times 0..horizon
    label: str
    kind: str
    limiter: str = "free"
    uniform: bool = False  # path_ego is already sampled every path_step_m from 0 to PATH_LENGTH_M


def generate(ego: EgoState, graph: LaneGraph, lane_map: LaneMap | None, route_xy: np.ndarray | None,
             objects: Forecast, lights: TrafficLightsFrame | None, vtt_ego: np.ndarray | None,
             previous: Trajectory | None, cfg: ProposalConfig, geometry: VehicleGeometry,
             previous_limiter: str = "free") -> ProposalSet:
    """All proposals of one frame (see the module doc), rolled out from ``ego``; ``previous_limiter`` is what
    bounded the previous plan's speed (its limiter carries over with it)."""
    t_sub = _substep_times(cfg)
    v0 = max(0.0, float(ego.speed_mps))
    refs: list[_Reference] = []
    if vtt_ego is not None and np.all(np.isfinite(vtt_ego)):
        refs.append(_from_waypoints(vtt_ego, v0, t_sub, cfg, "vtt", "vtt"))
    lanes = _candidate_lanes(ego, graph, route_xy, cfg)
    paths = [(relation, index, graph.path(index, _s_on(graph, index, ego),
                                          _path_length(v0, graph.lanes[index], cfg), route_xy))
             for relation, index in lanes]
    ego_path = paths[0][2] if paths else None
    if not lanes:  # no lane fits: straight ahead at the default limit, still behind leaders and red lines
        ahead = np.array([[ego.x_m, ego.y_m], [ego.x_m + math.cos(ego.yaw_rad), ego.y_m + math.sin(ego.yaw_rad)]])
        paths = [("straight", None, ahead)]
    plans = [_lane_speed_plan(ego, path, graph, index, lane_map, objects, lights, cfg, geometry)
             for _, index, path in paths]
    profiles = _idm(v0, [p[0] for p in plans], [p[1] for p in plans], t_sub, cfg, geometry)  # one batch: all lanes
    for (relation, index, path), (_, _, limiter), speeds in zip(paths, plans, profiles, strict=True):
        refs.extend(_lane_references(ego, path, graph, index, relation, speeds, limiter, cfg))
    if previous is not None:
        refs.append(_from_previous(previous, ego, t_sub, previous_limiter))
    stop_path = world_to_ego(ego_path, ego) if ego_path is not None else np.array([[0.0, 0.0], [1.0, 0.0]])
    for name, decel in (("stop", cfg.stop_decel_mps2), ("stop_hard", cfg.hard_stop_decel_mps2)):
        refs.append(_Reference(stop_path, np.maximum(0.0, v0 - decel * t_sub), name, "stop", "stop"))
    trajs = rollout(refs, v0, cfg, geometry.wheelbase_m)
    return ProposalSet(trajs, [r.label for r in refs], [r.kind for r in refs], [r.limiter for r in refs])


def _substep_times(cfg: ProposalConfig) -> np.ndarray:
    per_step = max(1, int(round(cfg.dt_s / cfg.substep_s)))
    return np.linspace(0.0, cfg.steps * cfg.dt_s, cfg.steps * per_step + 1)


def _path_length(v0: float, lane: object, cfg: ProposalConfig) -> float:
    return max(v0, lane.speed_limit_mps) * cfg.steps * cfg.dt_s + 40.0


def _s_on(graph: LaneGraph, index: int, ego: EgoState) -> float:
    s, _ = project(np.array([[ego.x_m, ego.y_m]]), graph.lines[index])
    return float(s[0])


def _candidate_lanes(ego: EgoState, graph: LaneGraph, route_xy: np.ndarray | None,
                     cfg: ProposalConfig) -> list[tuple[str, int]]:
    """(relation, lane index): the ego lane first, then the neighbours the route allows."""
    if not len(graph):
        return []
    xy = np.array([ego.x_m, ego.y_m])
    pos = graph.locate(xy, ego.yaw_rad)
    if pos is None:  # between lanes (mid lane change) or just off one: the nearest within a lane width
        pos = graph.locate(xy, ego.yaw_rad, max_lateral_m=float(max(ln.width_m for ln in graph.lanes)))
    if pos is None:
        return []
    out = [("ego", pos.index)]
    if cfg.neighbour_lanes:
        for side, k in graph.neighbours(pos.index, pos.s_m).items():
            if _route_allows(graph, k, ego, route_xy, cfg):
                out.append((side, k))
    return out


def _route_allows(graph: LaneGraph, index: int, ego: EgoState, route_xy: np.ndarray | None,
                  cfg: ProposalConfig) -> bool:
    """A neighbour lane is an option when there is no route or its next 50 m stay near the route."""
    if route_xy is None or len(route_xy) < 2:
        return True
    path = graph.path(index, _s_on(graph, index, ego), 60.0, route_xy)
    xy, _ = point_at(path, np.arange(10.0, 51.0, 10.0))
    _, dist = project(xy, route_xy)
    return bool(dist.max() <= cfg.route_corridor_m)


def _lane_speed_plan(ego: EgoState, path: np.ndarray, graph: LaneGraph, index: int | None, lane_map: LaneMap | None,
                     objects: Forecast, lights: TrafficLightsFrame | None, cfg: ProposalConfig,
                     geometry: VehicleGeometry) -> tuple[np.ndarray, list[tuple[float, float]], str]:
    """What bounds the speed on one lane path: target speeds ``[F]`` (m/s, the speed fractions of the lane limit
    or the curve speed), the leaders (arc position m, speed m/s) and the nearest one's name."""
    limit = graph.lanes[index].speed_limit_mps if index is not None else cfg.default_speed_limit_mps
    target = min(limit, _curve_speed(path, cfg))
    leaders, limiter = _leaders(ego, path, objects, lights, lane_map, graph, cfg, geometry)
    return np.asarray(cfg.speed_fractions, dtype=np.float64) * target, leaders, limiter


def _lane_references(ego: EgoState, path: np.ndarray, graph: LaneGraph, index: int | None, relation: str,
                     speeds: np.ndarray, limiter: str, cfg: ProposalConfig) -> list[_Reference]:
    """Offsets x speed profiles ``speeds [F, n + 1]`` on one lane path (map frame, from the ego's projection)."""
    xy, heading = point_at(path, np.arange(0.0, PATH_LENGTH_M, cfg.path_step_m))  # already as rollout samples
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    lane_id = graph.lanes[index].lane_id if index is not None else -1
    out = []
    for offset in cfg.lateral_offsets_m:
        local = world_to_ego(xy + offset * normal, ego)
        for frac, v_ref in zip(cfg.speed_fractions, speeds, strict=True):
            label = f"lane {lane_id} {relation} {offset:+.1f}m {frac:.0%}"
            out.append(_Reference(local, v_ref, label, "lane", limiter, uniform=True))
    return out


def _curve_speed(path: np.ndarray, cfg: ProposalConfig) -> float:
    """Speed (m/s) that keeps the lateral acceleration on every curve within the look-ahead, previewed with the
    comfortable deceleration."""
    s = np.arange(0.0, cfg.lookahead_m, 2.0)
    _, heading = point_at(path, s)
    kappa = np.abs(wrap_angle(np.diff(heading))) / 2.0
    with np.errstate(divide="ignore"):
        v_curve = np.sqrt(cfg.max_lat_accel_mps2 / kappa)
    return float(np.min(np.sqrt(v_curve ** 2 + 2.0 * cfg.idm_decel_mps2 * s[1:]))) if len(kappa) else math.inf


def _leaders(ego: EgoState, path: np.ndarray, objects: Forecast, lights: TrafficLightsFrame | None,
             lane_map: LaneMap | None, graph: LaneGraph, cfg: ProposalConfig,
             geometry: VehicleGeometry) -> tuple[list[tuple[float, float]], str]:
    """Obstacles on a path as (arc position of their rear m, speed along the path m/s), and the nearest one's name.

    Arc positions are from the ego's projection (the path's first point)."""
    out: list[tuple[float, float, str]] = []
    if len(objects):
        s, dist = project(objects.current[:, :2], path)
        _, heading = point_at(path, s)
        reach = 0.5 * (geometry.width_m + objects.current[:, 4]) + cfg.corridor_margin_m
        for k in np.flatnonzero((dist <= reach) & (s > 0.0) & (s <= cfg.lookahead_m)):
            along = max(0.0, objects.speed_mps[k] * math.cos(objects.current[k, 2] - heading[k]))
            out.append((float(s[k] - objects.current[k, 3] / 2), along, f"lead:{objects.track_ids[k]}"))
    out.extend(_red_lines(ego, path, lights, lane_map, graph, cfg, geometry))
    if not out:
        return [], "free"
    out.sort(key=lambda o: o[0])
    return [(s, v) for s, v, _ in out], out[0][2]


def _red_lines(ego: EgoState, path: np.ndarray, lights: TrafficLightsFrame | None, lane_map: LaneMap | None,
               graph: LaneGraph, cfg: ProposalConfig, geometry: VehicleGeometry) -> list[tuple[float, float, str]]:
    """Red or yellow stop lines the path crosses in their lane's direction and that can still be stopped for,
    as virtual standing leaders placed so that the IDM's minimum gap ends the front bumper ``stop_margin_m``
    before the line."""
    if lights is None or lane_map is None:
        return []
    front_m = geometry.length_m - geometry.rear_overhang_m
    out = []
    for stop in lane_map.stop_lines:
        if not stop.signalised or len(stop.points) != 2:
            continue
        if lights.state_of(stop.stop_line_id) not in (LightState.RED, LightState.YELLOW):
            continue
        s_stop = crossing_arc(path[: _points_within(path, cfg.lookahead_m + 10.0)], stop.points[0], stop.points[1])
        if s_stop is None or not stop_applies(graph, stop, path, s_stop):
            continue
        gap = s_stop - cfg.stop_margin_m - front_m
        needed = ego.speed_mps ** 2 / (2.0 * max(gap, 0.1))
        if gap < -cfg.stop_margin_m or (needed > cfg.max_stop_decel_mps2 and gap > 0.5):
            continue  # already over the line, or too late to stop: go
        out.append((s_stop - cfg.stop_margin_m + cfg.min_gap_m, 0.0, f"red_light:{stop.stop_line_id}"))
    return out


def _points_within(path: np.ndarray, length_m: float) -> int:
    steps = np.hypot(*np.diff(path, axis=0).T)
    return int(np.searchsorted(np.cumsum(steps), length_m)) + 2


def stop_applies(graph: LaneGraph, stop: object, path: np.ndarray, s_stop: float) -> bool:
    """True when the path crosses ``stop`` in the direction of the lane it controls (or that lane is unknown)."""
    k = graph.index_of.get(stop.lane_id)
    if k is None:
        return True
    _, lane_heading = point_at(graph.lines[k], project(stop.center[None], graph.lines[k])[0])
    _, path_heading = point_at(path, np.array([s_stop]))
    return bool(math.cos(lane_heading[0] - path_heading[0]) > 0.0)


def _idm(v0: float, targets: list[np.ndarray], leaders: list[list[tuple[float, float]]], t_sub: np.ndarray,
         cfg: ProposalConfig, geometry: VehicleGeometry) -> list[np.ndarray]:
    """IDM speed profiles at ``t_sub``, per lane ``[F, n + 1]`` (m/s): towards each of that lane's ``targets [F]``
    behind that lane's ``leaders``. All lanes in one batch (padded, masked leaders): the loop over sub-steps costs
    numpy calls, not elements."""
    front_m = geometry.length_m - geometry.rear_overhang_m
    rows = [len(t) for t in targets]
    width = max([len(lead) for lead in leaders] + [0])
    lead_s, lead_v = np.zeros((sum(rows), width)), np.zeros((sum(rows), width))
    valid = np.zeros((sum(rows), width), dtype=bool)
    start = 0
    for count, lead in zip(rows, leaders, strict=True):
        if lead:
            arr = np.array(lead, dtype=np.float64).reshape(-1, 2)
            lead_s[start:start + count, :len(arr)], lead_v[start:start + count, :len(arr)] = arr[:, 0], arr[:, 1]
            valid[start:start + count, :len(arr)] = True
        start += count
    goal = np.maximum(np.concatenate(targets) if targets else np.zeros(0), 0.1)
    s = np.zeros(len(goal))
    v = np.full(len(goal), v0)
    out = [v]
    brake = 2.0 * math.sqrt(cfg.idm_accel_mps2 * cfg.idm_decel_mps2)
    for t, h in zip(t_sub[:-1], np.diff(t_sub), strict=True):
        free = 1.0 - (v / goal) ** cfg.accel_exponent
        interaction = np.zeros_like(v)
        if width:
            gap = lead_s + lead_v * t - s[:, None] - front_m  # [F, L]
            vc = v[:, None]
            s_star = cfg.min_gap_m + np.maximum(0.0, vc * cfg.time_headway_s + vc * (vc - lead_v) / brake)
            # a lane without leaders has no interaction (0); with leaders, the strongest (every ratio is >= 0)
            interaction = np.max(np.where(valid, (s_star / np.maximum(gap, 0.1)) ** 2, 0.0), axis=1)
        accel = np.clip(cfg.idm_accel_mps2 * (free - interaction), -cfg.max_abs_accel_mps2, cfg.idm_accel_mps2)
        v_next = np.maximum(0.0, v + accel * h)
        s = s + 0.5 * (v + v_next) * h
        v = v_next
        out.append(v)
    profiles = np.stack(out, axis=1)
    return np.split(profiles, np.cumsum(rows)[:-1]) if rows else []


def _from_waypoints(traj_ego: np.ndarray, v0: float, t_sub: np.ndarray, cfg: ProposalConfig, label: str,
                    kind: str) -> _Reference:
    """A reference from waypoints ``[T, 4]`` (ego frame at ``dt_s * (k + 1)``)."""
    t = cfg.dt_s * np.arange(1, len(traj_ego) + 1)
    path = np.vstack([[0.0, 0.0], traj_ego[:, :2]])
    v_ref = np.interp(t_sub, np.concatenate([[0.0], t]), np.concatenate([[v0], np.maximum(traj_ego[:, 3], 0.0)]))
    return _Reference(_with_heading_tail(path, traj_ego[-1, 2]), v_ref, label, kind)


def _from_previous(previous: Trajectory, ego: EgoState, t_sub: np.ndarray, limiter: str) -> _Reference:
    """The previous plan (map) shifted to ``ego.stamp_ns``: its remaining path, its speeds at the new times."""
    elapsed_s = (ego.stamp_ns - previous.stamp_ns) / 1e9
    path = world_to_ego(previous.xy_m, ego)
    ahead = path[:, 0] > 0.0
    path = np.vstack([[0.0, 0.0], path[ahead]]) if ahead.any() else np.array([[0.0, 0.0], [1.0, 0.0]])
    tail_yaw = float(previous.yaw_rad[-1] - ego.yaw_rad)
    v_ref = np.interp(t_sub + elapsed_s, previous.t_s, np.maximum(previous.speed_mps, 0.0))
    v_ref[0] = max(0.0, float(ego.speed_mps))
    return _Reference(_with_heading_tail(path, tail_yaw), v_ref, "previous", "previous", limiter)


def _with_heading_tail(path: np.ndarray, yaw_rad: float) -> np.ndarray:
    """``path`` plus a point 1 m on along ``yaw_rad`` (a standing plan keeps a direction to extend along)."""
    tail = path[-1] + np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    return np.vstack([path, tail])


def rollout(refs: list[_Reference], v0: float, cfg: ProposalConfig, wheelbase_m: float) -> np.ndarray:
    """Drive the bicycle from the ego (origin, heading 0, speed ``v0``) along every reference at once.

    Pure pursuit on each path resampled every ``path_step_m`` (curvature clipped), acceleration tracking the
    reference speed (clipped). Returns ``[P, T, 4]`` at ``dt_s * (k + 1)``.
    """
    paths = np.stack([r.path_ego if r.uniform else _resample(r.path_ego, cfg) for r in refs])  # [P, M, 2]
    v_ref = np.stack([r.v_ref for r in refs])  # [P, n + 1]
    n_sub = v_ref.shape[1] - 1
    per_step = n_sub // cfg.steps
    h = cfg.steps * cfg.dt_s / n_sub
    rows = np.arange(len(refs))
    px, py = paths[..., 0], paths[..., 1]  # [P, M] each: x and y apart, no [P, W, 2] temporaries
    x, y, yaw = np.zeros(len(refs)), np.zeros(len(refs)), np.zeros(len(refs))
    v = np.full(len(refs), float(v0))
    out = np.zeros((len(refs), cfg.steps, 4))
    near = np.zeros(len(refs), dtype=int)
    window = np.arange(int(np.ceil(40.0 * h / cfg.path_step_m)) + 2)  # <= 40 m/s
    last = paths.shape[1] - 1
    for i in range(n_sub):
        # the nearest path point moves forward only, by at most one substep of travel
        cand = np.minimum(near[:, None] + window[None], last)  # [P, W]
        gx, gy = px[rows[:, None], cand] - x[:, None], py[rows[:, None], cand] - y[:, None]
        near = cand[rows, np.argmin(gx ** 2 + gy ** 2, axis=1)]
        ahead_m = cfg.pursuit_base_m + cfg.pursuit_gain_s * v
        target = np.minimum(near + np.ceil(ahead_m / cfg.path_step_m).astype(int), last)
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = px[rows, target] - x, py[rows, target] - y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        kappa = np.clip(2.0 * ly / np.maximum(lx ** 2 + ly ** 2, 1e-6), -cfg.max_curvature_1pm, cfg.max_curvature_1pm)
        accel = np.clip((v_ref[:, i + 1] - v) / h, -cfg.max_abs_accel_mps2, cfg.max_abs_accel_mps2)
        accel = np.where((v <= 0.0) & (accel < 0.0), 0.0, accel)  # the brake holds, it does not reverse
        x, y, yaw, v = rk4_components(x, y, yaw, v, accel, np.arctan(kappa * wheelbase_m), h, wheelbase_m)
        v = np.maximum(v, 0.0)
        if (i + 1) % per_step == 0:
            k = (i + 1) // per_step - 1
            out[:, k, 0], out[:, k, 1], out[:, k, 2], out[:, k, 3] = x, y, yaw, v
    return out


def _resample(path: np.ndarray, cfg: ProposalConfig) -> np.ndarray:
    """``path`` at every ``path_step_m`` from its start to ``PATH_LENGTH_M`` (straight on past its end)."""
    line = dedupe(path, 1e-3)
    if len(line) < 2:
        line = np.array([[0.0, 0.0], [1.0, 0.0]])
    xy, _ = point_at(line, np.arange(0.0, PATH_LENGTH_M, cfg.path_step_m))
    return xy
