"""Object forecasts: vehicles follow their most likely lane at their current speed; constant velocity only where no
lane fits (pedestrians, off-lane objects). Boxes in ``map`` at the plan's waypoint times."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import point_at
from vtt_ros.planning.hybrid.lanes import LaneGraph, LanePosition
from vtt_ros.scene import ObjectsFrame

LANE_CLASSES = frozenset({"car", "truck", "bus", "vehicle", "motorcycle", "trailer", "van"})


@dataclass
class ForecastConfig:
    """How objects are forecast."""

    min_moving_mps: float = 0.3  # slower objects stay where they are
    lateral_settle_s: float = 2.0  # an object's offset from its lane centre fades to 0 over this time
    lane_reach_m: float = 1.0  # extra lateral reach beyond half the lane width to still snap to a lane


@dataclass
class Forecast:
    """Forecast of every object of a frame.

    boxes: ``[N, T, 5]`` (x m, y m, yaw rad, length m, width m) in ``map`` at ``times_s`` after the ego stamp.
    speed_mps: ``[N]``; track_ids ``[N]``; on_lane ``[N]`` True when the object followed a lane.
    current: ``[N, 5]`` boxes at the ego stamp (the observation moved by the perception latency).
    """

    boxes: np.ndarray
    speed_mps: np.ndarray
    track_ids: np.ndarray
    on_lane: np.ndarray
    current: np.ndarray
    times_s: np.ndarray

    def __len__(self) -> int:
        return len(self.speed_mps)


def forecast(frame: ObjectsFrame | None, graph: LaneGraph, stamp_ns: int, times_s: np.ndarray,
             cfg: ForecastConfig | None = None) -> Forecast:
    """Forecast ``frame`` (map) to ``times_s [T]`` seconds after ``stamp_ns`` (the ego stamp)."""
    cfg = cfg or ForecastConfig()
    times_s = np.asarray(times_s, dtype=np.float64)
    objs = [] if frame is None else frame.objects
    n = len(objs)
    boxes, current = np.zeros((n, len(times_s), 5)), np.zeros((n, 5))
    on_lane = np.zeros(n, dtype=bool)
    lag_s = 0.0 if frame is None else (stamp_ns - frame.stamp_ns) / 1e9
    t_all = np.concatenate([[0.0], times_s]) + lag_s  # from the observation
    lanes = [obj.object_class.lower() in LANE_CLASSES and obj.speed_mps >= cfg.min_moving_mps for obj in objs]
    positions: list[LanePosition | None] = [None] * n
    if any(lanes) and len(graph):
        positions = graph.locate_many(np.array([[o.x_m, o.y_m] for o in objs]), np.array([o.yaw_rad for o in objs]),
                                      _reach(graph, cfg))
    for i, obj in enumerate(objs):
        track, on_lane[i] = _one(obj, positions[i] if lanes[i] else None, graph, t_all, cfg)
        boxes[i, :, :3], current[i, :3] = track[1:], track[0]
        boxes[i, :, 3:], current[i, 3:] = (obj.length_m, obj.width_m), (obj.length_m, obj.width_m)
    speeds = np.array([max(0.0, o.speed_mps) for o in objs], dtype=np.float64)
    ids = np.array([o.track_id for o in objs], dtype=np.int64)
    return Forecast(boxes, speeds, ids, on_lane, current, times_s)


def _one(obj: object, pos: LanePosition | None, graph: LaneGraph, t_s: np.ndarray,
         cfg: ForecastConfig) -> tuple[np.ndarray, bool]:
    """Poses ``[K, 3]`` of one object at ``t_s [K]`` after its observation, and whether it followed a lane."""
    v = max(0.0, float(obj.speed_mps))
    if v < cfg.min_moving_mps:
        return np.tile([obj.x_m, obj.y_m, obj.yaw_rad], (len(t_s), 1)), False
    if pos is None:
        travel = v * t_s
        return np.column_stack([obj.x_m + travel * np.cos(obj.yaw_rad), obj.y_m + travel * np.sin(obj.yaw_rad),
                                np.full(len(t_s), obj.yaw_rad)]), False
    path = graph.path(pos.index, pos.s_m, v * float(t_s.max()) + 5.0)
    xy, heading = point_at(path, v * t_s)
    offset = pos.lateral_m * np.clip(1.0 - t_s / max(cfg.lateral_settle_s, 1e-3), 0.0, 1.0)
    xy = xy + offset[:, None] * np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    return np.column_stack([xy, heading]), True


def _reach(graph: LaneGraph, cfg: ForecastConfig) -> float:
    """Lateral reach (m) to snap an object to a lane: half the median lane width plus ``lane_reach_m``."""
    return 0.5 * float(np.median([lane.width_m for lane in graph.lanes])) + cfg.lane_reach_m
