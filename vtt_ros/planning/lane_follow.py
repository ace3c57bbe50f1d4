"""Rule baseline planner for the closed-loop table (ROS-free): a lane-follow planner with IDM speed control.

:class:`LaneFollowPlanner` follows the route polyline. Its speed follows the Intelligent Driver Model towards
``min(lane speed limit, curve speed)`` (the curve speed keeps ``|a_lat| <= max_lat_accel_mps2``, previewed with
the comfortable deceleration), with the nearest obstacle on the route ahead as the leader: an object whose centre
is within ``corridor_m`` of the route, or the stop line of a red light that can still be stopped for.

:func:`follow_plan` is an ideal tracker (the ego lands exactly on the plan), so that tests and crafted episodes can
drive a planner in closed loop without a controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import (
    arc_lengths,
    crossing_arc,
    dedupe,
    lane_speed_limits,
    point_at,
    project,
    segment_projections,
    stop_line_directions,
    world_to_ego,
)
from vtt_ros.scene import (
    EgoState,
    LaneMap,
    LightState,
    ObjectsFrame,
    Route,
    TrafficLightsFrame,
    VehicleGeometry,
    light_states,
)


@dataclass
class LaneFollowConfig:
    """Lane-follow / IDM parameters (units in the names)."""

    steps: int = 12
    dt_s: float = 0.5
    substep_s: float = 0.1  # integration step of the speed profile
    max_accel_mps2: float = 1.5  # IDM a
    comfort_decel_mps2: float = 2.0  # IDM b, also the curve-speed preview deceleration
    max_decel_mps2: float = 6.0  # braking is clipped to this
    max_stop_decel_mps2: float = 4.0  # a red light needing more than this to stop for is passed (dilemma zone)
    time_headway_s: float = 1.5  # IDM T
    min_gap_m: float = 2.0  # IDM s0
    accel_exponent: float = 4.0  # IDM delta
    max_lat_accel_mps2: float = 2.0  # curve speed limit
    corridor_m: float = 2.0  # object centre this close to the route is on it
    lookahead_m: float = 80.0  # obstacles and curves farther along the route are ignored
    stop_margin_m: float = 1.0  # front bumper stops this far before a red stop line
    default_speed_limit_mps: float = 13.89  # when no lane is near


@dataclass
class _Obstacle:
    """A leader on the route: arc position of its rear end (m) and its speed along the route (m/s)."""

    s_m: float
    speed_mps: float


class LaneFollowPlanner:
    """Route-following IDM baseline; :meth:`plan` returns ``[steps, 4]`` (x m, y m, yaw rad, v m/s) in the ego frame
    at ``dt_s * (k + 1)``."""

    name = "lane_follow"

    def __init__(self, lane_map: LaneMap, route: Route, cfg: LaneFollowConfig | None = None,
                 geometry: VehicleGeometry | None = None) -> None:
        self.lane_map, self.route = lane_map, route
        self.cfg = cfg or LaneFollowConfig()
        self.geometry = geometry or VehicleGeometry()
        # extended straight at both ends: the ego may start before the route or drive past its end
        self._line = _extended(dedupe(route.points), self.cfg.lookahead_m + 200.0)
        self._arc = arc_lengths(self._line)
        self._curve_speed = _curve_speeds(self._line, self.cfg.max_lat_accel_mps2)  # [N]
        self._stops = self._route_stop_lines()

    def plan(self, ego: EgoState, objects: ObjectsFrame | None = None,
             lights: TrafficLightsFrame | None = None) -> np.ndarray:
        """A 6 s plan from ``ego`` (rear axle in map) given the current objects and lights."""
        s0 = self._project_ego(ego)
        obstacles = self._obstacles(s0, ego, objects, lights)
        limit = self._desired_speed(s0, ego)
        s_path, v_path = self._speed_profile(s0, max(0.0, ego.speed_mps), limit, obstacles)
        xy, yaw = point_at(self._line, s_path)
        local = world_to_ego(xy, ego)
        rel_yaw = np.unwrap(np.concatenate([[0.0], yaw - ego.yaw_rad]))[1:]
        return np.column_stack([local, rel_yaw, v_path])

    def _project_ego(self, ego: EgoState) -> float:
        """Arc length (m) of the ego on the route, among segments heading within 90 deg of the ego (U-turns)."""
        s, dist = segment_projections(np.array([[ego.x_m, ego.y_m]]), self._line)
        seg = np.diff(self._line, axis=0)
        against = np.cos(np.arctan2(seg[:, 1], seg[:, 0]) - ego.yaw_rad) < 0
        return float(s[0, np.argmin(dist[0] + 1e3 * against)])

    # --- speed ---------------------------------------------------------------------------------------------------

    def _desired_speed(self, s0: float, ego: EgoState) -> float:
        """Lane limit at the ego, capped by every curve ahead previewed with the comfortable deceleration."""
        lane = lane_speed_limits(self.lane_map, np.array([[ego.x_m, ego.y_m]]), np.array([ego.yaw_rad]), 5.0)[0]
        lane = lane if np.isfinite(lane) else self.cfg.default_speed_limit_mps
        ahead = (self._arc >= s0) & (self._arc <= s0 + self.cfg.lookahead_m)
        if not ahead.any():
            return float(lane)
        reach = np.sqrt(self._curve_speed[ahead] ** 2 + 2 * self.cfg.comfort_decel_mps2 * (self._arc[ahead] - s0))
        return float(min(lane, reach.min()))

    def _speed_profile(self, s0: float, v0: float, v_desired: float,
                       obstacles: list[_Obstacle]) -> tuple[np.ndarray, np.ndarray]:
        """IDM integration; returns arc positions ``[steps]`` (m) and speeds ``[steps]`` (m/s) at the waypoints."""
        cfg = self.cfg
        front_m = self.geometry.length_m - self.geometry.rear_overhang_m
        n_sub = max(1, int(round(cfg.dt_s / cfg.substep_s)))
        h = cfg.dt_s / n_sub
        s, v, t = s0, v0, 0.0
        out_s, out_v = [], []
        for _ in range(cfg.steps):
            for _ in range(n_sub):
                accel = self._idm(v, v_desired, [(o.s_m + o.speed_mps * t - s - front_m, o.speed_mps)
                                                 for o in obstacles])
                v_next = max(0.0, v + accel * h)
                s += 0.5 * (v + v_next) * h
                v, t = v_next, t + h
            out_s.append(s)
            out_v.append(v)
        return np.array(out_s), np.array(out_v)

    def _idm(self, v: float, v_desired: float, leaders: list[tuple[float, float]]) -> float:
        """IDM acceleration (m/s^2) against the most constraining of ``leaders`` (gap m, speed m/s)."""
        cfg = self.cfg
        free = 1.0 - (v / max(v_desired, 0.1)) ** cfg.accel_exponent
        interaction = 0.0
        brake_scale = 2 * math.sqrt(cfg.max_accel_mps2 * cfg.comfort_decel_mps2)
        for gap_m, lead_v in leaders:
            s_star = cfg.min_gap_m + max(0.0, v * cfg.time_headway_s + v * (v - lead_v) / brake_scale)
            interaction = max(interaction, (s_star / max(gap_m, 0.1)) ** 2)
        return float(np.clip(cfg.max_accel_mps2 * (free - interaction), -cfg.max_decel_mps2, cfg.max_accel_mps2))

    # --- obstacles on the route -----------------------------------------------------------------------------------

    def _obstacles(self, s0: float, ego: EgoState, objects: ObjectsFrame | None,
                   lights: TrafficLightsFrame | None) -> list[_Obstacle]:
        return self._objects_ahead(s0, objects) + self._red_stop_lines(s0, ego, lights)

    def _objects_ahead(self, s0: float, objects: ObjectsFrame | None) -> list[_Obstacle]:
        if objects is None or not objects.objects:
            return []
        xy = np.array([[o.x_m, o.y_m] for o in objects.objects])
        s, dist = project(xy, self._line)
        _, route_yaw = point_at(self._line, s)
        out = []
        for obj, s_obj, d_obj, yaw in zip(objects.objects, s, dist, route_yaw, strict=True):
            if d_obj <= self.cfg.corridor_m and s0 < s_obj <= s0 + self.cfg.lookahead_m:
                along = max(0.0, obj.speed_mps * math.cos(obj.yaw_rad - yaw))
                out.append(_Obstacle(float(s_obj - obj.length_m / 2), along))
        return out

    def _route_stop_lines(self) -> list[tuple[int, float]]:
        """(stop line id, arc length where the route crosses it in its lane's direction), signalised only."""
        stops = [s for s in self.lane_map.stop_lines if s.signalised and len(s.points) == 2]
        directions = stop_line_directions(self.lane_map, stops)
        out = []
        for stop, direction in zip(stops, directions, strict=True):
            s = crossing_arc(self._line, stop.points[0], stop.points[1])
            if s is None:
                continue
            _, heading = point_at(self._line, np.array([s]))
            if np.isnan(direction[0]) or math.cos(heading[0]) * direction[0] + math.sin(heading[0]) * direction[1] > 0:
                out.append((stop.stop_line_id, s))
        return out

    def _red_stop_lines(self, s0: float, ego: EgoState, lights: TrafficLightsFrame | None) -> list[_Obstacle]:
        """Red (or yellow) stop lines ahead that can be stopped for at ``max_stop_decel_mps2``."""
        if lights is None or not self._stops:
            return []
        states = light_states([lights], np.array([lights.stamp_ns]), [i for i, _ in self._stops])[0]
        front_m = self.geometry.length_m - self.geometry.rear_overhang_m
        out = []
        for (_, s_stop), state in zip(self._stops, states, strict=True):
            gap = s_stop - self.cfg.stop_margin_m - (s0 + front_m)
            if state not in (LightState.RED, LightState.YELLOW) or s_stop <= s0:
                continue
            needed = ego.speed_mps ** 2 / (2 * max(gap, 0.1))
            if gap < -self.cfg.stop_margin_m or (needed > self.cfg.max_stop_decel_mps2 and gap > 0.5):
                continue  # already over the line, or too late to stop comfortably: go
            out.append(_Obstacle(s_stop - self.cfg.stop_margin_m + self.cfg.min_gap_m, 0.0))  # IDM keeps s0 off it
        return out


def _extended(line: np.ndarray, length_m: float) -> np.ndarray:
    """``line`` with straight extensions of ``length_m`` before its start and after its end."""
    head = line[0] - length_m * _unit(line[1] - line[0])
    tail = line[-1] + length_m * _unit(line[-1] - line[-2])
    return np.vstack([head, line, tail])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.hypot(*v)), 1e-12)


def _curve_speeds(line: np.ndarray, max_lat_accel_mps2: float) -> np.ndarray:
    """Speed ``[N]`` (m/s) at each route point keeping ``v^2 * curvature <= max_lat_accel_mps2``."""
    if len(line) < 3:
        return np.full(len(line), np.inf)
    seg = np.diff(line, axis=0)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    length = np.hypot(*seg.T)
    kappa = np.abs(np.diff(heading)) / np.maximum(0.5 * (length[:-1] + length[1:]), 1e-6)  # at inner points
    kappa = np.concatenate([[0.0], kappa, [0.0]])
    with np.errstate(divide="ignore"):
        return np.sqrt(max_lat_accel_mps2 / kappa)


def follow_plan(ego: EgoState, plan_ego: np.ndarray, dt_plan_s: float, step_s: float) -> EgoState:
    """Ideal tracking: the ego state ``step_s`` later on the plan ``[T, 4]`` (ego frame, waypoints at
    ``dt_plan_s * (k + 1)``; the current state is the plan's point at t = 0).

    Between waypoints the speed is linear in time and the distance its integral, laid along the waypoint polyline,
    so poses and speeds agree (a pose-derived acceleration equals the plan's).
    """
    pts = np.vstack([[0.0, 0.0, 0.0, max(0.0, ego.speed_mps)], plan_ego[:, :4]])
    k = min(int(step_s // dt_plan_s), len(plan_ego) - 1)
    tau = step_s - k * dt_plan_s
    v0, v1 = pts[k, 3], pts[k + 1, 3]
    mean_v = 0.5 * (v0 + v1) * dt_plan_s
    frac = (v0 * tau + (v1 - v0) * tau ** 2 / (2 * dt_plan_s)) / mean_v if mean_v > 1e-9 else tau / dt_plan_s
    x, y, yaw = pts[k, :3] + frac * (pts[k + 1, :3] - pts[k, :3])
    v = v0 + (v1 - v0) * tau / dt_plan_s
    c, s = math.cos(ego.yaw_rad), math.sin(ego.yaw_rad)
    yaw_rate = (pts[k + 1, 2] - pts[k, 2]) / dt_plan_s
    return EgoState(ego.stamp_ns + int(round(step_s * 1e9)), float(ego.x_m + c * x - s * y),
                    float(ego.y_m + s * x + c * y), float(ego.yaw_rad + yaw), float(v), float(yaw_rate))
