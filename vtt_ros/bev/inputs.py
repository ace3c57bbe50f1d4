"""Latest-input cache with the checks bev_node needs before it draws a frame (ROS-free, unit-testable).

Every ``update_*`` returns a warning string (and leaves the cache unchanged) or None. ``scene(now)``
returns a :class:`BevScene` or the reason why no frame can be drawn yet.

Time jumps: given the node clock (``now_ns``), an update stamped more than ``max_future_s`` ahead of it is
refused (one bad stamp must not make every later valid one "out-of-order"), and an older stamp than the cached
one is accepted after :meth:`BevInputs.reset_time` when the cached one lies ahead of the clock by more than
``max_future_s`` (the clock went back: a bag replayed again or looped). The node also calls ``reset_time`` from
its clock-jump callback. Without ``now_ns`` (offline replays in stamp order) neither check runs.
"""

from __future__ import annotations

from dataclasses import dataclass

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.history import NS_PER_S, ObjectHistory
from vtt_ros.bev.rasterizer import BevScene, PreparedMap
from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame


@dataclass
class BevInputLimits:
    """Staleness limits in seconds, relative to the node clock at draw time."""

    max_odometry_age_s: float = 0.5
    max_objects_age_s: float = 1.0
    max_lights_age_s: float = 2.0
    max_future_s: float = 0.5  # stamps further ahead of the node clock than this are refused


class BevInputs:
    """Holds the newest map, route, lights, ego state and the object history."""

    def __init__(self, cfg: BevConfig, limits: BevInputLimits | None = None) -> None:
        self.cfg = cfg
        self.limits = limits or BevInputLimits()
        self.prepared_map: PreparedMap | None = None
        self.route: Route | None = None
        self.lights: TrafficLightsFrame | None = None
        self.ego: EgoState | None = None
        self.history = ObjectHistory(cfg.history_s, tolerance_s=cfg.history_step_s / 2)
        self.last_drawn_stamp_ns: int | None = None
        self.time_resets = 0  # how often reset_time() ran (the node logs each)

    def reset_time(self) -> None:
        """Forget everything stamped (ego, lights, object history, last frame): the clock jumped. Map and route
        are kept (latched, not stamped in time)."""
        self.ego = self.lights = self.last_drawn_stamp_ns = None
        self.history.clear()
        self.time_resets += 1

    def _refused(self, what: str, stamp_ns: int, now_ns: int | None) -> str | None:
        """Why ``stamp_ns`` is from the future of the node clock (None: fine, or no clock to judge by)."""
        if now_ns is None or now_ns <= 0:  # 0: use_sim_time before the first /clock
            return None
        ahead_s = (stamp_ns - now_ns) / NS_PER_S
        if ahead_s > self.limits.max_future_s:
            return f"{what} stamped {ahead_s:.2f} s ahead of the clock (> {self.limits.max_future_s} s); refused"
        return None

    def _left_behind(self, cached_stamp_ns: int | None, stamp_ns: int, now_ns: int | None) -> bool:
        """An older stamp than the cached one while the cached one is ahead of the clock: the clock went back,
        so reset and accept instead of rejecting every message of the new timeline as out-of-order."""
        if now_ns is None or now_ns <= 0 or cached_stamp_ns is None or stamp_ns > cached_stamp_ns:
            return False
        if (cached_stamp_ns - now_ns) / NS_PER_S > self.limits.max_future_s:
            self.reset_time()
            return True
        return False

    def update_map(self, lane_map: LaneMap) -> str | None:
        if lane_map.is_empty():
            return "map has no lanes and no drivable area; keeping the previous map"
        self.prepared_map = PreparedMap(lane_map)
        return None

    def update_route(self, route: Route) -> str | None:
        if len(route.points) == 0:
            return "route has no points; keeping the previous route"
        self.route = route
        return None

    def update_lights(self, lights: TrafficLightsFrame, now_ns: int | None = None) -> str | None:
        refused = self._refused("traffic lights", lights.stamp_ns, now_ns)
        if refused:
            return refused
        self._left_behind(None if self.lights is None else self.lights.stamp_ns, lights.stamp_ns, now_ns)
        if self.lights is not None and lights.stamp_ns < self.lights.stamp_ns:
            return f"out-of-order traffic-light stamp {lights.stamp_ns} ns; skipped"
        self.lights = lights
        return None

    def update_objects(self, frame: ObjectsFrame, now_ns: int | None = None) -> str | None:
        refused = self._refused("perception", frame.stamp_ns, now_ns)
        if refused:
            return refused
        self._left_behind(self.history.latest_stamp_ns, frame.stamp_ns, now_ns)
        return self.history.add(frame)

    def update_ego(self, ego: EgoState, now_ns: int | None = None) -> str | None:
        if not ego.is_finite():
            return "odometry contains NaN/inf; skipped"
        refused = self._refused("odometry", ego.stamp_ns, now_ns)
        if refused:
            return refused
        self._left_behind(None if self.ego is None else self.ego.stamp_ns, ego.stamp_ns, now_ns)
        if self.ego is not None and ego.stamp_ns <= self.ego.stamp_ns:
            return f"out-of-order odometry stamp {ego.stamp_ns} ns <= {self.ego.stamp_ns} ns; skipped"
        self.ego = ego
        return None

    def inputs_caught_up(self) -> bool:
        """True when every stream seen so far (perception, lights) has reached the newest odometry stamp.

        The first frame (after start-up or a time reset) also waits for a stream not seen yet: its first message
        may be on its way on another topic, and drawing at once would take it on some runs and not on others (a
        replay's first frame was drawn without the lights of its stamp when the odometry callback ran first).
        The node bounds that wait with sync_timeout_s, so a stack without a light publisher loses nothing."""
        if self.ego is None:
            return False
        if self.last_drawn_stamp_ns is None and (self.history.latest_stamp_ns is None or self.lights is None):
            return False
        stamp = self.ego.stamp_ns
        objects_ok = self.history.latest_stamp_ns is None or self.history.latest_stamp_ns >= stamp
        lights_ok = self.lights is None or self.lights.stamp_ns >= stamp
        return objects_ok and lights_ok

    def scene(self, now_ns: int) -> tuple[BevScene | None, str]:
        """The scene to draw at the newest odometry stamp, or (None, reason)."""
        if self.prepared_map is None:
            return None, "waiting for /map/lanes"
        if self.ego is None:
            return None, "waiting for /localization/odometry"
        if self.ego.stamp_ns == self.last_drawn_stamp_ns:
            return None, "no new odometry since the last frame"
        age_s = (now_ns - self.ego.stamp_ns) / NS_PER_S
        if age_s > self.limits.max_odometry_age_s:
            return None, f"odometry is stale ({age_s:.2f} s old > {self.limits.max_odometry_age_s} s)"
        stamp = self.ego.stamp_ns
        frames = self.history.frames_for(stamp, self.cfg.history_offsets_s)
        newest_objects = self.history.latest_stamp_ns
        if newest_objects is None or (stamp - newest_objects) / NS_PER_S > self.limits.max_objects_age_s:
            frames = [None] * len(frames)  # no current perception: draw no obstacles rather than stale ones
        lights = self.lights
        if lights is not None and (stamp - lights.stamp_ns) / NS_PER_S > self.limits.max_lights_age_s:
            lights = None
        return BevScene(ego=self.ego, lane_map=self.prepared_map, route=self.route, lights=lights,
                        object_frames=frames), ""

    def mark_drawn(self, stamp_ns: int) -> None:
        self.last_drawn_stamp_ns = stamp_ns
