"""What a closed-loop episode is and what its measures are: thresholds, the recorded run, the metrics record, and
the run as arrays (:class:`Track`, :class:`Nearby`) that the measure modules share (ROS-free)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame, VehicleGeometry
from vtt_ros.units import NS_PER_S

COLLISION_CLASSES = ("pedestrian", "vehicle", "static")
PEDESTRIAN_CLASSES = frozenset({"pedestrian", "person", "walker"})
# Bicycles and motorcycles count as vehicles, as in CARLA; anything else that is not a pedestrian is static.
VEHICLE_CLASSES = frozenset({"car", "truck", "bus", "motorcycle", "bicycle", "vehicle", "van", "trailer",
                             "delivery", "emergency", "taxi"})
SCENARIO_TYPES = ("cruise", "car_following", "left_turn", "right_turn", "lane_change", "u_turn")
STATUSES = ("completed", "off_road", "blocked", "route_deviation", "log_ended")


def collision_class(object_class: str) -> str:
    """``'pedestrian'``, ``'vehicle'`` or ``'static'`` for an ObjectState.object_class."""
    name = object_class.strip().lower()
    if name in PEDESTRIAN_CLASSES:
        return "pedestrian"
    return "vehicle" if name in VEHICLE_CLASSES else "static"


@dataclass
class ClosedLoopConfig:
    """Thresholds of the closed-loop measures (units in the names)."""

    route_end_tolerance_m: float = 3.0  # progress within this of the route end completes it
    route_window_back_m: float = 5.0  # progress search window behind the current progress
    route_window_ahead_m: float = 15.0  # ... and ahead of it (per step; 10 Hz)
    # progress counts while the rear axle is this close to the route's lane: that lane and two 3.2 m lanes on either
    # side plus half a lane, i.e. anywhere on a multi-lane road the route follows (routes name one lane per road)
    route_lateral_m: float = 8.0
    max_route_deviation_m: float = 30.0  # farther from the route ends it
    collision_merge_s: float = 1.0  # contacts with the same object closer in time are one collision
    object_radius_m: float = 40.0  # objects farther from the ego are not looked at
    max_frame_gap_s: float = 0.15  # objects frame farther in time from an ego stamp: no objects then
    footprint_samples: int = 5  # samples x samples grid over the ego box for off-road
    drivable_tolerance_m: float = 0.3  # lane half-width slack
    offroad_share: float = 0.5  # step is off-road when more of the footprint than this is off the road
    offroad_tolerance_s: float = 0.5  # off-road for longer ends the route
    blocked_speed_mps: float = 0.5
    max_blocked_s: float = 20.0
    red_wait_distance_m: float = 15.0  # rear axle within this before a red / yellow stop line: waiting, not blocked
    red_wait_lateral_m: float = 3.0
    lead_gap_m: float = 12.0  # object ahead within this of the front bumper: queueing, not blocked
    lead_lateral_m: float = 2.0
    free_gap_m: float = 35.0  # free road: no object ahead within this of the front bumper (in the corridor) ...
    free_lateral_m: float = 2.5
    free_light_m: float = 50.0  # ... no red / yellow stop line within this ahead ...
    free_max_curvature_1pm: float = 0.01  # ... a path straighter than this (100 m radius) ...
    free_min_run_s: float = 8.0  # ... for at least this long
    lane_search_m: float = 5.0  # no speed limit when no lane centerline is this close
    speed_tolerance_mps: float = 0.0  # excess above limit + tolerance counts
    comfort_window_steps: int = 5  # Savitzky-Golay window (odd, samples) for the derivatives
    # nuPlan ego-comfort thresholds
    max_lon_accel_mps2: float = 2.40
    min_lon_accel_mps2: float = -4.05
    max_abs_lat_accel_mps2: float = 4.89
    max_abs_lon_jerk_mps3: float = 4.13
    max_abs_yaw_rate_radps: float = 0.95


@dataclass
class ClosedLoopEpisode:
    """One closed-loop run as recorded.

    ``ego``: rear-axle states in ``map`` at the simulation rate (10 Hz), time ordered. ``objects`` / ``lights``:
    snapshots, matched to the ego stamps by nearest (objects) or latest-before (lights) stamp.
    ``ego_track_id``: the ego's own id among ``objects`` (world-sim), excluded from collisions.
    ``expert_duration_s``: how long the expert took for the route; the episode may run longer (a timeout past
    it, as in CARLA / nuPlan), and the progress the ego had made by then is reported on its own.
    """

    name: str
    ego: list[EgoState]
    route: Route
    lane_map: LaneMap
    objects: list[ObjectsFrame] = field(default_factory=list)
    lights: list[TrafficLightsFrame] = field(default_factory=list)
    scenario_types: tuple[str, ...] = ()
    geometry: VehicleGeometry = field(default_factory=VehicleGeometry)
    ego_track_id: int | None = None
    expert_duration_s: float | None = None


@dataclass
class CollisionEvent:
    time_s: float  # from the first ego stamp
    track_id: int
    collision_class: str
    object_class: str


@dataclass
class RedLightEvent:
    time_s: float
    stop_line_id: int


@dataclass
class EpisodeMetrics:
    """Measures of one episode up to its end (``end_time_s``); ``to_dict`` gives plain JSON values."""

    name: str
    scenario_types: tuple[str, ...]
    status: str  # one of STATUSES
    end_time_s: float
    route_length_m: float  # from the ego's start to the route end
    progress_m: float
    route_completion: float  # 0..1
    distance_m: float  # driven
    collisions: dict[str, int]  # per COLLISION_CLASSES
    collision_events: list[CollisionEvent]
    red_light_violations: int
    red_light_events: list[RedLightEvent]
    offroad_time_s: float
    max_route_deviation_m: float
    blocked_max_s: float  # longest run below the blocked speed, waiting excused
    speed_excess_mean_mps: float  # time-weighted over the episode
    speed_excess_max_mps: float
    speeding_time_s: float
    max_abs_lon_accel_mps2: float
    max_abs_lon_jerk_mps3: float
    max_abs_lat_accel_mps2: float
    max_abs_yaw_rate_radps: float
    comfortable: bool  # all nuPlan comfort thresholds met
    # progress along the route when the expert had finished it (0..1; None: the expert's time is unknown)
    progress_at_expert_time: float | None = None
    # highest speed / lane limit on free road (metrics.free_road; None: no free stretch long enough)
    free_road_speed_ratio: float | None = None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["scenario_types"] = list(self.scenario_types)
        return out


@dataclass
class Track:
    """The ego series as arrays: ``t_s [T]`` from the first stamp, ``xy [T, 2]`` rear axle, ``yaw [T]``, ``v [T]``."""

    stamps_ns: np.ndarray
    t_s: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray


@dataclass
class Nearby:
    """Objects near the ego, one row per (step, object): ``step [R]``, ``box [R, 5]`` (x, y, yaw, l, w)."""

    step: np.ndarray
    track_id: np.ndarray
    object_class: np.ndarray
    box: np.ndarray



# --- the episode as arrays ---------------------------------------------------------------------------------------

def episode_track(ego: list[EgoState]) -> Track:
    if len(ego) < 2:
        raise ValueError(f"a closed-loop episode needs at least 2 ego states, got {len(ego)}")
    stamps = np.array([e.stamp_ns for e in ego], dtype=np.int64)
    if np.any(np.diff(stamps) <= 0):
        raise ValueError("ego stamps must increase strictly")
    return Track(stamps, (stamps - stamps[0]) / NS_PER_S, np.array([[e.x_m, e.y_m] for e in ego]),
                  np.unwrap([e.yaw_rad for e in ego]), np.array([e.speed_mps for e in ego]))


def step_durations(t_s: np.ndarray) -> np.ndarray:
    """Time each sample stands for ``[T]`` (s): the step to the next sample, the last repeats the previous."""
    dt = np.diff(t_s)
    return np.append(dt, dt[-1])


def nearest_frames(frame_stamps_ns: np.ndarray, stamps_ns: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Index ``[T]`` of the frame nearest in time to each stamp, -1 when none is within ``max_gap_s``."""
    if len(frame_stamps_ns) == 0:
        return np.full(len(stamps_ns), -1)
    right = np.clip(np.searchsorted(frame_stamps_ns, stamps_ns), 0, len(frame_stamps_ns) - 1)
    left = np.clip(right - 1, 0, len(frame_stamps_ns) - 1)
    pick = np.where(np.abs(frame_stamps_ns[left] - stamps_ns) <= np.abs(frame_stamps_ns[right] - stamps_ns),
                    left, right)
    return np.where(np.abs(frame_stamps_ns[pick] - stamps_ns) <= max_gap_s * NS_PER_S, pick, -1)


def nearby_objects(episode: ClosedLoopEpisode, track: Track, cfg: ClosedLoopConfig) -> Nearby:
    frames = sorted(episode.objects, key=lambda f: f.stamp_ns)
    pick = nearest_frames(np.array([f.stamp_ns for f in frames], dtype=np.int64), track.stamps_ns,
                           cfg.max_frame_gap_s)
    per_frame = []
    for frame in frames:
        objs = [o for o in frame.objects if o.track_id != episode.ego_track_id]
        per_frame.append((np.array([[o.x_m, o.y_m, o.yaw_rad, o.length_m, o.width_m] for o in objs]).reshape(-1, 5),
                          np.array([o.track_id for o in objs], dtype=np.int64),
                          np.array([o.object_class for o in objs], dtype=object)))
    steps, ids, classes, boxes = [], [], [], []
    for step in np.flatnonzero(pick >= 0):
        box, tid, cls = per_frame[pick[step]]
        near = np.hypot(*(box[:, :2] - track.xy[step]).T) < cfg.object_radius_m
        steps.append(np.full(near.sum(), step))
        ids.append(tid[near])
        classes.append(cls[near])
        boxes.append(box[near])
    if not steps:
        return Nearby(np.zeros(0, int), np.zeros(0, int), np.zeros(0, object), np.zeros((0, 5)))
    return Nearby(np.concatenate(steps), np.concatenate(ids), np.concatenate(classes), np.concatenate(boxes))


def run_durations(flags: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """``[T]``: time (s) since the current run of True began (0 at its first sample), -inf where False."""
    idx = np.arange(len(flags))
    last_false = np.maximum.accumulate(np.where(flags, -1, idx))
    start = np.clip(last_false + 1, 0, len(flags) - 1)
    return np.where(flags, t_s - t_s[start], -np.inf)


