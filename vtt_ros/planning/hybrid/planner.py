"""HybridPlanner: proposals -> forecasts -> scores -> selection, one frame at a time (ROS-free).

``mode="hybrid"`` adds the VTT trajectory as a proposal and scores with the learned cost maps; ``mode="rules"``
scores the same lane proposals without anything learned (a PDM-Closed-like baseline).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from vtt_ros.geometry import LaneSurface, dedupe, ego_to_world, project, world_to_ego
from vtt_ros.planning.backends import BackendOutput
from vtt_ros.planning.hybrid.forecast import Forecast, ForecastConfig, forecast
from vtt_ros.planning.hybrid.lanes import LaneGraph, LaneGraphConfig
from vtt_ros.planning.hybrid.proposals import ProposalConfig, ProposalSet, generate
from vtt_ros.planning.hybrid.scorer import LocalLanes, ScoreWeights, ScoringContext, score
from vtt_ros.planning.hybrid.select import select
from vtt_ros.scene import (
    EgoState,
    LaneMap,
    LightState,
    ObjectsFrame,
    Route,
    TrafficLightsFrame,
    Trajectory,
    VehicleGeometry,
)

MODES = ("hybrid", "rules")


@dataclass
class HybridConfig:
    """All parameters of the hybrid planner."""

    mode: str = "hybrid"
    proposals: ProposalConfig = field(default_factory=ProposalConfig)
    weights: ScoreWeights = field(default_factory=ScoreWeights)
    forecast: ForecastConfig = field(default_factory=ForecastConfig)
    graph: LaneGraphConfig = field(default_factory=LaneGraphConfig)
    geometry: VehicleGeometry = field(default_factory=VehicleGeometry)
    local_radius_m: float = 150.0  # lane segments farther from the ego are not scored against

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, not '{self.mode}'")


@dataclass
class HybridPlan:
    """One frame's decision and everything behind it.

    trajectory_ego: ``[T, 4]`` (x m, y m, yaw rad, v m/s) in the ego frame at ``dt_s * (k + 1)``, the winner.
    candidates: ``[P, T, 4]`` every proposal (same frame); labels ``[P]``; scores ``{term: [P]}``; total,
    admissible ``[P]``. stop_reason: why the winner ends standing (None when it drives); fallback: no proposal was
    admissible and a stop replaced the plan.
    """

    trajectory_ego: np.ndarray
    index: int
    label: str
    candidates: np.ndarray
    labels: list[str]
    kinds: list[str]
    scores: dict[str, np.ndarray]
    total: np.ndarray
    admissible: np.ndarray
    stop_reason: str | None
    fallback: bool
    forecast: Forecast
    timings_ms: dict[str, float] = field(default_factory=dict)

    def term_scores(self, index: int | None = None) -> dict[str, float]:
        """Per-term scores and the total of one proposal (default: the winner), for /diagnostics."""
        k = self.index if index is None else index
        return {**{name: float(v[k]) for name, v in self.scores.items()}, "total": float(self.total[k])}


class HybridPlanner:
    """Scores a set of proposals each frame and publishes the best admissible one.

    ``raster``: the BEV geometry (``BevConfig``: ``resolution_m``, ``ego_row``, ``ego_col``, ...) the backend's cost
    maps are aligned with; needed for the learned-cost term only.
    """

    def __init__(self, cfg: HybridConfig | None = None, raster: object | None = None) -> None:
        self.cfg = cfg or HybridConfig()
        self.raster = raster
        self._map: LaneMap | None = None
        self._graph = LaneGraph(None, self.cfg.graph)
        self._surface: LaneSurface | None = None
        self._previous: Trajectory | None = None
        self._previous_limiter = "free"

    def reset(self) -> None:
        """Forget the previous plan (a new episode)."""
        self._previous, self._previous_limiter = None, "free"

    def plan(self, ego: EgoState, lane_map: LaneMap | None = None, route: Route | None = None,
             objects: ObjectsFrame | None = None, lights: TrafficLightsFrame | None = None,
             backend_output: BackendOutput | None = None) -> HybridPlan:
        """Plan one frame from ``ego`` (rear axle in map, ``stamp_ns`` = the plan's time)."""
        cfg = self.cfg
        t0 = time.perf_counter()
        self._use_map(lane_map)
        times = cfg.proposals.dt_s * np.arange(1, cfg.proposals.steps + 1)
        fc = forecast(objects, self._graph, ego.stamp_ns, times, cfg.forecast)
        t1 = time.perf_counter()
        learned = cfg.mode == "hybrid" and backend_output is not None
        route_xy = _route_line(route)
        vtt = backend_output.trajectory_ego if learned else None
        props = generate(ego, self._graph, lane_map, route_xy, fc, lights, vtt, self._previous, cfg.proposals,
                         cfg.geometry, self._previous_limiter)
        t2 = time.perf_counter()
        ctx = ScoringContext(ego, cfg.geometry, fc,
                             LocalLanes.around(self._graph, np.array([ego.x_m, ego.y_m]), cfg.local_radius_m),
                             self._surface, route_xy, self._red_lines(ego, lane_map, lights),
                             backend_output if learned else None, self.raster, cfg.proposals.dt_s, learned)
        scores = score(props.trajectories, ctx, cfg.weights)
        choice = select(scores, props, cfg.weights.stopped_mps)
        t3 = time.perf_counter()
        chosen = props.trajectories[choice.index]
        self._previous = _to_map(chosen, ego, times)
        self._previous_limiter = props.limiters[choice.index]
        timings = {"forecast_ms": (t1 - t0) * 1e3, "proposals_ms": (t2 - t1) * 1e3, "scoring_ms": (t3 - t2) * 1e3}
        return HybridPlan(chosen.copy(), choice.index, props.labels[choice.index], props.trajectories, props.labels,
                          props.kinds, scores.terms, scores.total, scores.admissible, choice.reason, choice.fallback,
                          fc, timings)

    def _use_map(self, lane_map: LaneMap | None) -> None:
        """Rebuild the lane graph and road surface when the map object changes (cached otherwise)."""
        if lane_map is self._map and (lane_map is not None or self._surface is None):
            return
        self._map = lane_map
        self._graph = LaneGraph(lane_map, self.cfg.graph)
        usable = lane_map is not None and not lane_map.is_empty()
        self._surface = LaneSurface.from_lane_map(lane_map) if usable else None

    def _red_lines(self, ego: EgoState, lane_map: LaneMap | None,
                   lights: TrafficLightsFrame | None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
        """Red stop lines that bind the scorer: ahead of the front bumper, stoppable (not in the dilemma zone)."""
        if lane_map is None or lights is None:
            return []
        g, pc = self.cfg.geometry, self.cfg.proposals
        front_m = g.length_m - g.rear_overhang_m
        out = []
        for stop in lane_map.stop_lines:
            if not stop.signalised or len(stop.points) != 2 or lights.state_of(stop.stop_line_id) != LightState.RED:
                continue
            direction = _lane_direction(self._graph, stop)
            if direction is not None and direction @ [math.cos(ego.yaw_rad), math.sin(ego.yaw_rad)] <= 0.0:
                continue  # a line for the other direction
            ahead = world_to_ego(stop.points, ego)
            gap = float(ahead[:, 0].min()) - front_m
            needed = ego.speed_mps ** 2 / (2.0 * max(gap, 0.1))
            if gap < 0.0 or (needed > pc.max_stop_decel_mps2 and gap > 0.5):
                continue
            out.append((stop.points[0], stop.points[1], direction))
        return out


def _lane_direction(graph: LaneGraph, stop: object) -> np.ndarray | None:
    k = graph.index_of.get(stop.lane_id)
    if k is None:
        return None
    line = graph.lines[k]
    s, _ = project(stop.center[None], line)
    seg = min(int(np.searchsorted(graph.arcs[k], s[0], side="right")) - 1, len(line) - 2)
    d = line[max(seg, 0) + 1] - line[max(seg, 0)]
    return d / max(float(np.hypot(*d)), 1e-12)


def _route_line(route: Route | None, extend_m: float = 200.0) -> np.ndarray | None:
    """The route polyline extended straight at both ends (the ego may start before it or pass its end)."""
    if route is None:
        return None
    line = dedupe(route.points, 1e-3)
    if len(line) < 2:
        return None
    head, tail = line[1] - line[0], line[-1] - line[-2]
    head, tail = head / np.hypot(*head), tail / np.hypot(*tail)
    return np.vstack([line[0] - extend_m * head, line, line[-1] + extend_m * tail])


def _to_map(traj_ego: np.ndarray, ego: EgoState, times_s: np.ndarray) -> Trajectory:
    xy = ego_to_world(traj_ego[:, :2], ego.x_m, ego.y_m, ego.yaw_rad)
    return Trajectory(ego.stamp_ns, times_s, xy, traj_ego[:, 2] + ego.yaw_rad, traj_ego[:, 3])


__all__ = ["MODES", "HybridConfig", "HybridPlan", "HybridPlanner", "ProposalSet"]
