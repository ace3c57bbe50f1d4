"""ROS-free scene dataclasses shared by the rasterizer, the simulator, training and replay.

Conventions (REP 103 / REP 105):
- World coordinates are metres in the ``map`` frame, x east, y north, yaw counter-clockwise from +x in radians.
- The ego frame ``base_link`` sits at the rear axle, x forward, y left.
- Time stamps are integer nanoseconds (``stamp_ns``), the same clock as the ROS header stamps.
- Polylines are ``float64`` arrays of shape ``[N, 2]`` (x, y) in metres.

``msg_adapters`` is the only place that converts these to and from ROS messages.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


def as_polyline(points: object) -> np.ndarray:
    """Return ``points`` as a contiguous float64 ``[N, 2]`` array (metres)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"expected a polyline of shape [N, 2], got {arr.shape}")
    return np.ascontiguousarray(arr)


class LightState(enum.IntEnum):
    """Traffic-light state of one controlled stop line."""

    UNKNOWN = 0
    GREEN = 1
    YELLOW = 2
    RED = 3

    @classmethod
    def parse(cls, text: str) -> LightState:
        """Parse ``'red'``, ``'RED'``, ``'r'`` ... into a state; anything unrecognised is UNKNOWN."""
        key = text.strip().lower()
        return _LIGHT_NAMES.get(key, cls.UNKNOWN)


_LIGHT_NAMES = {
    "green": LightState.GREEN, "g": LightState.GREEN,
    "yellow": LightState.YELLOW, "amber": LightState.YELLOW, "y": LightState.YELLOW,
    "red": LightState.RED, "r": LightState.RED,
    "unknown": LightState.UNKNOWN, "off": LightState.UNKNOWN,
}


@dataclass
class Lane:
    """One lane: centerline in travel direction, constant width, speed limit."""

    lane_id: int
    centerline: np.ndarray  # [N, 2] m, ordered in travel direction
    width_m: float = 3.2
    speed_limit_mps: float = 13.89
    name: str = ""  # the source map's own id (e.g. a SUMO lane id)

    def __post_init__(self) -> None:
        self.centerline = as_polyline(self.centerline)


@dataclass
class Polygon:
    """A closed ring (last point NOT repeated), e.g. drivable area or a crosswalk."""

    polygon_id: int
    ring: np.ndarray  # [N, 2] m

    def __post_init__(self) -> None:
        self.ring = as_polyline(self.ring)


@dataclass
class Polyline:
    """An open polyline, e.g. a lane boundary."""

    polyline_id: int
    points: np.ndarray  # [N, 2] m

    def __post_init__(self) -> None:
        self.points = as_polyline(self.points)


@dataclass
class StopLine:
    """A stop line segment across one lane end; ``lane_id`` is the lane it controls (-1 if unknown)."""

    stop_line_id: int
    points: np.ndarray  # [2, 2] m
    lane_id: int = -1
    signalised: bool = True

    def __post_init__(self) -> None:
        self.points = as_polyline(self.points)

    @property
    def center(self) -> np.ndarray:
        """Midpoint of the stop line, shape [2], metres."""
        return self.points.mean(axis=0)


@dataclass
class LaneMap:
    """Static road map in the ``map`` frame."""

    lanes: list[Lane] = field(default_factory=list)
    boundaries: list[Polyline] = field(default_factory=list)
    drivable_areas: list[Polygon] = field(default_factory=list)
    stop_lines: list[StopLine] = field(default_factory=list)
    crosswalks: list[Polygon] = field(default_factory=list)

    def is_empty(self) -> bool:
        """True when the map holds no lanes and no drivable area (nothing to drive on)."""
        return not self.lanes and not self.drivable_areas


@dataclass
class ObjectState:
    """One tracked object at one observation time (box centre pose in ``map``)."""

    track_id: int
    object_class: str  # "car", "truck", "bus", "pedestrian", "bicycle", ...
    x_m: float
    y_m: float
    yaw_rad: float
    length_m: float
    width_m: float
    height_m: float = 1.5
    speed_mps: float = 0.0


@dataclass
class ObjectsFrame:
    """All tracked objects observed at ``stamp_ns`` (a full snapshot, not a delta)."""

    stamp_ns: int
    objects: list[ObjectState] = field(default_factory=list)


@dataclass
class EgoState:
    """Ego pose of ``base_link`` (rear axle) in ``map`` plus body-frame velocities."""

    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    def is_finite(self) -> bool:
        """True when every numeric field is finite."""
        return all(math.isfinite(v) for v in (self.x_m, self.y_m, self.yaw_rad, self.speed_mps,
                                              self.yaw_rate_radps))


@dataclass
class Route:
    """Navigation route: ordered waypoints in ``map`` (typically lane centerlines to the destination)."""

    stamp_ns: int
    points: np.ndarray  # [N, 2] m

    def __post_init__(self) -> None:
        self.points = as_polyline(self.points)


@dataclass
class TrafficLight:
    """State of the light that controls one stop line."""

    stop_line_id: int
    state: LightState
    x_m: float = 0.0  # stop line centre, for display
    y_m: float = 0.0


@dataclass
class TrafficLightsFrame:
    """All controlled stop lines observed at ``stamp_ns``."""

    stamp_ns: int
    lights: list[TrafficLight] = field(default_factory=list)

    def state_of(self, stop_line_id: int) -> LightState:
        """State of one stop line; UNKNOWN when it is not in this frame."""
        for light in self.lights:
            if light.stop_line_id == stop_line_id:
                return light.state
        return LightState.UNKNOWN


def light_states(frames: list[TrafficLightsFrame], stamps_ns: np.ndarray, stop_line_ids: list[int]) -> np.ndarray:
    """``int [T, L]`` LightState of each stop line at each stamp: the latest frame at or before it (else UNKNOWN)."""
    frames = sorted(frames, key=lambda f: f.stamp_ns)
    table = np.array([[f.state_of(i) for i in stop_line_ids] for f in frames], dtype=np.int64)
    table = table.reshape(-1, len(stop_line_ids))
    pick = np.searchsorted(np.array([f.stamp_ns for f in frames], dtype=np.int64), stamps_ns, side="right") - 1
    out = np.full((len(stamps_ns), len(stop_line_ids)), int(LightState.UNKNOWN), dtype=np.int64)
    out[pick >= 0] = table[pick[pick >= 0]]
    return out


@dataclass
class VehicleGeometry:
    """Ego box relative to ``base_link`` (rear axle)."""

    length_m: float = 4.8
    width_m: float = 1.9
    rear_overhang_m: float = 1.0  # rear bumper is this far behind the rear axle
    wheelbase_m: float = 2.8

    @property
    def center_offset_m(self) -> float:
        """Distance from the rear axle forward to the box centre."""
        return self.length_m / 2.0 - self.rear_overhang_m


@dataclass
class Trajectory:
    """A planned or reference trajectory in ``map``: poses at ``stamp_ns + t_s[k]``.

    Shapes: ``t_s [N]`` seconds from ``stamp_ns``; ``xy_m [N, 2]``; ``yaw_rad [N]``; ``speed_mps [N]``.
    """

    stamp_ns: int
    t_s: np.ndarray
    xy_m: np.ndarray
    yaw_rad: np.ndarray
    speed_mps: np.ndarray

    def __post_init__(self) -> None:
        self.t_s = np.asarray(self.t_s, dtype=np.float64).reshape(-1)
        self.xy_m = as_polyline(self.xy_m)
        self.yaw_rad = np.asarray(self.yaw_rad, dtype=np.float64).reshape(-1)
        self.speed_mps = np.asarray(self.speed_mps, dtype=np.float64).reshape(-1)
        n = len(self.t_s)
        if not (len(self.xy_m) == len(self.yaw_rad) == len(self.speed_mps) == n):
            raise ValueError(f"trajectory arrays disagree in length: t {n}, xy {len(self.xy_m)}, "
                             f"yaw {len(self.yaw_rad)}, speed {len(self.speed_mps)}")

    def __len__(self) -> int:
        return len(self.t_s)
