"""The policy driving closed-loop in world-sim, in one process and without ROS (for collecting DAgger data).

:class:`InProcessStack` holds what the three nodes hold, built from the same core objects (no second
rasterizer, planner or controller): bev_node's :class:`~vtt_ros.bev.BevInputs` + :class:`~vtt_ros.bev.
BevRasterizer` + :func:`~vtt_ros.bev.state_vector`, planner_node's :class:`~vtt_ros.planning.pipeline.
PlanningPipeline` (backend + safety gate + safe stop) and controller_node's :class:`~vtt_ros.control.
MpcController` behind :func:`~vtt_ros.control.safety.input_problem`, all with the nodes' default parameters
(:func:`rollout_world_sim`: the controller without a solver wall-time limit, ``ROLLOUT_MPC``).

:func:`rollout_world_sim` steps like the harness's lock-step loop (``vtt_ros/harness/runner.py``
``_closed_loop`` with ``_SumoWorld``): at each 0.1 s stamp ``t`` the world is stepped with the ego at its pose
at ``t`` (the first stamp is the world right after reset), perception and lights are fed in before odometry,
the planner plans for ``t``, the controller answers at ``t + 0.05 s`` (the harness's half-step clock tick)
and the ego moves 0.1 s through the kinematic bicycle with that command. The one difference: over DDS the
controller's 20 Hz timer may also fire at ``t`` with the previous plan (racy, see the README's run-to-run
variation); here it solves once per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from vtt_ros.bev import BevConfig, BevInputs, BevRasterizer, state_vector
from vtt_ros.bev.states import EgoPose
from vtt_ros.control.bicycle import KinematicBicycle
from vtt_ros.control.command import CommandMode, ControlCommand
from vtt_ros.control.mpc import MpcConfig, MpcController
from vtt_ros.control.safety import ControlInputLimits, input_problem
from vtt_ros.dagger.relabel import ExpertPath, RelabelConfig
from vtt_ros.logs.reader import LogData
from vtt_ros.planning.backends import PlannerBackend
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.scene import EgoState, LaneMap, ObjectsFrame, Route, TrafficLightsFrame, VehicleGeometry
from vtt_ros.sim.episode import LogFrames
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.units import NS_PER_S

SIM_STEP_NS = NS_PER_S // 10  # the harness's step
# the controller of a rollout, as the harness's replay runs it (runner.REPLAY_PARAMS): no wall-time
# limit on a solve (max_iter still bounds it), which under load would cut solves short (brakes): a rollout is
# then the same on any machine load, in any process or Ray task
ROLLOUT_MPC = MpcConfig(time_limit_s=0.0)


@dataclass
class RolloutConfig:
    """How long and how far a rollout may go."""

    max_s: float = 60.0  # at most this much of the log's duration
    sensor_range_m: float = 60.0  # perception range (the expert logs were recorded with 60 m)
    max_deviation_m: float = 8.0  # end the rollout this far from the expert's path: lost, nothing more to learn


@dataclass
class Rollout:
    """What one closed-loop drive produced."""

    frames: LogFrames  # the visited ego states and what the ego saw (objects, lights), one per 0.1 s
    end_reason: str  # "max_duration" | "log_ended" | "lost" (deviation) | "sim_error: ..."
    max_deviation_m: float = 0.0
    safe_stops: int = 0  # plans replaced by the safety gate's stop
    brakes: int = 0  # controller commands that were not tracking (stale inputs, solver failures)
    plan_ms: list[float] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return self.frames.duration_s


class InProcessStack:
    """bev_node + planner_node + controller_node as plain objects (the nodes' default parameters)."""

    def __init__(self, backend: PlannerBackend, bev_cfg: BevConfig, lane_map: LaneMap, route: Route | None,
                 mpc: MpcConfig | None = None) -> None:
        self.cfg = bev_cfg
        self.inputs = BevInputs(bev_cfg)
        self.rasterizer = BevRasterizer(bev_cfg)
        self.pipeline = PlanningPipeline(backend, bev_cfg)
        self.controller = MpcController(mpc or MpcConfig())
        self.control_limits = ControlInputLimits()
        self.inputs.update_map(lane_map)
        if route is not None:
            self.inputs.update_route(route)
        self.trajectory = None  # the newest plan (map frame), what controller_node tracks
        self.ego: EgoState | None = None  # the newest odometry controller_node has
        self.objects: ObjectsFrame | None = None  # the newest perception planner_node's gate sees

    def perceive(self, objects: ObjectsFrame | None, lights: TrafficLightsFrame | None) -> None:
        """Perception and lights of a stamp (they arrive before its odometry)."""
        if objects is not None:
            self.inputs.update_objects(objects)
            self.objects = objects
        if lights is not None:
            self.inputs.update_lights(lights)

    def plan(self, ego: EgoState) -> object | None:
        """Odometry in: draw the BEV (bev_node, trigger=odometry) and plan (planner_node); the PlanResult or
        None when no frame can be drawn yet."""
        self.ego = ego
        if self.inputs.update_ego(ego) is not None:
            return None
        scene, _reason = self.inputs.scene(ego.stamp_ns)
        if scene is None:
            return None
        raster = self.rasterizer.rasterize(scene)
        states = state_vector(scene.ego, scene.lane_map, scene.lights, self.cfg, self.pipeline.state_names)
        self.inputs.mark_drawn(scene.ego.stamp_ns)
        pose = EgoPose(scene.ego.x_m, scene.ego.y_m, scene.ego.yaw_rad)
        result = self.pipeline.plan(raster, states, pose, scene.ego.stamp_ns, self.objects)
        self.trajectory = result.trajectory
        return result

    def command(self, now_ns: int) -> ControlCommand:
        """controller_node.compute: the MPC when the inputs are usable, otherwise a brake; never non-finite."""
        problem = input_problem(self.ego, self.trajectory, now_ns, self.control_limits)
        if problem is None:
            try:
                cmd = self.controller.control(self.ego, self.trajectory, now_ns)
            except (ValueError, ArithmeticError) as err:
                cmd = self.controller.brake(self.ego, now_ns, f"controller error: {type(err).__name__}: {err}")
        else:
            cmd = self.controller.brake(self.ego, now_ns, problem)
        if not cmd.is_finite():
            cmd = self.controller.brake(None, now_ns, "non-finite command")
        return cmd


def rollout_world_sim(log: LogData, backend: PlannerBackend, bev_cfg: BevConfig,
                      cfg: RolloutConfig | None = None) -> Rollout:
    """Drive the log's SUMO world with ``backend`` (see the module docstring); other agents react to the ego."""
    from vtt_ros.sim.world_sim import WorldSim  # libsumo: one simulation per process

    cfg = cfg or RolloutConfig()
    if log.route is None:
        raise ValueError(f"{log.path} has no route: a rollout needs one")
    expert = ExpertPath(log.ego)
    stack = InProcessStack(backend, bev_cfg, log.lane_map, log.route, ROLLOUT_MPC)
    bicycle = KinematicBicycle(VehicleGeometry(wheelbase_m=bev_cfg.vehicle.wheelbase_m))
    frames = LogFrames(log.lane_map, log.route)
    out = Rollout(frames, "max_duration")
    sim = WorldSim(log.path, log.world, sensor_range_m=cfg.sensor_range_m)
    try:
        t0, ego = sim.reset(track_reference=log.objects[0] if log.objects else None)
        steps = min(len(log.ego), int(math.floor(cfg.max_s * NS_PER_S / SIM_STEP_NS + 1e-9)) + 1)
        if steps == len(log.ego):
            out.end_reason = "log_ended"
        station = None
        relabel_cfg = RelabelConfig()
        for k in range(steps):
            t = t0 + k * SIM_STEP_NS
            ego = EgoState(t, ego.x_m, ego.y_m, ego.yaw_rad, ego.speed_mps, ego.yaw_rate_radps)
            try:
                objects, lights = sim.frames() if k == 0 else sim.step(ego)
            except SimError as err:
                out.end_reason = f"sim_error: {err}"
                break
            objects, lights = replace(objects, stamp_ns=t), replace(lights, stamp_ns=t)
            frames.ego.append(ego)
            frames.objects.append(objects)
            frames.lights.append(lights)
            station, deviation, _ = expert.locate(ego, station, relabel_cfg)
            out.max_deviation_m = max(out.max_deviation_m, deviation)
            if deviation > cfg.max_deviation_m:
                out.end_reason = "lost"
                break
            stack.perceive(objects, lights)
            result = stack.plan(ego)
            if result is not None:
                out.safe_stops += int(result.safe_stop_used)
                out.plan_ms.append(float(result.timings_ms.get("backend_ms", 0.0)))
            cmd = stack.command(t + SIM_STEP_NS // 2)
            out.brakes += int(cmd.mode is not CommandMode.TRACK)
            ego = bicycle.step(ego, cmd.accel_mps2, cmd.steering_rad, SIM_STEP_NS / NS_PER_S)
    finally:
        sim.close()
    return out

