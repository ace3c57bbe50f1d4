"""One planning cycle, ROS-free: backend inference -> safety gate -> map-frame trajectory + cost grids.

``mode="vtt"`` (default): the backend's trajectory, vetoed by the safety gate (a safe stop on a violation).
``mode="hybrid"`` / ``"rules"``: :class:`~vtt_ros.planning.hybrid.HybridPlanner` scores lane proposals (plus, for
``hybrid``, the backend's trajectory and its learned cost maps) and publishes the best admissible one; it needs the
lane map, route and traffic lights passed to :meth:`PlanningPipeline.plan`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.costmap import EgoGrid
from vtt_ros.bev.states import EgoPose
from vtt_ros.geometry import ego_to_world, world_to_ego
from vtt_ros.planning.backends import BackendOutput, PlannerBackend
from vtt_ros.planning.hybrid import HybridConfig, HybridPlan, HybridPlanner
from vtt_ros.planning.inputs import channel_selection, received_state_names
from vtt_ros.planning.prediction import predict_objects_ego
from vtt_ros.planning.safety import GateResult, SafetyLimits, check_trajectory, choose_safe_stop
from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame, Trajectory

MODES = ("vtt", "hybrid", "rules")


@dataclass
class PlanResult:
    """Everything planner_node publishes for one input frame."""

    stamp_ns: int
    trajectory_ego: np.ndarray  # [T, 4] what is published (the safe stop when the gate failed)
    trajectory: Trajectory  # the same in map
    backend_output: BackendOutput
    gate: GateResult
    safe_stop_used: bool
    grid: EgoGrid | None  # geometry of the cost maps (None when the backend has none)
    svf_grid: EgoGrid | None  # geometry of the route SVF
    timings_ms: dict[str, float] = field(default_factory=dict)
    hybrid: HybridPlan | None = None  # every candidate and its scores (modes "hybrid" / "rules")


class PlanningPipeline:
    """Runs a backend, gates its plan, falls back to a comfortable stop along the last valid path (``mode="vtt"``),
    or lets the hybrid planner choose among proposals (``"hybrid"``, ``"rules"``; ``hybrid_cfg`` its parameters)."""

    def __init__(self, backend: PlannerBackend, bev_cfg: BevConfig, limits: SafetyLimits | None = None,
                 dt_s: float = 0.5, safety_enabled: bool = True, mode: str = "vtt",
                 hybrid_cfg: HybridConfig | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, not '{mode}'")
        self.backend = backend
        self.bev_cfg = bev_cfg
        self.limits = limits or SafetyLimits()
        self.dt_s = dt_s
        self.safety_enabled = safety_enabled
        self.mode = mode
        self.hybrid: HybridPlanner | None = None
        if mode != "vtt":
            cfg = hybrid_cfg or HybridConfig()
            cfg = replace(cfg, mode=mode, proposals=replace(cfg.proposals, dt_s=dt_s), geometry=bev_cfg.vehicle)
            self.hybrid = HybridPlanner(cfg, raster=bev_cfg)
        self._last_valid: tuple[np.ndarray, EgoPose] | None = None
        model_cfg = getattr(backend, "model_cfg", None)
        # the prefix of STATE_NAMES planner_node reads from /planning/bev_states for this backend
        self.state_names = received_state_names(getattr(model_cfg, "state_names", None))

    def model_raster(self, bev: np.ndarray) -> np.ndarray:
        """The channels of ``bev`` (the node's layout, ``bev_cfg``) that the backend's model reads, by name; the
        raster itself when the layouts agree (or the backend names no layout)."""
        model_bev = getattr(self.backend, "bev_cfg", None)
        if model_bev is None or bev.ndim != 3 or bev.shape[0] != self.bev_cfg.num_channels:
            return bev  # check_raster explains a raster of another shape
        index = channel_selection(model_bev, self.bev_cfg)
        return bev if index is None else bev[index]

    def plan(self, bev: np.ndarray, states: np.ndarray, pose: EgoPose, stamp_ns: int,
             objects: ObjectsFrame | None = None, lane_map: LaneMap | None = None, route: Route | None = None,
             lights: TrafficLightsFrame | None = None) -> PlanResult:
        """Plan for one raster; ``objects`` (newest perception, map frame) feeds the collision check.

        ``bev``: the node's raster (``bev_cfg``'s channels; the model's are picked by name), ``states``: a
        STATE_NAMES prefix (at least :attr:`state_names`) or exactly the model's states.

        ``lane_map``, ``route`` and ``lights`` (map frame, newest) are used by the hybrid / rules modes only.
        """
        model_bev = self.model_raster(bev)
        self.check_raster(model_bev)
        t0 = time.perf_counter()
        out = self.backend.infer(model_bev, states)
        t1 = time.perf_counter()
        plan = out.trajectory_ego
        v0 = float(states[0])
        times = self.dt_s * np.arange(1, len(plan) + 1)
        ego = EgoState(stamp_ns, pose.x_m, pose.y_m, pose.yaw_rad, v0)
        hybrid, predicted = None, None
        if self.hybrid is not None:
            ego = EgoState(stamp_ns, pose.x_m, pose.y_m, pose.yaw_rad, v0, float(states[1]))
            hybrid = self.hybrid.plan(ego, lane_map, route, objects, lights, out if self.mode == "hybrid" else None)
            plan = hybrid.trajectory_ego
            times = self.dt_s * np.arange(1, len(plan) + 1)
            gate = GateResult(not hybrid.fallback, [hybrid.stop_reason] if hybrid.stop_reason else [])
        elif self.safety_enabled:
            predicted = predict_objects_ego(objects, ego, times)
            gate = check_trajectory(plan, v0, self.dt_s, bev, self.bev_cfg, predicted, self.limits)
        else:
            gate = GateResult(True, ["safety gate disabled"])
        used_stop = not gate.ok
        if used_stop and hybrid is None:  # (the hybrid planner's fallback stop is already its plan)
            stop = choose_safe_stop(self._last_valid_path_in(ego), v0, self.dt_s, len(plan), self.bev_cfg,
                                    None if predicted is None else predicted.boxes, self.limits)
            plan = stop.trajectory
            if stop.note:
                gate.reasons.append(stop.note)
        elif hybrid is None:
            self._last_valid = (out.trajectory_ego, pose)
        t2 = time.perf_counter()
        xy = ego_to_world(plan[:, :2], pose.x_m, pose.y_m, pose.yaw_rad)
        traj = Trajectory(stamp_ns, times, xy, plan[:, 2] + pose.yaw_rad, plan[:, 3])
        grid = self._grid(out.cost_maps.shape[-2:], out.grid_stride_px, ego) if out.cost_maps is not None else None
        svf_grid = self._grid(out.route_svf.shape, out.svf_stride_px, ego) if out.route_svf is not None else None
        timings = {**out.timings_ms, "backend_ms": (t1 - t0) * 1e3, "safety_ms": (t2 - t1) * 1e3}
        if hybrid is not None:
            timings.update({f"hybrid_{k}": v for k, v in hybrid.timings_ms.items()})
        return PlanResult(stamp_ns, plan, traj, out, gate, used_stop, grid, svf_grid, timings, hybrid)

    def check_raster(self, bev: np.ndarray) -> None:
        """Raise ValueError (expected vs got) unless ``bev`` is ``[C, H, W]`` with the channels and size of the
        loaded model's raster (the backend's ``bev_cfg`` when it has one, else the pipeline's): a raster of
        another geometry must not reach the network, where it fails on a shape assert or plans nonsense."""
        cfg = getattr(self.backend, "bev_cfg", None) or self.bev_cfg
        if bev.ndim != 3:
            raise ValueError(f"BEV must be [C, H, W], got shape {tuple(bev.shape)}")
        if bev.shape[0] != cfg.num_channels:
            raise ValueError(f"BEV has {bev.shape[0]} channels, the planner expects {cfg.num_channels}")
        if bev.shape[1:] != (cfg.height_px, cfg.width_px):
            raise ValueError(f"BEV is {bev.shape[1]} x {bev.shape[2]} px (H x W), the model expects "
                             f"{cfg.height_px} x {cfg.width_px}")

    def _grid(self, shape: tuple[int, int], stride: float, ego: EgoState) -> EgoGrid:
        """A coarse grid whose cells each cover ``stride x stride`` BEV pixels, aligned with the raster."""
        cfg = self.bev_cfg
        return EgoGrid(int(shape[0]), int(shape[1]), cfg.resolution_m * stride, (cfg.ego_row + 0.5) / stride - 0.5,
                       (cfg.ego_col + 0.5) / stride - 0.5, ego)

    def _last_valid_path_in(self, ego: EgoState) -> np.ndarray | None:
        """The last valid plan, re-expressed in the current ego frame (the stop follows its geometry)."""
        if self._last_valid is None:
            return None
        path, pose = self._last_valid
        world = ego_to_world(path[:, :2], pose.x_m, pose.y_m, pose.yaw_rad)
        local = world_to_ego(world, ego)
        ahead = local[:, 0] > 0.0
        if not ahead.any():
            return None
        yaw = path[:, 2] + pose.yaw_rad - ego.yaw_rad
        return np.column_stack([local[ahead], yaw[ahead], path[ahead, 3]])
