"""Small helpers shared by all adapters: stamps, headers, quaternions, points, validation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from msg_adapters.factory import MessageFactory
from vtt_ros.units import NS_PER_S


class AdapterError(ValueError):
    """A message cannot be converted (wrong frame, non-finite values, malformed content)."""


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (``sec``, ``nanosec``) -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(factory: MessageFactory, stamp_ns: int) -> Any:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return factory.new("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def make_header(factory: MessageFactory, stamp_ns: int, frame_id: str) -> Any:
    """std_msgs/Header with the given stamp and frame."""
    return factory.new("std_msgs/msg/Header", stamp=ns_to_stamp(factory, stamp_ns), frame_id=frame_id)


def check_frame(header: Any, expected_frame: str | None, what: str) -> None:
    """Raise AdapterError when ``header.frame_id`` is not ``expected_frame`` (None: accept any)."""
    if expected_frame is not None and header.frame_id != expected_frame:
        raise AdapterError(f"{what}: frame_id '{header.frame_id}' is not the expected '{expected_frame}'")


def yaw_from_quaternion(q: Any) -> float:
    """Yaw (rad, about +z) of a geometry_msgs/Quaternion; roll/pitch are ignored."""
    siny = 2.0 * (q.w * q.z + q.x * q.y)
    cosy = 1.0 - 2.0 * (q.y * q.y + q.z * q.z)
    return math.atan2(siny, cosy)


QUATERNION_NORM_TOLERANCE = 0.01  # |q| may differ from 1 by this much (float32 round-off is ~1e-7)


def check_unit_quaternion(q: Any, what: str) -> None:
    """Raise AdapterError unless ``q`` is a finite unit quaternion: a zero or unnormalised orientation has no
    meaningful yaw (atan2 of zeros silently gives 0 rad)."""
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not math.isfinite(norm) or abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise AdapterError(f"{what}: orientation quaternion has norm {norm:.3g}, not 1 (an unset orientation?)")


def quaternion_from_yaw(factory: MessageFactory, yaw_rad: float) -> Any:
    """geometry_msgs/Quaternion of a pure rotation about +z."""
    half = 0.5 * float(yaw_rad)
    return factory.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))


def make_pose(factory: MessageFactory, x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> Any:
    """geometry_msgs/Pose in the plane."""
    position = factory.new("geometry_msgs/msg/Point", x=float(x_m), y=float(y_m), z=float(z_m))
    return factory.new("geometry_msgs/msg/Pose", position=position,
                       orientation=quaternion_from_yaw(factory, yaw_rad))


def points_to_xy(points: Any) -> np.ndarray:
    """A sequence of geometry_msgs/Point -> float64 [N, 2] (z dropped)."""
    if len(points) == 0:
        return np.zeros((0, 2), dtype=np.float64)
    return np.array([(p.x, p.y) for p in points], dtype=np.float64)


def xy_to_points(factory: MessageFactory, xy: np.ndarray, z_m: float = 0.0) -> list[Any]:
    """float [N, 2] -> list of geometry_msgs/Point."""
    return [factory.new("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z_m)) for x, y in xy]


def require_finite(values: np.ndarray | list[float], what: str) -> None:
    """Raise AdapterError if any value is NaN or infinite."""
    if not np.all(np.isfinite(np.asarray(values, dtype=np.float64))):
        raise AdapterError(f"{what}: contains NaN or infinite values")


def color(factory: MessageFactory, r: float, g: float, b: float, a: float = 1.0) -> Any:
    """std_msgs/ColorRGBA."""
    return factory.new("std_msgs/msg/ColorRGBA", r=float(r), g=float(g), b=float(b), a=float(a))


def parse_key_values(text: str) -> dict[str, str]:
    """'a=1;b=x' -> {'a': '1', 'b': 'x'}; malformed items are ignored."""
    out = {}
    for item in text.split(";"):
        key, sep, value = item.partition("=")
        if sep:
            out[key.strip()] = value.strip()
    return out
