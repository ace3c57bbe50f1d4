"""bev_node: rasterize map + perception + ego + route into the ego-centric BEV (thin rclpy shell).

Subscribes ``/map/lanes``, ``/planning/route`` (transient-local), ``/perception/objects``,
``/perception/traffic_lights``, ``/localization/odometry``; publishes ``/planning/bev`` (sensor_msgs/Image)
and ``/planning/bev_states`` (sensor_msgs/JointState) with identical headers. All math is in vtt_ros.bev.

Trigger: one frame per new odometry stamp, drawn once the perception and lights of that stamp are in
(``trigger: odometry``, the default: no stamp is skipped, whatever the input rate); ``trigger: timer`` draws
the newest odometry at ``raster_rate_hz`` instead, to thin out a faster odometry stream (at matched rates a
timer aliases: it loses frames).

Time: inputs stamped more than ``max_future_s`` ahead of the node clock are refused; a jump of the ROS clock by
more than ``time_jump_s`` (``use_sim_time``: a bag replayed again or looped), or an input older than the cache
while the cache lies ahead of the clock, resets the stamped caches (ego, lights, object history) so that the
new timeline is drawn at once. Map and route are kept.
"""

from __future__ import annotations

import time
from typing import Any

from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType, TimeJump
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.timer import Timer
from sensor_msgs.msg import Image, JointState
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from vtt_ros import topics
from vtt_ros.bev import BevInputLimits, BevInputs, BevRasterizer, state_vector
from vtt_ros.bev.render import render_rgb
from vtt_ros.bev.states import EgoPose
from vtt_ros.nodes.common import WarningThrottle, create_output_publisher, guarded, on_clock_jump, qos_of, run_node
from vtt_ros.nodes.params import (
    BEV_GEOMETRY,
    Param,
    ParameterTable,
    bev_config_from_values,
    bound,
    check_choices,
    declare_table,
    read_config,
    table_values,
)
from vtt_ros.units import NS_PER_S

_LIMITS = BevInputLimits()
PARAMETERS: ParameterTable = {
    **BEV_GEOMETRY,
    # not "rate_hz": params files apply to every node of vtt-stack, and controller_node.rate_hz differs
    "raster_rate_hz": Param(10.0, "BEV frames per second with trigger=timer, Hz (a change restarts the timer)",
                            (0.1, 100.0)),
    "trigger": Param("odometry", "'odometry': draw one frame for every new odometry stamp, once the perception and "
                     "lights of that stamp are in (or sync_timeout_s passed, or the next odometry came); 'timer': "
                     "draw the newest odometry at raster_rate_hz, to thin out odometry that comes faster than the "
                     "planner needs (at matched rates a timer aliases: stamps that fall into one period are lost)",
                     choices=("odometry", "timer")),
    "sync_timeout_s": Param(0.2, "trigger=odometry: wall time to wait for same-stamp perception before drawing "
                            "without it (the first frame also waits this long for a stream not seen yet), s",
                            (0.0, 5.0)),
    "map_frame": Param("map", "fixed frame every input must be in (REP 105); other frames are rejected"),
    "base_frame": Param("base_link", "ego frame (rear axle): odometry child frame and frame of the outputs"),
    **bound(BevInputLimits, {
        "max_odometry_age_s": Param(_LIMITS.max_odometry_age_s, "no frame is drawn when the newest odometry is "
                                    "older than this (node clock), s", (0.0, 60.0)),
        "max_objects_age_s": Param(_LIMITS.max_objects_age_s, "obstacle channels stay empty when perception is "
                                   "older than this, s", (0.0, 60.0)),
        "max_lights_age_s": Param(_LIMITS.max_lights_age_s, "traffic lights count as unknown when older than "
                                  "this, s", (0.0, 60.0)),
        "max_future_s": Param(_LIMITS.max_future_s, "inputs stamped further ahead of the node clock than this are "
                              "refused, s", (0.0, 10.0)),
    }),
    "time_jump_s": Param(1.0, "a jump of the ROS clock (use_sim_time) by more than this, either way, resets the "
                         "stamped input caches, s (read at start-up)", (0.01, 3600.0)),
}
SYNC_POLL_S = 0.02  # how often a frame waiting for its perception checks sync_timeout_s (wall clock)


class BevNode(Node):
    """Caches the newest inputs and publishes one BEV + state vector per new odometry stamp."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("bev_node", **kwargs)
        declare_table(self, PARAMETERS)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.factory = ma.RclpyFactory()
        self._warn = WarningThrottle(self)
        self._configure()
        self.bev_pub = create_output_publisher(self, Image, topics.BEV.name, qos_of(topics.BEV))
        self.states_pub = create_output_publisher(self, JointState, topics.BEV_STATES.name, qos_of(topics.BEV_STATES))
        self.rgb_pub = create_output_publisher(self, Image, topics.BEV_RGB.name, qos_of(topics.BEV_RGB))
        self.create_subscription(MarkerArray, topics.MAP.name, self.on_map, qos_of(topics.MAP))
        self.create_subscription(Path, topics.ROUTE.name, self.on_route, qos_of(topics.ROUTE))
        self.create_subscription(MarkerArray, topics.OBJECTS.name, self.on_objects, qos_of(topics.OBJECTS))
        self.create_subscription(MarkerArray, topics.LIGHTS.name, self.on_lights, qos_of(topics.LIGHTS))
        self.create_subscription(Odometry, topics.ODOMETRY.name, self.on_odometry, qos_of(topics.ODOMETRY))
        self.frames_published = 0
        self._pending_since_ns: int | None = None
        self.timer = self._raster_timer()
        # wall-clock timer: with use_sim_time the ROS clock stands still while a replay waits for us. It exists
        # only while a frame waits for its perception: every timer wake-up costs the executor (and in vtt-stack
        # the other nodes) a pass over all entities. Timers are destroyed, never cancelled: rclpy's executor
        # tolerates a destroyed ready timer but raises on a cancelled one (a race in multi-threaded executors).
        self.sync_timer: Timer | None = None
        # the jump callback runs in the /clock subscription (maybe on another executor thread): it only sets a
        # flag; the next input or timer callback resets the caches
        self._time_jumped = False
        self._resets_logged = 0
        self._jump_handle = on_clock_jump(self, self.param("time_jump_s"), self._on_time_jump)

    # -- time jumps ---------------------------------------------------------------------------------------
    def _on_time_jump(self, jump: TimeJump) -> None:
        self._time_jumped = True

    def _now_ns(self) -> int:
        """The node clock, after applying a pending clock-jump reset (every callback starts with this)."""
        if self._time_jumped:
            self._time_jumped = False
            self.inputs.reset_time()
            self._done_pending()
        if self.inputs.time_resets != self._resets_logged:
            self._resets_logged = self.inputs.time_resets
            self.get_logger().warning("time jump: the stamped input caches were reset")
        return self.get_clock().now().nanoseconds

    # -- parameters ---------------------------------------------------------------------------------------
    def param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self, changes: list[Parameter] | None = None) -> dict[str, Any]:
        return table_values(self, PARAMETERS, changes)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            values = self._values(params)
            check_choices(PARAMETERS, values)
            bev_config_from_values(values)
            read_config(BevInputLimits, PARAMETERS, values)
        except (ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self._configure()
        if any(p.name in ("raster_rate_hz", "trigger") for p in params):
            if self.timer is not None:
                self.destroy_timer(self.timer)
            self.timer = self._raster_timer()

    def _raster_timer(self) -> Timer | None:
        """The raster_rate_hz timer, only with trigger=timer (trigger=odometry draws from the callbacks)."""
        if self.param("trigger") != "timer":
            return None
        return self.create_timer(1.0 / self.param("raster_rate_hz"), self.on_timer)

    def _configure(self) -> None:
        values = self._values()
        self.cfg = bev_config_from_values(values)
        self.rasterizer = BevRasterizer(self.cfg)
        limits = read_config(BevInputLimits, PARAMETERS, values)
        old = getattr(self, "inputs", None)
        self.inputs = BevInputs(self.cfg, limits)
        if old is not None:  # keep what we already received; the history buffer depends on the geometry
            self.inputs.prepared_map, self.inputs.route = old.prepared_map, old.route
            self.inputs.lights, self.inputs.ego = old.lights, old.ego
            self.inputs.time_resets = old.time_resets

    # -- inputs -------------------------------------------------------------------------------------------

    @guarded
    def on_map(self, msg: MarkerArray) -> None:
        try:
            lane_map, warnings = ma.lane_map_from_markers(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            return self._warn(f"map rejected: {err}")
        for text in warnings[:5]:
            self._warn(f"{topics.MAP.name}: {text}")
        problem = self.inputs.update_map(lane_map)
        if problem:
            return self._warn(f"{topics.MAP.name}: {problem}")
        self.get_logger().info(f"map: {len(lane_map.lanes)} lanes, {len(lane_map.drivable_areas)} polygons")
        self._draw_if_synced()  # an odometry frame that arrived before the map

    @guarded
    def on_route(self, msg: Path) -> None:
        try:
            self._warn(self.inputs.update_route(ma.route_from_path(msg, self.param("map_frame"))))
        except ma.AdapterError as err:
            self._warn(f"route rejected: {err}")

    @guarded
    def on_objects(self, msg: MarkerArray) -> None:
        try:
            frame, warnings = ma.objects_from_markers(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            return self._warn(f"objects rejected: {err}")
        for text in warnings[:5]:
            self._warn(f"{topics.OBJECTS.name}: {text}")
        self._warn(self.inputs.update_objects(frame, self._now_ns()))
        self._now_ns()  # log a reset the update itself made
        self._draw_if_synced()

    @guarded
    def on_lights(self, msg: MarkerArray) -> None:
        try:
            lights = ma.lights_from_markers(msg, self.param("map_frame"))
            self._warn(self.inputs.update_lights(lights, self._now_ns()))
        except ma.AdapterError as err:
            self._warn(f"traffic lights rejected: {err}")
        self._draw_if_synced()

    @guarded
    def on_odometry(self, msg: Odometry) -> None:
        try:
            ego = ma.ego_from_odometry(msg, self.param("map_frame"), self.param("base_frame"))
        except ma.AdapterError as err:
            return self._warn(f"odometry rejected: {err}")
        self._flush_pending(ego.stamp_ns)
        warning = self.inputs.update_ego(ego, self._now_ns())
        self._warn(warning)
        self._now_ns()  # log a reset the update itself made
        if warning is None and self.param("trigger") == "odometry":
            self._pending_since_ns = time.monotonic_ns()
            self._draw_if_synced()
            if self._pending_since_ns is not None and self.sync_timer is None:
                self.sync_timer = self.create_timer(SYNC_POLL_S, self.on_sync_timeout,
                                                    clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _draw_if_synced(self) -> None:
        # Topics are not ordered against each other in DDS: on a bag replay the odometry of stamp t may arrive
        # before the perception of stamp t. Wait for it (ExactTime-like), but never longer than sync_timeout_s.
        if self._pending_since_ns is not None and self.inputs.inputs_caught_up() and self.publish_frame():
            self._done_pending()

    def _flush_pending(self, next_stamp_ns: int) -> None:
        """A newer odometry came while a frame still waits for its perception: draw that frame now with what is
        in (as sync_timeout_s would), so that every odometry stamp yields its frame; the cache keeps only the
        newest ego, so waiting longer would lose the older stamp."""
        pending = self.inputs.ego
        if self._pending_since_ns is None or pending is None or next_stamp_ns <= pending.stamp_ns:
            return
        self.publish_frame()
        self._done_pending()  # drawn, or not drawable (no map, stale): the newer stamp replaces it either way

    def _done_pending(self) -> None:
        self._pending_since_ns = None
        if self.sync_timer is not None:
            self.destroy_timer(self.sync_timer)
            self.sync_timer = None

    @guarded
    def on_timer(self) -> None:
        if self.param("trigger") == "timer":
            self.publish_frame()

    @guarded
    def on_sync_timeout(self) -> None:
        if self._pending_since_ns is not None and \
                time.monotonic_ns() - self._pending_since_ns > self.param("sync_timeout_s") * NS_PER_S:
            # draw without the late stream; a frame that cannot be drawn yet (no map) stays pending
            if self.publish_frame():
                self._done_pending()

    # -- output -------------------------------------------------------------------------------------------
    def publish_frame(self) -> bool:
        """Rasterize the newest scene and publish image + states with the same header; False if not possible."""
        scene, reason = self.inputs.scene(self._now_ns())
        if scene is None:
            if not reason.startswith("no new odometry"):
                self._warn(f"no BEV frame: {reason}")
            return False
        raster = self.rasterizer.rasterize(scene)
        states = state_vector(scene.ego, scene.lane_map, scene.lights, self.cfg)  # every STATE_NAMES entry
        stamp = scene.ego.stamp_ns
        base = self.param("base_frame")
        self.bev_pub.publish(ma.bev_to_image(raster, stamp, self.factory, base))
        pose = EgoPose(scene.ego.x_m, scene.ego.y_m, scene.ego.yaw_rad)
        self.states_pub.publish(ma.states_to_msg(states, pose, stamp, self.factory, base,
                                                 input_stamps_ns=scene.input_stamps_ns()))
        if self.rgb_pub.get_subscription_count():  # a picture for a viewer only: costs ~1 ms per frame
            self.rgb_pub.publish(ma.rgb_to_image(render_rgb(raster, self.cfg), stamp, self.factory, base))
        self.inputs.mark_drawn(stamp)
        self.frames_published += 1
        return True


def main(args: list[str] | None = None) -> None:
    """Console-script / ``ros2 run vtt_ros bev_node`` entry point."""
    run_node(BevNode, args, __doc__ or "")


if __name__ == "__main__":
    main()
