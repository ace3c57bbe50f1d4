"""planner_node: run VTT on each BEV frame and publish the trajectory and the interpretable cost maps.

Subscribes ``/planning/bev`` (sensor_msgs/Image) + ``/planning/bev_states`` (sensor_msgs/JointState), paired by
their identical stamp, ``/perception/objects`` and, for the hybrid / rules backends, ``/map/lanes``,
``/planning/route`` and ``/perception/traffic_lights``. A frame is planned with the perception and light frames
bev_node drew it from (their stamps come with its states; it waits up to ``input_sync_timeout_s`` for them, see
vtt_ros.planning.frame_sync), so the plan never depends on which topic happened to arrive first.
Backends (parameter ``backend``):

- ``hybrid`` (default): every frame a set of proposals (the VTT trajectory, lane-following proposals at several
  speeds and offsets, the previous plan, a comfortable stop), scored PDM-style with VTT's learned cost maps as one
  term; the best admissible proposal wins, a stop only when none is (vtt_ros.planning.hybrid);
- ``vtt``: the network's trajectory, vetoed by the rule-based safety gate (a comfortable stop on a violation);
- ``rules``: the hybrid scoring without the learned cost (a PDM-Closed-like baseline, no network);
- ``constant_velocity``: keep speed and heading (baseline).

Publishes:

- ``/planning/trajectory`` nav_msgs/Path in ``map``: 12 poses stamped at plan time + k * 0.5 s (speed is
  recoverable), header stamp = the BEV stamp;
- ``/planning/cost_map_00`` .. ``/planning/cost_map_11`` nav_msgs/OccupancyGrid: the temporal cost map for
  t = 0.5 .. 6.0 s (0..100 = the model's occupancy probability in percent), ``/planning/cost_map_aggregated``
  (max over time) and ``/planning/route_svf`` (state-visitation frequency over the VI horizon, clipped to 100);
  ego-aligned grids whose ``info.origin`` is the raster's rear-right corner in ``map`` (they overlay in RViz);
- ``/planning/candidates`` visualization_msgs/MarkerArray (hybrid / rules, while subscribed): every proposal a
  LINE_STRIP coloured by score, the winner wider, per-term scores in ``text``;
- ``/diagnostics`` diagnostic_msgs/DiagnosticArray: per-stage milliseconds, the plan's stamp, whether a stop
  replaced the plan and why, the winner's per-term scores (hybrid / rules).

QoS: trajectory and cost maps are reliable + transient-local, depth 1 (like nav2's map / costmap topics), so a
visualiser that joins late gets the newest plan at once. A grid topic without subscribers is not built or
published (it costs a frame's budget); a visualiser joining gets the grids of the next frame. All inference and
checks live in vtt_ros.planning.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile
from sensor_msgs.msg import Image, JointState
from visualization_msgs.msg import MarkerArray

import msg_adapters as ma
from msg_adapters.diagnostics import ERROR, OK, WARN, Health, health_to_diagnostics
from vtt_ros import topics
from vtt_ros.bev.costmap import to_occupancy_values
from vtt_ros.geometry import ego_to_world
from vtt_ros.nodes.common import (
    STREAM_QOS,
    WarningThrottle,
    create_output_publisher,
    freeze_startup_objects,
    guarded,
    on_clock_jump,
    qos_of,
    run_node,
)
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
from vtt_ros.planning.backends import ConstantVelocityBackend, PlannerBackend
from vtt_ros.planning.frame_sync import InputSync, PendingFrame
from vtt_ros.planning.hybrid import HybridConfig, ScoreWeights
from vtt_ros.planning.liveness import FrameLivenessConfig, FrameWatchdog
from vtt_ros.planning.pipeline import PlanningPipeline, PlanResult
from vtt_ros.planning.safety import SafetyLimits

BACKENDS = ("hybrid", "vtt", "rules", "constant_velocity")
MODEL_BACKENDS = frozenset({"hybrid", "vtt"})  # the ones that run the network
TIME_JUMP_S = 1.0  # a clock jump larger than this (either way) resets the BEV watchdog
FIX_HINT = ("Set the BEV geometry parameters to the checkpoint's (the shipped one: the nodes' defaults, or "
            "--params-file params/bev_fast.yaml; at run time set them atomically) or load a checkpoint that matches")
PIPELINE_MODE = {"hybrid": "hybrid", "vtt": "vtt", "rules": "rules", "constant_velocity": "vtt"}
RUNTIMES = ("torch", "onnx", "int8")
PAIR_BUFFER = 8  # unpaired images / states kept while waiting for their partner
OBJECTS_BUFFER = 20  # perception frames kept so a frame is checked against the objects of its own stamp
SYNC_POLL_S = 0.02  # how often a frame waiting for its perception checks input_sync_timeout_s (wall clock)

_LIMITS = SafetyLimits()
_WEIGHTS = ScoreWeights()
_LIVE = FrameLivenessConfig()
_TERM = "hybrid / rules: weight of the proposal score term "
_GATE = "safety gate: a plan that "
PARAMETERS: ParameterTable = {
    **BEV_GEOMETRY,
    "backend": Param("hybrid", "'hybrid': proposals scored with the network's cost maps, the best admissible wins; "
                     "'vtt': the network's trajectory + safety gate; 'rules': the hybrid scoring without the "
                     "network; 'constant_velocity': keep speed and heading; a change loads the new backend first "
                     "and is rejected if it fails", choices=BACKENDS),
    "checkpoint": Param("", "vtt_ros checkpoint file; empty = the shipped default; a change loads it (rejected "
                        "with the reason if it fails or does not match the BEV geometry)"),
    "num_threads": Param(1, "torch / onnxruntime intra-op threads (1: on 2 cores the three nodes and the sensors "
                         "share, intra-op threads cost more latency than they save)", (1, 64)),
    "runtime": Param("torch", "'torch' fp32, 'onnx' onnxruntime fp32, 'int8' onnxruntime int8 (exported on first "
                     "use)", choices=RUNTIMES),
    "vi_temperature": Param(1.0, "soft value iteration temperature (1 = as trained; lower: greedier plans)",
                            (0.05, 20.0)),
    "map_frame": Param("map", "frame of the published trajectory and grids"),
    "publish_cost_maps": Param(True, "publish the 12 temporal cost maps, the aggregate and the route SVF (each only "
                               "while it has a subscriber)"),
    "input_sync_timeout_s": Param(0.2, "wall time a BEV frame waits for the perception / traffic-light frame "
                                  "bev_node drew it from (they come on other topics, in any order) before it is "
                                  "planned with the newest one not after its stamp (warned), s", (0.0, 60.0)),
    "input_queue_depth": Param(1, "BEV images queued: 1 = always plan on the newest (a planner slower than its "
                               "input skips frames instead of falling ever further behind); a replay that "
                               "publishes frames ahead sets more; a change resubscribes", (1, 100)),
    **bound(ScoreWeights, {
        "hybrid.weights.progress": Param(_WEIGHTS.progress, _TERM + "'progress along the route'", (0.0, 100.0),
                                         field="progress"),
        "hybrid.weights.ttc": Param(_WEIGHTS.ttc, _TERM + "'time to collision'", (0.0, 100.0), field="ttc"),
        "hybrid.weights.comfort": Param(_WEIGHTS.comfort, _TERM + "'comfort' (accel, jerk, yaw rate bounds)",
                                        (0.0, 100.0), field="comfort"),
        "hybrid.weights.lane_keeping": Param(_WEIGHTS.lane_keeping, _TERM + "'lane-centre keeping'", (0.0, 100.0),
                                             field="lane_keeping"),
        "hybrid.weights.speed_limit": Param(_WEIGHTS.speed_limit, _TERM + "'speed-limit compliance'", (0.0, 100.0),
                                            field="speed_limit"),
        "hybrid.weights.learned_cost": Param(_WEIGHTS.learned_cost, _TERM + "'learned cost' (occupancy cost of "
                                             "the footprint under VTT's 12 temporal cost maps; hybrid only)",
                                             (0.0, 100.0), field="learned_cost"),
        "hybrid.weights.svf_prior": Param(_WEIGHTS.svf_prior, "hybrid: share of the learned term given to the route "
                                          "SVF (0: the cost maps alone, 1: the SVF alone)", (0.0, 1.0),
                                          field="svf_prior"),
    }),
    **bound(FrameLivenessConfig, {
        "liveness.frame_deadline_s": Param(_LIVE.frame_deadline_s, "no BEV frame for this long (node clock): "
                                           "publish stop plans along the last plan and say why in /diagnostics, "
                                           "s; 0 = off (replays, which are lock-step)", (0.0, 10.0),
                                           field="frame_deadline_s"),
        "liveness.stop_period_s": Param(_LIVE.stop_period_s, "while starved of BEV frames: one stop plan per this, "
                                        "s (a change restarts the check timer)", (0.01, 5.0), field="stop_period_s"),
        "liveness.stop_decel_mps2": Param(_LIVE.stop_decel_mps2, "deceleration of those stop plans, m/s^2",
                                          (0.1, 10.0), field="stop_decel_mps2"),
    }),
    "safety.enabled": Param(True, "backend vtt: rule-based gate that replaces unsafe plans by a comfortable stop "
                            "(hybrid / rules judge every proposal themselves)"),
    **bound(SafetyLimits, {
        "safety.max_accel_mps2": Param(_LIMITS.max_accel_mps2, _GATE + "accelerates harder than this, m/s^2, is "
                                       "replaced", (0.0, 100.0), field="max_accel_mps2"),
        "safety.max_decel_mps2": Param(_LIMITS.max_decel_mps2, _GATE + "brakes harder than this, m/s^2, is "
                                       "replaced", (0.0, 100.0), field="max_decel_mps2"),
        "safety.max_curvature_1pm": Param(_LIMITS.max_curvature_1pm, _GATE + "curves tighter than this, 1/m, is "
                                          "replaced", (0.0, 100.0), field="max_curvature_1pm"),
        "safety.max_speed_mps": Param(_LIMITS.max_speed_mps, _GATE + "goes faster than this, m/s, is replaced",
                                      (0.0, 100.0), field="max_speed_mps"),
        "safety.max_offroad_fraction": Param(_LIMITS.max_offroad_fraction, _GATE + "puts more than this fraction "
                                             "of the footprint samples of a waypoint off the drivable area is "
                                             "replaced", (0.0, 100.0), field="max_offroad_fraction"),
        "safety.offroad_horizon_s": Param(_LIMITS.offroad_horizon_s, "only waypoints up to this time are checked "
                                          "against the drivable area (the map may end), s", (0.0, 100.0),
                                          field="offroad_horizon_s"),
        "safety.collision_horizon_s": Param(_LIMITS.collision_horizon_s, "only waypoints up to this time are "
                                            "checked against the predicted object boxes, s", (0.0, 100.0),
                                            field="collision_horizon_s"),
        "safety.collision_at_fault_only": Param(_LIMITS.collision_at_fault_only, "a predicted contact vetoes "
                                                "the plan only when it is the ego's fault (not a faster object "
                                                "meeting the standing ego, not one hitting it from behind, not one "
                                                "overlapping now: the hybrid scorer's rule); false: every overlap "
                                                "vetoes",
                                                field="collision_at_fault_only"),
        "safety.standing_mps": Param(_LIMITS.standing_mps, "collision_at_fault_only: the ego is standing below "
                                     "this speed, m/s", (0.0, 5.0), field="standing_mps"),
        "safety.rear_end_heading_rad": Param(_LIMITS.rear_end_heading_rad, "collision_at_fault_only: a contact "
                                             "from behind is not the ego's fault only for an object heading the "
                                             "ego's way within this, rad", (0.0, 3.1416),
                                             field="rear_end_heading_rad"),
        "safety.safe_stop_decel_mps2": Param(_LIMITS.safe_stop_decel_mps2, "deceleration of the comfortable stop "
                                             "that replaces an unsafe plan, m/s^2", (0.0, 100.0),
                                             field="safe_stop_decel_mps2"),
        "safety.firm_stop_decel_mps2": Param(_LIMITS.firm_stop_decel_mps2, "the firmest stop tried when the "
                                             "comfortable one would overlap a predicted object (the first firmer "
                                             "one that does not is used), m/s^2; <= controller_node's "
                                             "limits.max_decel_mps2; <= safe_stop_decel_mps2: never firmer",
                                             (0.0, 100.0), field="firm_stop_decel_mps2"),
        "safety.firm_stop_levels": Param(_LIMITS.firm_stop_levels, "decelerations tried above the comfortable "
                                         "one, evenly spaced up to firm_stop_decel_mps2", (0, 10),
                                         field="firm_stop_levels"),
    }),
}


def make_backend(values: dict[str, Any]) -> PlannerBackend:
    """Build the backend a parameter set asks for (raises ValueError / CheckpointError with a reason)."""
    check_choices(PARAMETERS, values, ("backend",))
    if values["backend"] not in MODEL_BACKENDS:  # rules: the pipeline only needs the backend's frame timing
        return ConstantVelocityBackend()
    check_choices(PARAMETERS, values, ("runtime",))
    if values["runtime"] == "torch":
        from vtt_ros.planning.vtt_backend import TorchBackend  # torch is imported only when needed

        backend = TorchBackend(values["checkpoint"] or None, values["num_threads"])
    else:
        from vtt_ros.planning.onnx_backend import OnnxBackend

        precision = "int8" if values["runtime"] == "int8" else "fp32"
        backend = OnnxBackend(values["checkpoint"] or None, precision, values["num_threads"])
    backend.check_bev(bev_config_from_values(values))
    backend.set_temperature(values["vi_temperature"])
    return backend


class PlannerNode(Node):
    """Pairs BEV image + states by stamp, plans, gates, publishes."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("planner_node", **kwargs)
        declare_table(self, PARAMETERS)
        self.factory = ma.RclpyFactory()
        self._warn = WarningThrottle(self)
        self._pending_backend: PlannerBackend | None = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.backend_error = ""
        self.pipeline: PlanningPipeline | None = None
        # perception / light frames by stamp, and the BEV frames waiting for the ones they were drawn from
        self.sync = InputSync(self.param("input_sync_timeout_s"), OBJECTS_BUFFER, PAIR_BUFFER)
        self.sync_timer: Any = None
        self._configure(make_backend_safely=True)
        self.images: dict[int, Image] = {}
        self.states: dict[int, JointState] = {}
        self.lane_map: Any = None  # the newest LaneMap: one object per map message (the planner caches by it)
        self.route: Any = None
        self.plans_published = 0
        self.safe_stops = 0
        self.path_pub = create_output_publisher(self, Path, topics.TRAJECTORY.name, qos_of(topics.TRAJECTORY))
        self.cost_pubs = [create_output_publisher(self, OccupancyGrid, topic.name, qos_of(topic))
                          for topic in topics.COST_MAPS]
        self.aggregate_pub = create_output_publisher(self, OccupancyGrid, topics.COST_MAP_AGGREGATED.name,
                                                     qos_of(topics.COST_MAP_AGGREGATED))
        self.svf_pub = create_output_publisher(self, OccupancyGrid, topics.ROUTE_SVF.name, qos_of(topics.ROUTE_SVF))
        self.diag_pub = create_output_publisher(self, DiagnosticArray, topics.DIAGNOSTICS_TOPIC.name,
                                                qos_of(topics.DIAGNOSTICS_TOPIC))
        self._bev_subscriptions = self._subscribe_bev()
        self.candidates_pub = create_output_publisher(self, MarkerArray, topics.CANDIDATES.name,
                                                      qos_of(topics.CANDIDATES))
        self.create_subscription(MarkerArray, topics.OBJECTS.name, self.on_objects, qos_of(topics.OBJECTS))
        self.create_subscription(MarkerArray, topics.MAP.name, self.on_map, qos_of(topics.MAP))
        self.create_subscription(Path, topics.ROUTE.name, self.on_route, qos_of(topics.ROUTE))
        self.create_subscription(MarkerArray, topics.LIGHTS.name, self.on_lights, qos_of(topics.LIGHTS))
        self.watchdog = FrameWatchdog(read_config(FrameLivenessConfig, PARAMETERS, table_values(self, PARAMETERS)))
        self.watchdog_timer = self.create_timer(self.watchdog.config.stop_period_s, self.on_watchdog)
        # a clock jump (use_sim_time: the first /clock, a bag played again or looped) starts a new time line: the
        # watchdog forgets the old one instead of counting the jump as starvation
        self._jump_handle = on_clock_jump(self, TIME_JUMP_S, lambda _jump: self._on_time_jump())

    def _on_time_jump(self) -> None:
        self.watchdog.reset()
        self.sync.clear()  # stamps of the old time line would make frames of the new one look late or lost

    def _subscribe_bev(self) -> list[Any]:
        # Only the image queue is shortened: with both at depth 1 the two topics skip to different stamps and
        # rarely pair (seen in vtt-stack's multi-threaded executor: 95 % of the frames lost). The states are
        # tiny, so their queue keeps every recent stamp and the newest image always finds its partner.
        def qos(depth: int) -> QoSProfile:
            return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=STREAM_QOS.reliability,
                              durability=STREAM_QOS.durability)

        depth = self.param("input_queue_depth")
        return [self.create_subscription(Image, topics.BEV.name, self.on_image, qos(depth)),
                self.create_subscription(JointState, topics.BEV_STATES.name, self.on_states,
                                         qos(max(depth, PAIR_BUFFER)))]

    # -- parameters ---------------------------------------------------------------------------------------
    def param(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        names = {p.name for p in params}
        try:
            values = table_values(self, PARAMETERS, params)
            bev_config_from_values(values)
            read_config(SafetyLimits, PARAMETERS, values)
            read_config(FrameLivenessConfig, PARAMETERS, values).validate()
            if names & {"backend", "checkpoint", "num_threads", "runtime", *BEV_GEOMETRY}:
                # load now, so that a bad checkpoint is rejected with its reason and the old one keeps running
                self._pending_backend = make_backend(values)
            target = self._pending_backend or (self.pipeline.backend if self.pipeline else None)
            if hasattr(target, "set_temperature"):  # e.g. an old ONNX graph with the temperature fixed at 1
                target.set_temperature(values["vi_temperature"])
        except Exception as err:  # noqa: BLE001 - any load failure must become a rejection, not a crash
            return SetParametersResult(successful=False, reason=f"{type(err).__name__}: {err}")
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self._configure(make_backend_safely=False)
        if any(p.name in ("checkpoint", "runtime", "backend") for p in params):
            freeze_startup_objects()  # the new model's objects join the start-up set (see common.py)
        if any(p.name.startswith("liveness.") for p in params):
            self.watchdog = FrameWatchdog(read_config(FrameLivenessConfig, PARAMETERS, table_values(self, PARAMETERS)))
            self.destroy_timer(self.watchdog_timer)  # not cancel(): a cancelled ready timer raises in the executor
            self.watchdog_timer = self.create_timer(self.watchdog.config.stop_period_s, self.on_watchdog)
        if any(p.name == "input_queue_depth" for p in params):
            for subscription in self._bev_subscriptions:
                self.destroy_subscription(subscription)
            self._bev_subscriptions = self._subscribe_bev()

    def _configure(self, make_backend_safely: bool) -> None:
        values = table_values(self, PARAMETERS)
        self.sync.timeout_s = values["input_sync_timeout_s"]
        backend = self._pending_backend or (self.pipeline.backend if self.pipeline else None)
        self._pending_backend = None
        if backend is None and make_backend_safely:
            try:
                backend = make_backend(values)
                self.backend_error = ""
            except Exception as err:  # noqa: BLE001 - keep running, but refuse to plan and say why
                # never a silent fallback to another planner: without a plan the controller brakes, and
                # /diagnostics says what is wrong and what to set
                self.backend_error = f"{type(err).__name__}: {err}"
                self.get_logger().error(f"not planning: cannot load backend '{values['backend']}' "
                                        f"({self.backend_error}). {FIX_HINT}")
                self.pipeline = None
                return
        if backend is None:  # still none usable (a start-up failure not fixed by a parameter change)
            return
        self.backend_error = ""
        if hasattr(backend, "set_temperature"):
            try:
                backend.set_temperature(values["vi_temperature"])
            except ValueError as err:  # only at start-up: at run time the on-set callback rejected it already
                self.get_logger().error(f"vi_temperature {values['vi_temperature']} not applied: {err}")
        limits = read_config(SafetyLimits, PARAMETERS, values)
        hybrid = HybridConfig(weights=read_config(ScoreWeights, PARAMETERS, values))
        self.pipeline = PlanningPipeline(backend, bev_config_from_values(values), limits,
                                         safety_enabled=values["safety.enabled"],
                                         mode=PIPELINE_MODE[values["backend"]], hybrid_cfg=hybrid)

    # -- inputs -------------------------------------------------------------------------------------------
    @guarded
    def on_image(self, msg: Image) -> None:
        self._store(self.images, ma.stamp_to_ns(msg.header.stamp), msg)

    @guarded
    def on_states(self, msg: JointState) -> None:
        self._store(self.states, ma.stamp_to_ns(msg.header.stamp), msg)

    @guarded
    def on_objects(self, msg: MarkerArray) -> None:
        try:
            frame, _warnings = ma.objects_from_markers(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            return self._warn(f"objects ignored by the safety gate: {err}")
        self.sync.add_input("perception", frame.stamp_ns, frame)
        self._plan_released()

    @guarded
    def on_map(self, msg: MarkerArray) -> None:
        try:
            lane_map, warnings = ma.lane_map_from_markers(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            return self._warn(f"map ignored by the planner (the previous one stays): {err}")
        for warning in warnings:
            self._warn(f"map: {warning}", kind="map")
        self.lane_map = lane_map

    @guarded
    def on_route(self, msg: Path) -> None:
        try:
            self.route = ma.route_from_path(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            self._warn(f"route ignored by the planner (the previous one stays): {err}")

    @guarded
    def on_lights(self, msg: MarkerArray) -> None:
        try:
            frame = ma.lights_from_markers(msg, self.param("map_frame"))
        except ma.AdapterError as err:
            return self._warn(f"traffic lights ignored by the planner: {err}")
        self.sync.add_input("lights", frame.stamp_ns, frame)
        self._plan_released()

    def _store(self, buffer: dict[int, Any], stamp_ns: int, msg: Any) -> None:
        buffer[stamp_ns] = msg
        while len(buffer) > PAIR_BUFFER:
            buffer.pop(min(buffer))
        if stamp_ns in self.images and stamp_ns in self.states:
            states = self.states.pop(stamp_ns)
            self.sync.add_frame(PendingFrame(stamp_ns, (self.images.pop(stamp_ns), states),
                                             ma.input_stamps_from_msg(states), time.monotonic_ns()))
            for old in [s for s in self.images if s < stamp_ns]:
                self.images.pop(old)  # older unpaired frames will never be planned for
            for old in [s for s in self.states if s < stamp_ns]:
                self.states.pop(old)
            self._plan_released()

    def _plan_released(self) -> None:
        """Plan every frame whose inputs are in (or waited long enough); poll while one still waits."""
        for frame in self.sync.release(time.monotonic_ns()):
            if frame.missing:
                self._warn(f"frame {frame.stamp_ns} planned without the {' and '.join(frame.missing)} frame it was "
                           f"drawn from (not in within input_sync_timeout_s = {self.sync.timeout_s} s, or lost); "
                           "using the newest one not after its stamp", kind="input sync")
            image, states = frame.payload
            self.plan(image, states, frame.inputs["perception"], frame.inputs["lights"], frame.missing)
        if self.sync.pending and self.sync_timer is None:
            self.sync_timer = self.create_timer(SYNC_POLL_S, self.on_sync_poll,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif not self.sync.pending and self.sync_timer is not None:
            self.destroy_timer(self.sync_timer)  # not cancel(): a cancelled ready timer raises in the executor
            self.sync_timer = None

    @guarded
    def on_sync_poll(self) -> None:
        self._plan_released()

    # -- planning -----------------------------------------------------------------------------------------
    def plan(self, image: Image, states_msg: JointState, objects: Any = None, lights: Any = None,
             missing_inputs: list[str] | None = None) -> None:
        """Plan one frame with the perception and light frames it was drawn from (None: none);
        ``missing_inputs``: the streams whose drawn frame did not come (said in /diagnostics)."""
        if self.pipeline is None:
            reason = f"not planning: {self.backend_error}. {FIX_HINT}"
            self._warn(reason, kind="no backend")
            return self._publish_health(ERROR, reason, {})
        t0 = time.perf_counter()
        try:
            stamp, raster = ma.bev_from_image(image)
            _stamp, states, pose = ma.states_from_msg(states_msg, self.pipeline.state_names)
            result = self.pipeline.plan(raster, states, pose, stamp, objects, self.lane_map, self.route, lights)
        except (ma.AdapterError, ValueError) as err:
            self._warn(f"frame skipped: {err}")
            return self._publish_health(ERROR, f"frame skipped: {err}", {})
        t1 = time.perf_counter()
        self.path_pub.publish(ma.trajectory_to_path(result.trajectory, self.factory, self.param("map_frame")))
        now_ns = self.get_clock().now().nanoseconds
        if now_ns > 0:  # 0: use_sim_time before the first /clock - no time line to watch yet
            self.watchdog.planned(result.trajectory, now_ns)
        if self.param("publish_cost_maps"):
            self._publish_grids(result)
        if result.hybrid is not None and self.candidates_pub.get_subscription_count():
            self._publish_candidates(result, pose)
        t2 = time.perf_counter()
        self.plans_published += 1
        if result.safe_stop_used:
            self.safe_stops += 1
            self._warn("safe stop: " + "; ".join(result.gate.reasons), kind="safety")
        timings = {**result.timings_ms, "publish_ms": (t2 - t1) * 1e3, "total_ms": (t2 - t0) * 1e3}
        level = WARN if result.safe_stop_used else OK
        message = ("safe stop: " + "; ".join(result.gate.reasons)) if result.safe_stop_used else "ok"
        details = {**result.backend_output.details, **_frame_details(result)}
        if missing_inputs:
            details["inputs_not_as_drawn"] = ",".join(missing_inputs)
        self._publish_health(level, message, timings, details)

    @guarded
    def on_watchdog(self) -> None:
        """BEV frames stopped coming (bev_node dead, frozen or starved): stop plans along the last plan."""
        stop = self.watchdog.check(self.get_clock().now().nanoseconds)
        if stop is not None:
            self.path_pub.publish(ma.trajectory_to_path(stop.trajectory, self.factory, self.param("map_frame")))
            self._warn(stop.reason, kind="no BEV frames")
            self._publish_health(ERROR, stop.reason, {}, {"safe_stop": "true", "safe_stop_reason": stop.reason})

    def _publish_candidates(self, result: PlanResult, pose: Any) -> None:
        hybrid = result.hybrid
        paths = np.stack([ego_to_world(c[:, :2], pose.x_m, pose.y_m, pose.yaw_rad) for c in hybrid.candidates])
        scores = [hybrid.term_scores(k) for k in range(len(hybrid.labels))]
        self.candidates_pub.publish(ma.candidates_to_markers(paths, hybrid.labels, scores, hybrid.admissible,
                                                             hybrid.index, result.stamp_ns, self.factory,
                                                             self.param("map_frame")))

    def _publish_grids(self, result: PlanResult) -> None:
        # A grid nobody subscribes to is not built: 14 grids per frame are a large share of a frame's budget.
        # A late-joining visualiser gets the next frame's grids (latched from then on).
        out, frame = result.backend_output, self.param("map_frame")
        if out.cost_maps is not None and result.grid is not None:
            for k, pub in enumerate(self.cost_pubs[:len(out.cost_maps)]):
                if pub.get_subscription_count():
                    values = to_occupancy_values(out.cost_maps[k], max_value=1.0)
                    pub.publish(ma.grid_to_occupancy(values, result.grid, result.stamp_ns, self.factory, frame))
            if self.aggregate_pub.get_subscription_count():
                aggregate = to_occupancy_values(out.cost_maps.max(axis=0), max_value=1.0)
                self.aggregate_pub.publish(ma.grid_to_occupancy(aggregate, result.grid, result.stamp_ns,
                                                                self.factory, frame))
        if out.route_svf is not None and result.svf_grid is not None and self.svf_pub.get_subscription_count():
            values = to_occupancy_values(out.route_svf, max_value=1.0)
            self.svf_pub.publish(ma.grid_to_occupancy(values, result.svf_grid, result.stamp_ns, self.factory, frame))

    def _publish_health(self, level: int, message: str, timings: dict[str, float],
                        details: dict[str, str] | None = None) -> None:
        values = {k: f"{v:.2f}" for k, v in timings.items()}
        values.update(details or {})
        name = getattr(self.pipeline.backend, "name", "?") if self.pipeline is not None else "none"
        values.update(backend=name, plans=str(self.plans_published),
                      safe_stops=str(self.safe_stops))
        report = Health("vtt_ros/planner_node", level, message, values)
        self.diag_pub.publish(health_to_diagnostics([report], self.get_clock().now().nanoseconds, self.factory))


def _frame_details(result: PlanResult) -> dict[str, str]:
    """Per-frame /diagnostics values: the plan's stamp, whether a stop replaced it and why, the winner's scores."""
    details = {"plan_stamp_ns": str(result.stamp_ns), "safe_stop": "true" if result.safe_stop_used else "false"}
    if result.safe_stop_used:
        details["safe_stop_reason"] = "; ".join(result.gate.reasons)
    hybrid = result.hybrid
    if hybrid is not None:
        details.update({f"winner.{k}": f"{v:.3f}" for k, v in hybrid.term_scores().items()})
        details.update({"winner": hybrid.label, "candidates": str(len(hybrid.labels)),
                        "admissible": str(int(np.sum(hybrid.admissible)))})
        if hybrid.stop_reason:
            details["stop_reason"] = hybrid.stop_reason
    return details


def main(args: list[str] | None = None) -> None:
    """Console-script / ``ros2 run vtt_ros planner_node`` entry point."""
    run_node(PlannerNode, args, __doc__ or "")


if __name__ == "__main__":
    main()
