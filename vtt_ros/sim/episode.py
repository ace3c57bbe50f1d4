"""One expert episode: drive the ego along a plan in a running world, then turn the samples into log frames.

ROS-free: the result is core dataclasses (:mod:`vtt_ros.scene`), which :mod:`vtt_ros.logs.writer` records.
The ego's recorded motion is the closest kinematically feasible trajectory to SUMO's
(:func:`vtt_ros.traj.feasible.feasible_trajectory`); inputs at time t (objects, lights) only hold what the
sensors see at t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtt_ros.scene import (
    EgoState,
    LaneMap,
    LightState,
    ObjectsFrame,
    ObjectState,
    Route,
    TrafficLight,
    TrafficLightsFrame,
)
from vtt_ros.sim.labels import label_scenarios
from vtt_ros.sim.net import MapIndex
from vtt_ros.sim.routes import EgoPlan, route_polyline
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.sim.world import StepRecord, SumoWorld
from vtt_ros.traj.feasible import TURN_NO_OUTWARD_M, FeasibilityLimits, KinematicTrajectory, feasible_trajectory
from vtt_ros.units import NS_PER_S

_SUMO_LIGHTS = {"G": LightState.GREEN, "g": LightState.GREEN, "y": LightState.YELLOW, "Y": LightState.YELLOW,
                "u": LightState.YELLOW, "r": LightState.RED, "R": LightState.RED, "s": LightState.RED}


@dataclass
class SensorModel:
    """What the ego perceives: objects and lights within ``range_m``, optional Gaussian noise and drop-out."""

    range_m: float = 60.0
    position_noise_m: float = 0.0
    yaw_noise_rad: float = 0.0
    dropout_prob: float = 0.0
    seed: int = 0


@dataclass
class LogFrames:
    """Everything one log records, as core dataclasses, each list in time order (one entry per 0.1 s)."""

    lane_map: LaneMap
    route: Route
    ego: list[EgoState] = field(default_factory=list)
    objects: list[ObjectsFrame] = field(default_factory=list)
    lights: list[TrafficLightsFrame] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return (self.ego[-1].stamp_ns - self.ego[0].stamp_ns) / NS_PER_S if self.ego else 0.0


@dataclass
class Episode:
    """Raw samples of one ego drive plus how it ended."""

    plan: EgoPlan
    records: list[StepRecord]
    start_time_s: float
    end_reason: str  # 'arrived' | 'max_duration' | 'stalled'


def drive_ego(world: SumoWorld, plan: EgoPlan, max_duration_s: float, state_path: Path | None = None,
              stall_s: float = 60.0, insert_timeout_s: float = 20.0) -> Episode:
    """Save the world state, insert the ego on ``plan`` and sample every step until it arrives or times out.

    Raises SimError when the route cannot be driven or the ego cannot be inserted.
    """
    if state_path is not None:
        world.save_state(state_path)
    start = world.time_s
    world.add_ego(plan.route_edges, plan.depart_lane)
    records: list[StepRecord] = []
    reason, still_s = "arrived", 0.0
    while True:
        record = world.step()
        if record is None:
            if records:
                break
            if world.time_s - start > insert_timeout_s:
                world.remove_ego()
                raise SimError(f"ego could not be inserted within {insert_timeout_s:.0f} s on {plan.route_edges}")
            continue
        records.append(record)
        still_s = still_s + world.spec.step_length_s if record.ego_speed_mps < 0.1 else 0.0
        if len(records) * world.spec.step_length_s >= max_duration_s or still_s >= stall_s:
            reason = "max_duration" if still_s < stall_s else "stalled"
            world.remove_ego()
            world.sumo.simulationStep()
            break
    return Episode(plan, records, start, reason)




def expert_trajectory(records: list[StepRecord], dt_s: float,
                      limits: FeasibilityLimits | None = None) -> KinematicTrajectory:
    """Closest feasible rear-axle trajectory to the recorded SUMO ego poses.

    Around turns the fit may cut the inside but never leaves SUMO's path outward (``no_outward_m``). Without it
    the plain least-squares fit of a junction tighter than the curvature bound moved away from the turn so that
    it could turn later (0.4 m on a sharp 90-degree corner), which a learned planner then copied as a bulge.
    (SUMO's rear axle, placed behind its front bumper along its heading, slides sideways as a junction begins:
    its path has a small kink away from the turn, up to ~0.2 rad; the constraint sees through it.)
    """
    xy = np.array([(r.ego_x_m, r.ego_y_m) for r in records], dtype=float)
    speed = np.array([r.ego_speed_mps for r in records], dtype=float)
    yaw = np.array([r.ego_yaw_rad for r in records], dtype=float)
    if len(records) < 2:
        raise SimError("episode too short to record (fewer than 2 samples)")
    return feasible_trajectory(xy, dt_s, ref_speed_mps=speed, limits=limits, ref_yaw_rad=yaw, pin_start=True,
                               no_outward_m=TURN_NO_OUTWARD_M)


@dataclass
class LightLink:
    """The signal that governs one stop line: its tls, a default link and the link per next edge."""

    stop_line_id: int
    tls_id: str
    default_link: int
    link_by_next_edge: dict[str, int]
    center_xy: np.ndarray
    edge_id: str = ""


def light_links(net: object, lane_map: LaneMap, index: MapIndex) -> list[LightLink]:
    """For every signalised stop line, the SUMO tls link indices of its lane's connections."""
    links = []
    by_id = {s.stop_line_id: s for s in lane_map.stop_lines}
    for lane_name, stop_id in sorted(index.stop_line_by_lane.items()):
        connections = [c for c in net.getLane(lane_name).getOutgoing() if c.getTLSID()]
        if not connections:
            continue
        straight = [c for c in connections if c.getDirection() == "s"]
        default = (straight or connections)[0]
        links.append(LightLink(stop_id, default.getTLSID(), int(default.getTLLinkIndex()),
                               {c.getTo().getID(): int(c.getTLLinkIndex()) for c in connections},
                               by_id[stop_id].center, net.getLane(lane_name).getEdge().getID()))
    return links


def _light_state(states: dict[str, str], tls_id: str, link: int) -> LightState:
    text = states.get(tls_id, "")
    return _SUMO_LIGHTS.get(text[link], LightState.UNKNOWN) if 0 <= link < len(text) else LightState.UNKNOWN


def build_frames(episode: Episode, trajectory: KinematicTrajectory, lane_map: LaneMap, links: list[LightLink],
                 net: object, sensor: SensorModel) -> LogFrames:
    """Turn samples + the expert trajectory into the frames a log records (ego, objects, lights, route)."""
    rng = np.random.default_rng(sensor.seed)
    stamps = [int(round(r.time_s * NS_PER_S)) for r in episode.records]
    ego = [EgoState(stamp, float(trajectory.x_m[i]), float(trajectory.y_m[i]), float(trajectory.yaw_rad[i]),
                    float(trajectory.speed_mps[i]), float(trajectory.yaw_rate_radps[i]))
           for i, stamp in enumerate(stamps)]
    route = Route(stamps[0], route_polyline(net, episode.plan.route_edges))
    frames = LogFrames(lane_map=lane_map, route=route, ego=ego)
    next_edge = {e: n for e, n in zip(episode.plan.route_edges[:-1], episode.plan.route_edges[1:], strict=True)}
    for i, record in enumerate(episode.records):
        center = np.array([trajectory.x_m[i], trajectory.y_m[i]])
        frames.objects.append(_objects_frame(stamps[i], record, center, sensor, rng))
        frames.lights.append(_lights_frame(stamps[i], record, center, links, next_edge, sensor.range_m))
    return frames


def _objects_frame(stamp_ns: int, record: StepRecord, center: np.ndarray, sensor: SensorModel,
                   rng: np.random.Generator) -> ObjectsFrame:
    others = record.others
    if len(others) == 0:
        return ObjectsFrame(stamp_ns)
    near = np.hypot(others[:, 0] - center[0], others[:, 1] - center[1]) <= sensor.range_m
    kept = near & (rng.random(len(others)) >= sensor.dropout_prob)
    objects = []
    for row, name in zip(others[kept], np.asarray(record.other_classes, dtype=object)[kept], strict=True):
        noise = rng.normal(0.0, 1.0, 3) * [sensor.position_noise_m, sensor.position_noise_m, sensor.yaw_noise_rad]
        objects.append(ObjectState(
            track_id=int(row[6]), object_class=str(name), x_m=float(row[0] + noise[0]), y_m=float(row[1] + noise[1]),
            yaw_rad=float(math.remainder(row[2] + noise[2], 2 * math.pi)), length_m=float(row[3]),
            width_m=float(row[4]), height_m=3.0 if name in ("truck", "bus") else 1.5, speed_mps=float(row[5])))
    return ObjectsFrame(stamp_ns, objects)


def _lights_frame(stamp_ns: int, record: StepRecord, center: np.ndarray, links: list[LightLink],
                  next_edge: dict[str, str], range_m: float, route_links: bool = False) -> TrafficLightsFrame:
    """The lights within ``range_m`` of ``center``: each stop line's state is its lane's link for the ego's
    movement, else the straight (default) one.

    ``route_links=False`` (what the recorded logs hold): the movement is known only while SUMO puts the ego on
    the stop line's own edge. Once the ego's front bumper is in the junction (an internal lane) the line falls
    back to its straight link, so a right turn on a green arrow shows red as the rear axle crosses (seen on an
    unseen map: a red-light infraction for every planner). ``True`` (world-sim): the movement is the route's
    next edge after the stop line's edge, wherever the ego is. Logs keep the old rule so that the shipped
    checkpoint's data is rebuilt byte for byte; after the line is crossed their state is not used to plan."""
    ego_edge = record.ego_lane.rpartition("_")[0]
    lights = []
    if not links:
        return TrafficLightsFrame(stamp_ns, lights)
    centers = np.array([link.center_xy for link in links])
    near = np.hypot(centers[:, 0] - center[0], centers[:, 1] - center[1]) <= range_m
    for link in (link for link, close in zip(links, near, strict=True) if close):
        index = link.default_link
        on_edge = route_links or link.edge_id == ego_edge
        if on_edge and next_edge.get(link.edge_id) in link.link_by_next_edge:
            index = link.link_by_next_edge[next_edge[link.edge_id]]
        lights.append(TrafficLight(link.stop_line_id, _light_state(record.tls_states, link.tls_id, index),
                                   float(link.center_xy[0]), float(link.center_xy[1])))
    return TrafficLightsFrame(stamp_ns, lights)


def episode_labels(episode: Episode, net: object, dt_s: float) -> list[str]:
    """Scenario types observed in the episode."""
    lanes = [r.ego_lane for r in episode.records]
    speed = np.array([r.ego_speed_mps for r in episode.records])
    gap = np.array([r.ego_leader_gap_m for r in episode.records])
    return label_scenarios(net, lanes, speed, gap, dt_s)
