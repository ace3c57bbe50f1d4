"""Constant-velocity prediction of tracked objects (what the safety gate checks the plan against)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import boxes_corners, world_to_ego, wrap_angle
from vtt_ros.scene import EgoState, ObjectsFrame


def predict_boxes_ego(frame: ObjectsFrame | None, ego: EgoState, times_s: np.ndarray) -> np.ndarray:
    """Object boxes moved at constant speed along their heading, in the ego frame.

    Args:
        frame: the newest perception snapshot (None: no objects).
        ego: the ego pose that defines the ego frame.
        times_s: ``[T]`` prediction times measured from ``ego.stamp_ns``.

    Returns:
        Corners ``[T, N, 4, 2]`` (metres, ego frame).
    """
    times_s = np.asarray(times_s, dtype=np.float64)
    if frame is None or not frame.objects:
        return np.zeros((len(times_s), 0, 4, 2))
    obj = np.array([(o.x_m, o.y_m, o.yaw_rad, o.length_m, o.width_m, o.speed_mps) for o in frame.objects])
    lag_s = (ego.stamp_ns - frame.stamp_ns) / 1e9
    out = np.zeros((len(times_s), len(obj), 4, 2))
    for k, t in enumerate(times_s):
        moved = obj[:, :5].copy()
        travel = obj[:, 5] * (t + lag_s)
        moved[:, 0] += travel * np.cos(obj[:, 2])
        moved[:, 1] += travel * np.sin(obj[:, 2])
        corners = boxes_corners(moved).reshape(-1, 2)
        out[k] = world_to_ego(corners, ego).reshape(-1, 4, 2)
    return out


@dataclass
class PredictedObjects:
    """Constant-velocity objects in the ego frame, with what the gate needs to tell whose fault a contact is.

    ``boxes [T, N, 4, 2]``: corners at the waypoint times; ``now [N, 4, 2]``: corners at the ego's stamp;
    ``heading_rad [N]``: heading in the ego frame; ``speed_mps [N]``."""

    boxes: np.ndarray
    now: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray


def predict_objects_ego(frame: ObjectsFrame | None, ego: EgoState, times_s: np.ndarray) -> PredictedObjects:
    """:func:`predict_boxes_ego` at ``times_s`` and now, plus each object's heading (ego frame) and speed."""
    boxes = predict_boxes_ego(frame, ego, np.concatenate([[0.0], np.asarray(times_s, dtype=np.float64)]))
    objects = frame.objects if frame is not None else []
    heading = wrap_angle(np.array([o.yaw_rad for o in objects], dtype=np.float64) - ego.yaw_rad)
    return PredictedObjects(boxes[1:], boxes[0], heading, np.array([o.speed_mps for o in objects], dtype=np.float64))
