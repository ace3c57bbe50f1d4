"""Closed-loop measures of one driven episode (log-sim or world-sim), vectorised over time (ROS-free).

An episode is what the simulator recorded while the planner drove: the ego's rear-axle poses (~10 Hz), the other
agents (replayed from the log in log-sim, reacting in world-sim), the traffic lights, the map and the route.
:func:`evaluate_episode` turns it into :class:`EpisodeMetrics`:

- route completion: progress along the route polyline (monotone projection of the rear axle inside a search
  window), as a fraction of the route remaining from the ego's start; 1 once within ``route_end_tolerance_m``.
- collisions: ego box vs object boxes (separating axes), each object counted once per contact (contacts with the
  same track less than ``collision_merge_s`` apart merge), classed pedestrian / vehicle / static.
- off-road: more than ``offroad_share`` of the footprint samples outside lanes (centerline +- width / 2) and
  drivable polygons; a run longer than ``offroad_tolerance_s`` ends the route.
- red lights: the rear axle crosses a signalised stop line in its lane's driving direction while it shows red.
- speeding: excess of the ego speed over the speed limit of the nearest lane heading the same way.
- comfort: longitudinal acceleration / jerk, lateral acceleration and yaw rate from the pose series.
- blocked: speed below ``blocked_speed_mps`` while not waiting at a red / yellow light or behind a lead object;
  a run longer than ``max_blocked_s`` ends the route. Deviating more than ``max_route_deviation_m`` from the
  route ends it too (CARLA's route deviation).

Everything after the end of the route (termination, or completion) is ignored.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from vtt_ros.bev.geometry import boxes_corners
from vtt_ros.replay.polyline import arc_lengths, project, segment_projections, segments_cross
from vtt_ros.scene import (
    EgoState,
    LaneMap,
    LightState,
    ObjectsFrame,
    Route,
    StopLine,
    TrafficLightsFrame,
    VehicleGeometry,
)
from vtt_ros.sim.drivable import points_in_polygon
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
    route_lateral_m: float = 6.0  # the rear axle must be this close to the route for progress to count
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

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["scenario_types"] = list(self.scenario_types)
        return out


@dataclass
class _Track:
    """The ego series as arrays: ``t_s [T]`` from the first stamp, ``xy [T, 2]`` rear axle, ``yaw [T]``, ``v [T]``."""

    stamps_ns: np.ndarray
    t_s: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray


@dataclass
class _Nearby:
    """Objects near the ego, one row per (step, object): ``step [R]``, ``box [R, 5]`` (x, y, yaw, l, w)."""

    step: np.ndarray
    track_id: np.ndarray
    object_class: np.ndarray
    box: np.ndarray


def evaluate_episode(episode: ClosedLoopEpisode, cfg: ClosedLoopConfig | None = None) -> EpisodeMetrics:
    """All closed-loop measures of one episode (see the module docstring)."""
    cfg = cfg or ClosedLoopConfig()
    track = _track(episode.ego)
    nearby = _nearby_objects(episode, track, cfg)
    progress_m, deviation_m, route_length_m = _calculate_progress(track, episode.route, cfg)
    offroad = _calculate_offroad_steps(track, episode.lane_map, episode.geometry, cfg)
    blocked = _calculate_blocked_steps(track, episode, nearby, cfg)
    end, status = _calculate_end(track, progress_m, route_length_m, offroad, blocked, deviation_m, cfg)
    dt_s = _step_durations(track.t_s)
    upto = slice(0, end + 1)
    speed_excess = _calculate_speed_excess(track, episode.lane_map, cfg)[upto]
    collisions = _calculate_collisions(track, nearby, episode.geometry, end, cfg)
    red_lights = _calculate_red_lights(track, episode.lane_map, episode.lights, end)
    comfort = _calculate_comfort(track, end, cfg)
    completion = 1.0 if status == "completed" else float(np.clip(progress_m[end] / max(route_length_m, 1e-9), 0, 1))
    return EpisodeMetrics(
        name=episode.name, scenario_types=tuple(episode.scenario_types), status=status,
        end_time_s=float(track.t_s[end]), route_length_m=route_length_m, progress_m=float(progress_m[end]),
        route_completion=completion, distance_m=float(np.hypot(*np.diff(track.xy[upto], axis=0).T).sum()),
        collisions={name: sum(e.collision_class == name for e in collisions) for name in COLLISION_CLASSES},
        collision_events=collisions, red_light_violations=len(red_lights), red_light_events=red_lights,
        offroad_time_s=float(dt_s[upto][offroad[upto]].sum()), max_route_deviation_m=float(deviation_m[upto].max()),
        blocked_max_s=float(max(0.0, _run_durations(blocked, track.t_s)[upto].max())),
        speed_excess_mean_mps=float(np.sum(speed_excess * dt_s[upto]) / max(dt_s[upto].sum(), 1e-9)),
        speed_excess_max_mps=float(speed_excess.max()), speeding_time_s=float(dt_s[upto][speed_excess > 0].sum()),
        **comfort)


# --- inputs -------------------------------------------------------------------------------------------------------

def _track(ego: list[EgoState]) -> _Track:
    if len(ego) < 2:
        raise ValueError(f"a closed-loop episode needs at least 2 ego states, got {len(ego)}")
    stamps = np.array([e.stamp_ns for e in ego], dtype=np.int64)
    if np.any(np.diff(stamps) <= 0):
        raise ValueError("ego stamps must increase strictly")
    return _Track(stamps, (stamps - stamps[0]) / NS_PER_S, np.array([[e.x_m, e.y_m] for e in ego]),
                  np.unwrap([e.yaw_rad for e in ego]), np.array([e.speed_mps for e in ego]))


def _step_durations(t_s: np.ndarray) -> np.ndarray:
    """Time each sample stands for ``[T]`` (s): the step to the next sample, the last repeats the previous."""
    dt = np.diff(t_s)
    return np.append(dt, dt[-1])


def _nearest_frames(frame_stamps_ns: np.ndarray, stamps_ns: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Index ``[T]`` of the frame nearest in time to each stamp, -1 when none is within ``max_gap_s``."""
    if len(frame_stamps_ns) == 0:
        return np.full(len(stamps_ns), -1)
    right = np.clip(np.searchsorted(frame_stamps_ns, stamps_ns), 0, len(frame_stamps_ns) - 1)
    left = np.clip(right - 1, 0, len(frame_stamps_ns) - 1)
    pick = np.where(np.abs(frame_stamps_ns[left] - stamps_ns) <= np.abs(frame_stamps_ns[right] - stamps_ns),
                    left, right)
    return np.where(np.abs(frame_stamps_ns[pick] - stamps_ns) <= max_gap_s * NS_PER_S, pick, -1)


def _nearby_objects(episode: ClosedLoopEpisode, track: _Track, cfg: ClosedLoopConfig) -> _Nearby:
    frames = sorted(episode.objects, key=lambda f: f.stamp_ns)
    pick = _nearest_frames(np.array([f.stamp_ns for f in frames], dtype=np.int64), track.stamps_ns,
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
        return _Nearby(np.zeros(0, int), np.zeros(0, int), np.zeros(0, object), np.zeros((0, 5)))
    return _Nearby(np.concatenate(steps), np.concatenate(ids), np.concatenate(classes), np.concatenate(boxes))


def _ego_boxes(track: _Track, geometry: VehicleGeometry) -> np.ndarray:
    """Ego boxes ``[T, 5]`` (centre x, y, yaw, length, width) from the rear-axle poses."""
    offset = geometry.center_offset_m
    centre = track.xy + offset * np.stack([np.cos(track.yaw), np.sin(track.yaw)], axis=1)
    size = np.broadcast_to([geometry.length_m, geometry.width_m], (len(track.yaw), 2))
    return np.column_stack([centre, track.yaw, size])


def _to_ego_frame(points: np.ndarray, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Points ``[..., 2]`` in map -> frames of poses ``xy [..., 2]``, ``yaw [...]`` (broadcast), metres."""
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = points[..., 0] - xy[..., 0], points[..., 1] - xy[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


# --- route completion -----------------------------------------------------------------------------------------------

def _calculate_progress(track: _Track, route: Route, cfg: ClosedLoopConfig) -> tuple[np.ndarray, np.ndarray, float]:
    """Progress ``[T]`` (m from the start projection, monotone), distance to the route ``[T]`` and remaining length."""
    line = route.points
    if len(line) < 2:
        raise ValueError("the route needs at least 2 points")
    s_seg, d_seg = segment_projections(track.xy, line)  # [T, S]
    start_s = float(project(track.xy[:1], line)[0][0])
    progress = np.zeros(len(track.xy))
    current = start_s
    back_m, ahead_m = cfg.route_window_back_m, cfg.route_window_ahead_m
    for step in range(len(track.xy)):
        window = (s_seg[step] >= current - back_m) & (s_seg[step] <= current + ahead_m)
        dist = np.where(window, d_seg[step], np.inf)
        best = int(np.argmin(dist))
        if dist[best] <= cfg.route_lateral_m:
            current = max(current, float(s_seg[step, best]))
        progress[step] = current - start_s
    return progress, d_seg.min(axis=1), float(arc_lengths(line)[-1] - start_s)


# --- off-road ------------------------------------------------------------------------------------------------------

def _footprint_points(track: _Track, geometry: VehicleGeometry, samples: int) -> np.ndarray:
    """A ``samples x samples`` grid over the ego box at each step: ``[T, samples**2, 2]`` map metres."""
    u = (np.arange(samples) + 0.5) / samples - 0.5
    along = (geometry.center_offset_m + u[:, None] * geometry.length_m + 0 * u[None, :]).ravel()
    across = (0 * u[:, None] + u[None, :] * geometry.width_m).ravel()
    c, s = np.cos(track.yaw)[:, None], np.sin(track.yaw)[:, None]
    return np.stack([track.xy[:, 0:1] + c * along - s * across, track.xy[:, 1:2] + s * along + c * across], axis=-1)


def on_road(lane_map: LaneMap, points: np.ndarray, tolerance_m: float = 0.3, chunk: int = 2048) -> np.ndarray:
    """bool ``[P]``: points ``[P, 2]`` within half a lane width (+ tolerance) of a lane centerline or inside a
    drivable polygon (as :func:`vtt_ros.sim.drivable.on_road_mask`); only the lane segments and polygons near each
    chunk of points are tested."""
    lanes = [lane for lane in lane_map.lanes if len(lane.centerline) >= 2]
    start = np.concatenate([lane.centerline[:-1] for lane in lanes]) if lanes else np.zeros((0, 2))
    end = np.concatenate([lane.centerline[1:] for lane in lanes]) if lanes else np.zeros((0, 2))
    reach = np.concatenate([np.full(len(lane.centerline) - 1, lane.width_m / 2 + tolerance_m) for lane in lanes]) \
        if lanes else np.zeros(0)
    seg_lo, seg_hi = np.minimum(start, end) - reach[:, None], np.maximum(start, end) + reach[:, None]
    polygons = [(_bbox(p.ring, 0.0), p.ring) for p in lane_map.drivable_areas if len(p.ring) >= 3]
    out = np.zeros(len(points), dtype=bool)
    for k in range(0, len(points), chunk):
        pts = points[k:k + chunk]
        box = _bbox(pts, 0.0)
        near = np.flatnonzero(np.all((seg_hi >= box[:2]) & (seg_lo <= box[2:]), axis=1))
        inside = _near_segments(pts, start[near], end[near], reach[near])
        for ring_box, ring in polygons:
            if not inside.all() and _overlap(ring_box, box):
                inside |= points_in_polygon(pts, ring)
        out[k:k + chunk] = inside
    return out


def _near_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """bool ``[P]``: within ``reach [S]`` (m) of any segment ``start-end [S, 2]``."""
    if len(start) == 0:
        return np.zeros(len(points), dtype=bool)
    seg = end - start
    rel = points[:, None] - start[None]  # [P, S, 2]
    frac = np.clip(np.einsum("psc,sc->ps", rel, seg) / np.maximum((seg ** 2).sum(axis=1), 1e-12), 0.0, 1.0)
    gap = rel - frac[..., None] * seg[None]
    return np.any((gap ** 2).sum(axis=2) <= reach[None] ** 2, axis=1)


def _bbox(points: np.ndarray, margin_m: float) -> np.ndarray:
    return np.concatenate([points.min(axis=0) - margin_m, points.max(axis=0) + margin_m])


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3])


def _calculate_offroad_steps(track: _Track, lane_map: LaneMap, geometry: VehicleGeometry,
                             cfg: ClosedLoopConfig) -> np.ndarray:
    """bool ``[T]``: more than ``offroad_share`` of the footprint samples are off the road."""
    pts = _footprint_points(track, geometry, cfg.footprint_samples)  # [T, S, 2]
    inside = on_road(lane_map, pts.reshape(-1, 2), cfg.drivable_tolerance_m).reshape(pts.shape[:2])
    return (1.0 - inside.mean(axis=1)) > cfg.offroad_share


# --- blocked and the end of the route --------------------------------------------------------------------------------

def _calculate_blocked_steps(track: _Track, episode: ClosedLoopEpisode, nearby: _Nearby,
                             cfg: ClosedLoopConfig) -> np.ndarray:
    """bool ``[T]``: slower than ``blocked_speed_mps`` and neither waiting at a light nor queueing behind an object."""
    slow = track.speed < cfg.blocked_speed_mps
    return slow & ~_waiting_at_light(track, episode, cfg) & ~_behind_lead(track, nearby, episode.geometry, cfg)


def _waiting_at_light(track: _Track, episode: ClosedLoopEpisode, cfg: ClosedLoopConfig) -> np.ndarray:
    stops = [s for s in episode.lane_map.stop_lines if s.signalised]
    if not stops or not episode.lights:
        return np.zeros(len(track.t_s), dtype=bool)
    centres = np.array([s.center for s in stops])  # [L, 2]
    rel = _to_ego_frame(centres[None], track.xy[:, None], track.yaw[:, None])  # [T, L, 2]
    ahead = ((rel[..., 0] >= 0) & (rel[..., 0] <= cfg.red_wait_distance_m)
             & (np.abs(rel[..., 1]) <= cfg.red_wait_lateral_m))
    states = light_states(episode.lights, track.stamps_ns, [s.stop_line_id for s in stops])
    stopping = (states == LightState.RED) | (states == LightState.YELLOW)
    return np.any(ahead & stopping, axis=1)


def _behind_lead(track: _Track, nearby: _Nearby, geometry: VehicleGeometry, cfg: ClosedLoopConfig) -> np.ndarray:
    out = np.zeros(len(track.t_s), dtype=bool)
    if len(nearby.step) == 0:
        return out
    rel = _to_ego_frame(nearby.box[:, :2], track.xy[nearby.step], track.yaw[nearby.step])  # [R, 2]
    front_m = geometry.length_m - geometry.rear_overhang_m
    reach = front_m + cfg.lead_gap_m + nearby.box[:, 3] / 2
    lead = (rel[:, 0] > 0) & (rel[:, 0] <= reach) & (np.abs(rel[:, 1]) <= cfg.lead_lateral_m)
    out[nearby.step[lead]] = True
    return out


def _run_durations(flags: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """``[T]``: time (s) since the current run of True began (0 at its first sample), -inf where False."""
    idx = np.arange(len(flags))
    last_false = np.maximum.accumulate(np.where(flags, -1, idx))
    start = np.clip(last_false + 1, 0, len(flags) - 1)
    return np.where(flags, t_s - t_s[start], -np.inf)


def _calculate_end(track: _Track, progress_m: np.ndarray, route_length_m: float, offroad: np.ndarray,
                   blocked: np.ndarray, deviation_m: np.ndarray, cfg: ClosedLoopConfig) -> tuple[int, str]:
    """Index of the last step that counts and the episode status (first of the ending events, else log end)."""
    events = {
        "completed": progress_m >= route_length_m - cfg.route_end_tolerance_m,
        "off_road": _run_durations(offroad, track.t_s) > cfg.offroad_tolerance_s,
        "blocked": _run_durations(blocked, track.t_s) > cfg.max_blocked_s,
        "route_deviation": deviation_m > cfg.max_route_deviation_m,
    }
    firsts = {name: int(np.argmax(flags)) for name, flags in events.items() if flags.any()}
    if not firsts:
        return len(track.t_s) - 1, "log_ended"
    status = min(firsts, key=lambda name: (firsts[name], STATUSES.index(name)))
    return firsts[status], status


# --- infractions ----------------------------------------------------------------------------------------------------

def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of convex quads ``a [R, 4, 2]`` against ``b [R, 4, 2]`` pairwise: bool ``[R]``."""
    edges = np.concatenate([np.roll(a, -1, axis=1) - a, np.roll(b, -1, axis=1) - b], axis=1)  # [R, 8, 2]
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    pa = np.einsum("rkc,rac->rak", a, axes)  # [R, 8 axes, 4 corners]
    pb = np.einsum("rkc,rac->rak", b, axes)
    separated = (pa.max(axis=2) < pb.min(axis=2)) | (pb.max(axis=2) < pa.min(axis=2))
    return ~separated.any(axis=1)


def _calculate_collisions(track: _Track, nearby: _Nearby, geometry: VehicleGeometry, end: int,
                          cfg: ClosedLoopConfig) -> list[CollisionEvent]:
    """One event per object per contact, up to step ``end``."""
    keep = nearby.step <= end
    if not keep.any():
        return []
    step, tid, cls, box = nearby.step[keep], nearby.track_id[keep], nearby.object_class[keep], nearby.box[keep]
    ego = boxes_corners(_ego_boxes(track, geometry)[step])
    hit = boxes_overlap(ego, boxes_corners(box))
    events = []
    for track_id in np.unique(tid[hit]):
        rows = np.flatnonzero(hit & (tid == track_id))
        times = track.t_s[step[rows]]
        order = np.argsort(times)
        new = np.concatenate([[True], np.diff(times[order]) > cfg.collision_merge_s])
        for row in rows[order][new]:
            events.append(CollisionEvent(float(track.t_s[step[row]]), int(track_id), collision_class(cls[row]),
                                         str(cls[row])))
    return sorted(events, key=lambda e: (e.time_s, e.track_id))


def light_states(frames: list[TrafficLightsFrame], stamps_ns: np.ndarray, stop_line_ids: list[int]) -> np.ndarray:
    """``int [T, L]`` LightState of each stop line at each stamp: the latest frame at or before it (else UNKNOWN)."""
    frames = sorted(frames, key=lambda f: f.stamp_ns)
    table = np.array([[f.state_of(i) for i in stop_line_ids] for f in frames], dtype=np.int64)
    table = table.reshape(-1, len(stop_line_ids))
    pick = np.searchsorted(np.array([f.stamp_ns for f in frames], dtype=np.int64), stamps_ns, side="right") - 1
    out = np.full((len(stamps_ns), len(stop_line_ids)), int(LightState.UNKNOWN), dtype=np.int64)
    out[pick >= 0] = table[pick[pick >= 0]]
    return out


def stop_line_directions(lane_map: LaneMap, stops: list[StopLine]) -> np.ndarray:
    """Driving direction ``[L, 2]`` (unit) of each stop line's lane near the line; NaN when its lane is unknown."""
    lanes = {lane.lane_id: lane.centerline for lane in lane_map.lanes if len(lane.centerline) >= 2}
    out = np.full((len(stops), 2), np.nan)
    for k, stop in enumerate(stops):
        line = lanes.get(stop.lane_id)
        if line is None:
            continue
        _, dist = segment_projections(stop.center[None], line)
        seg = int(np.argmin(dist[0]))
        delta = line[seg + 1] - line[seg]
        out[k] = delta / max(np.hypot(*delta), 1e-12)
    return out


def _calculate_red_lights(track: _Track, lane_map: LaneMap, lights: list[TrafficLightsFrame],
                          end: int) -> list[RedLightEvent]:
    """Rear-axle crossings of signalised stop lines, in their lane's direction, while red, up to step ``end``."""
    stops = [s for s in lane_map.stop_lines if s.signalised and len(s.points) == 2]
    if not stops or not lights or end < 1:
        return []
    p0, p1 = track.xy[:end], track.xy[1:end + 1]  # motion in steps 1..end
    q = np.array([s.points for s in stops])  # [L, 2, 2]
    crossed = segments_cross(p0, p1, q[:, 0], q[:, 1])  # [end, L]
    direction = stop_line_directions(lane_map, stops)
    forward = ((p1 - p0) @ np.nan_to_num(direction).T > 0) | np.isnan(direction[:, 0])[None]
    red = light_states(lights, track.stamps_ns[1:end + 1], [s.stop_line_id for s in stops]) == LightState.RED
    steps, which = np.nonzero(crossed & forward & red)
    return [RedLightEvent(float(track.t_s[k + 1]), stops[j].stop_line_id) for k, j in zip(steps, which, strict=True)]


def lane_speed_limits(lane_map: LaneMap, xy: np.ndarray, yaw: np.ndarray, search_m: float,
                      chunk: int = 256) -> np.ndarray:
    """Speed limit ``[T]`` (m/s) of the nearest lane segment heading within 90 deg of ``yaw``; inf when none is
    within ``search_m`` (then the nearest of any heading is not used either)."""
    lanes = [lane for lane in lane_map.lanes if len(lane.centerline) >= 2]
    if not lanes:
        return np.full(len(xy), np.inf)
    start = np.concatenate([lane.centerline[:-1] for lane in lanes])
    end = np.concatenate([lane.centerline[1:] for lane in lanes])
    limit = np.concatenate([np.full(len(lane.centerline) - 1, lane.speed_limit_mps) for lane in lanes])
    heading = np.arctan2(*(end - start).T[::-1])
    out = np.full(len(xy), np.inf)
    for k in range(0, len(xy), chunk):
        pts, ang = xy[k:k + chunk], yaw[k:k + chunk]
        lo, hi = pts.min(axis=0) - search_m, pts.max(axis=0) + search_m
        near = np.flatnonzero(np.all((np.maximum(start, end) >= lo) & (np.minimum(start, end) <= hi), axis=1))
        if len(near) == 0:
            continue
        s0, seg = start[near], end[near] - start[near]
        frac = np.clip(np.einsum("psc,sc->ps", pts[:, None] - s0[None], seg) / np.maximum((seg ** 2).sum(1), 1e-12),
                       0, 1)
        dist = np.hypot(*(pts[:, None] - s0[None] - frac[..., None] * seg[None]).transpose(2, 0, 1))  # [P, S]
        aligned = np.cos(heading[near][None] - ang[:, None]) > 0
        dist = np.where(aligned & (dist <= search_m), dist, np.inf)
        best = np.argmin(dist, axis=1)
        found = np.isfinite(dist[np.arange(len(pts)), best])
        out[k:k + chunk] = np.where(found, limit[near][best], np.inf)
    return out


def _calculate_speed_excess(track: _Track, lane_map: LaneMap, cfg: ClosedLoopConfig) -> np.ndarray:
    """``[T]`` m/s above the lane limit (+ tolerance), 0 when within it."""
    limits = lane_speed_limits(lane_map, track.xy, track.yaw, cfg.lane_search_m)
    return np.maximum(0.0, track.speed - limits - cfg.speed_tolerance_mps)


def _calculate_comfort(track: _Track, end: int, cfg: ClosedLoopConfig) -> dict[str, Any]:
    """Maxima of |a_lon|, |jerk_lon|, |a_lat| = v * yaw rate, |yaw rate| from the poses up to step ``end``.

    The speed is the rear axle's path speed (sign from the heading), so heading noise does not leak into it. The
    velocity comes from a cubic, its derivatives and the yaw rate from a quadratic Savitzky-Golay fit over
    ``comfort_window_steps`` samples (as nuPlan): exact for constant jerk, also at the ends. The step is taken as
    uniform (the median step).
    """
    names = ("max_abs_lon_accel_mps2", "max_abs_lon_jerk_mps3", "max_abs_lat_accel_mps2", "max_abs_yaw_rate_radps")
    if end < 2:
        return {**dict.fromkeys(names, 0.0), "comfortable": True}
    t, xy, yaw = track.t_s[:end + 1], track.xy[:end + 1], track.yaw[:end + 1]
    window = min(cfg.comfort_window_steps | 1, len(t) if len(t) % 2 else len(t) - 1)
    dt_s = float(np.median(np.diff(t)))

    def derivative(values: np.ndarray, order: int, poly: int) -> np.ndarray:
        return savgol_filter(values, window, min(poly, window - 1), deriv=order, delta=dt_s, mode="interp")

    vx, vy = derivative(xy[:, 0], 1, 3), derivative(xy[:, 1], 1, 3)
    forward = np.where(vx * np.cos(yaw) + vy * np.sin(yaw) >= 0, 1.0, -1.0)  # speed is signed by the heading
    v_lon = forward * np.hypot(vx, vy)
    a_lon, jerk = derivative(v_lon, 1, 2), derivative(v_lon, 2, 2)
    yaw_rate = derivative(yaw, 1, 2)
    a_lat = v_lon * yaw_rate
    comfortable = bool(a_lon.max() <= cfg.max_lon_accel_mps2 and a_lon.min() >= cfg.min_lon_accel_mps2
                       and np.abs(a_lat).max() <= cfg.max_abs_lat_accel_mps2
                       and np.abs(jerk).max() <= cfg.max_abs_lon_jerk_mps3
                       and np.abs(yaw_rate).max() <= cfg.max_abs_yaw_rate_radps)
    values = (np.abs(a_lon).max(), np.abs(jerk).max(), np.abs(a_lat).max(), np.abs(yaw_rate).max())
    return {**{n: float(v) for n, v in zip(names, values, strict=True)}, "comfortable": comfortable}
