"""World-sim core for closed-loop evaluation: the ego is inserted into the SUMO world of a log and moved every
step from the controller output; the other agents react to it (SUMO's IDM car-following, lane changes).

ROS-free. One :class:`WorldSim` (libsumo) per process at a time; ``close()`` then a new one is fine.

How a log's world is re-created (exactly as :func:`vtt_ros.sim.episode.drive_ego` recorded it): SUMO starts
from the log's saved state (``world.json`` ``state_file``, saved just before the expert was inserted), the ego is
inserted on the log's route (``ego_plan``) and SUMO runs until it appears. That first step is the log's first
frame: same SUMO time, so stamps are the log's time base (``stamp_ns = round(sumo_time_s * 1e9)``) and the log's
LaneMap / Route / stop-line ids stay valid. From then on the ego is *not* driven by SUMO: every
:meth:`WorldSim.step` places it with ``vehicle.moveToXY`` at the pose the controller reached.

Conventions, the same as the recorder (the conversion functions are reused, not rewritten):

- Ego poses are :class:`~vtt_ros.scene.EgoState` of ``base_link`` (rear axle) in ``map``; SUMO's vehicle
  position is the front bumper, ``length_m - rear_overhang_m`` ahead of the rear axle.
- Objects are box centres in ``map`` with the recorder's class names (``car``, ``truck``, ``bus``, ``bicycle``,
  ``pedestrian``), sampled through :class:`~vtt_ros.sim.world.SumoWorld` and filtered to ``sensor_range_m``
  around the ego's rear axle by the recorder's own frame builder (noise-free).
- Traffic lights are the recorder's stop-line ids (:func:`~vtt_ros.sim.episode.light_links` on the same
  LaneMap conversion), each line's link the one of the log's route movement through it (``route_links``: not
  only while SUMO has the ego on that line's edge, as in the recorded logs, so a turn on a green arrow does not
  show red once the front bumper is in the junction).

Placement (``moveToXY`` ``keepRoute=2``): the ego is put at the exact given position and heading, mapped onto
the closest lane of the *whole* network (its route is replaced by that edge when it leaves the route), so other
vehicles see it as their leader / neighbour wherever it drives. Off the road it is still placed exactly but
is on no lane, so SUMO's drivers no longer see it (a known limit of SUMO remote control). Teleporting is
disabled by the log's spec (``time_to_teleport_s = -1``) and collisions only warn, so SUMO never removes the
externally-moved ego; its speed is set with ``vehicle.setSpeed`` as well so that followers' IDM sees it.
Within its length of a lane's start (its back still on the lane before) the ego is kept on the network for
that step (keepRoute 0; on the road the same exact pose): libsumo 1.28 segfaults when moveToXY takes a
vehicle there off the network (see ``WorldSim._straddles_lane_start``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vtt_ros.scene import EgoState, ObjectsFrame, TrafficLightsFrame
from vtt_ros.sim.episode import NS_PER_S, SensorModel, _lights_frame, _objects_frame, light_links
from vtt_ros.sim.net import lane_map_from_net, read_net
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.sim.world import EGO_ID, StepRecord, SumoWorld, WorldSpec, yaw_from_sumo_angle

KEEP_ROUTE_ANYWHERE = 2  # moveToXY keepRoute: exact pose, any edge of the network, may leave the road
KEEP_ON_NETWORK = 0  # moveToXY keepRoute: any edge of the network, mapped onto its closest lane
DEFAULT_SENSOR_RANGE_M = SensorModel().range_m  # the recorder's default (logs are recorded with 60 m)


def sumo_angle_from_yaw(yaw_rad: float) -> float:
    """Yaw (radians counter-clockwise from east) -> SUMO heading (degrees clockwise from north)."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


class WorldSim:
    """The SUMO world of one log with an externally-moved ego.

    ``log_dir`` is the log directory (``world.json``, ``state.xml.gz``); ``world`` its world.json as a dict
    (``LogData.world``). ``sensor_range_m`` bounds the returned objects and lights around the ego's rear axle.
    ``insert_timeout_s`` bounds how long :meth:`reset` waits for SUMO to insert the ego.
    """

    def __init__(self, log_dir: Path, world: dict, sensor_range_m: float = DEFAULT_SENSOR_RANGE_M,
                 insert_timeout_s: float = 30.0) -> None:
        self.log_dir = Path(log_dir)
        if not world:
            raise SimError(f"log {self.log_dir} has no world.json: its SUMO world cannot be re-created")
        self.world = world
        self.sensor_range_m = float(sensor_range_m)
        self.insert_timeout_s = float(insert_timeout_s)
        self.spec = WorldSpec.from_dict(world["world"])
        self.map_dir = (self.log_dir / world["map_dir"]).resolve()
        self.state_path = self.log_dir / world["state_file"]
        plan = world["ego_plan"]
        self.route_edges: list[str] = list(plan["route_edges"])
        self.depart_lane: str = str(plan.get("depart_lane", "best"))
        self._next_edge = dict(zip(self.route_edges[:-1], self.route_edges[1:], strict=True))
        self._sensor = SensorModel(range_m=self.sensor_range_m)  # noise-free: a simulator, not a sensor model
        net = read_net(self.map_dir / self.spec.net_file if not Path(self.spec.net_file).is_absolute()
                       else Path(self.spec.net_file))
        lane_map, index = lane_map_from_net(net, log_warnings=False)  # reported when the log was recorded
        self._links = light_links(net, lane_map, index)
        self._world: SumoWorld | None = None
        self._stamp_ns = 0
        self._track_map: dict[int, int] = {}  # SumoWorld track id -> published track id (log-aligned)
        self._track_offset = 0  # added to unaligned SumoWorld track ids
        self.last_record: StepRecord | None = None  # the latest raw SUMO sample (ego lane, all nearby agents)

    @property
    def step_length_s(self) -> float:
        return float(self.spec.step_length_s)

    @property
    def stamp_ns(self) -> int:
        """Simulation time of the latest frame, ns (the log's time base)."""
        return self._stamp_ns

    @property
    def sumo_world(self) -> SumoWorld:
        if self._world is None:
            raise SimError("world-sim is not running: call reset() first")
        return self._world

    def reset(self, track_reference: ObjectsFrame | None = None,
              match_distance_m: float = 1.0) -> tuple[int, EgoState]:
        """(Re)start the log's world at its first frame.

        Returns ``(stamp_ns, ego)``: the first frame's time (equal to the log's first stamp) and the ego's
        initial state there (SUMO's inserted expert, rear axle; the log's first pose to within centimetres).

        Track ids: the recorder numbered tracks over its whole world run, which a restart cannot reproduce.
        Pass the log's first objects frame as ``track_reference`` to give every agent found there (same class,
        box centre within ``match_distance_m``) the log's track id; all other agents get ids above the log's.
        Without it, ids are SUMO's order of first sight (1, 2, ...).
        """
        self.close()
        self._track_map = {}
        self._track_offset = 0
        if not self.state_path.is_file():
            raise SimError(f"saved world state not found: {self.state_path}")
        context_m = max(100.0, self.sensor_range_m + 20.0)  # SUMO-side sampling radius around the front bumper
        world = SumoWorld(self.spec, base_dir=self.map_dir, load_state=self.state_path, context_range_m=context_m)
        world.start()
        self._world = world
        try:
            # the saved state holds the routes of the world's earlier experts (ego_route_1 ...): SumoWorld numbers
            # its routes from its insert count, so continue after them (the id the recorder used)
            routes = set(world.sumo.route.getIDList())
            while f"ego_route_{world._ego_count + 1}" in routes:
                world._ego_count += 1
            world.add_ego(self.route_edges, self.depart_lane)
            start_s = world.time_s
            while (record := world.step()) is None:
                if world.time_s - start_s > self.insert_timeout_s:
                    raise SimError(f"ego not inserted within {self.insert_timeout_s:.0f} s on {self.route_edges}")
        except Exception:
            self.close()
            raise
        world.sumo.vehicle.setLaneChangeMode(EGO_ID, 0)  # from now on only moveToXY moves it
        world.sumo.vehicle.setSpeedMode(EGO_ID, 0)
        self.last_record = record
        self._stamp_ns = int(round(record.time_s * NS_PER_S))
        if track_reference is not None:
            self._align_tracks(track_reference, match_distance_m)
        return self._stamp_ns, EgoState(self._stamp_ns, record.ego_x_m, record.ego_y_m, record.ego_yaw_rad,
                                        record.ego_speed_mps, 0.0)

    def frames(self) -> tuple[ObjectsFrame, TrafficLightsFrame]:
        """Objects and lights of the latest frame around SUMO's current ego (also valid right after reset)."""
        record = self._record()
        center = np.array([record.ego_x_m, record.ego_y_m])
        return self._frames(record, center)

    def step(self, ego: EgoState) -> tuple[ObjectsFrame, TrafficLightsFrame]:
        """Place the ego at ``ego`` (its pose at the *new* time, rear axle in ``map``), advance SUMO one step.

        Returns the other agents within ``sensor_range_m`` and the traffic lights, stamped with the new
        simulation time (``stamp_ns + step``). ``ego.stamp_ns`` is not used. Raises SimError if the ego
        is not finite or SUMO lost the ego (it must not: no teleports, collisions only warn).
        """
        world = self.sumo_world
        if not ego.is_finite():
            raise SimError(f"ego state is not finite: {ego}")
        front_m = world.geometry.length_m - world.geometry.rear_overhang_m
        front_x = ego.x_m + front_m * math.cos(ego.yaw_rad)
        front_y = ego.y_m + front_m * math.sin(ego.yaw_rad)
        vehicle = world.sumo.vehicle
        vehicle.moveToXY(EGO_ID, "", -1, front_x, front_y, sumo_angle_from_yaw(ego.yaw_rad),
                         keepRoute=KEEP_ON_NETWORK if self._straddles_lane_start() else KEEP_ROUTE_ANYWHERE)
        vehicle.setSpeed(EGO_ID, max(0.0, float(ego.speed_mps)))
        record = world.step()
        if record is None:
            raise SimError(f"SUMO removed the externally-moved ego at t={world.time_s:.1f} s")
        self.last_record = record
        self._stamp_ns = int(round(record.time_s * NS_PER_S))
        return self._frames(record, np.array([ego.x_m, ego.y_m]))

    def _straddles_lane_start(self) -> bool:
        """Is the ego within its length of the start of its lane (its back on the lane before, e.g. a junction's)?

        libsumo 1.28 segfaults in ``simulationStep`` when ``moveToXY`` takes a vehicle in that position off the
        network (keepRoute 2, a pose on no lane): seen with a planner without its safety gate that spun the ego
        at a standstill just behind a junction (issue 18; ``test_sim_world_sim.py`` replays such crafted
        poses). From there the ego is kept on the network (keepRoute 0: mapped onto the closest lane) for that
        step; once it is clear of the lane start it may leave the road again."""
        vehicle = self.sumo_world.sumo.vehicle
        return bool(vehicle.getLaneID(EGO_ID)) and \
            vehicle.getLanePosition(EGO_ID) < self.sumo_world.geometry.length_m

    def close(self) -> None:
        """Stop SUMO (safe to call twice); a new WorldSim / reset() may start again in this process."""
        if self._world is not None:
            self._world.close()
            self._world = None

    def __enter__(self) -> WorldSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def sumo_ego_pose(self) -> tuple[float, float, float]:
        """SUMO's ego pose now (rear axle x_m, y_m, yaw_rad), e.g. to check where moveToXY put it."""
        world = self.sumo_world
        vehicle = world.sumo.vehicle
        fx, fy = vehicle.getPosition(EGO_ID)
        yaw = yaw_from_sumo_angle(vehicle.getAngle(EGO_ID))
        back = world.geometry.length_m - world.geometry.rear_overhang_m
        return fx - back * math.cos(yaw), fy - back * math.sin(yaw), yaw

    def _record(self) -> StepRecord:
        if self.last_record is None:
            raise SimError("world-sim is not running: call reset() first")
        return self.last_record

    def _align_tracks(self, reference: ObjectsFrame, match_distance_m: float) -> None:
        record = self._record()
        self._track_offset = max((o.track_id for o in reference.objects), default=0)
        taken: set[int] = set()
        for row, name in zip(record.others, record.other_classes, strict=True):
            candidates = [o for o in reference.objects if o.object_class == name and o.track_id not in taken]
            if not candidates:
                continue
            best = min(candidates, key=lambda o: math.hypot(o.x_m - row[0], o.y_m - row[1]))
            if math.hypot(best.x_m - row[0], best.y_m - row[1]) <= match_distance_m:
                self._track_map[int(row[6])] = best.track_id
                taken.add(best.track_id)

    def _frames(self, record: StepRecord, center: np.ndarray) -> tuple[ObjectsFrame, TrafficLightsFrame]:
        objects = _objects_frame(self._stamp_ns, record, center, self._sensor, np.random.default_rng(0))
        for obj in objects.objects:
            obj.track_id = self._track_map.get(obj.track_id, obj.track_id + self._track_offset)
        lights = _lights_frame(self._stamp_ns, record, center, self._links, self._next_edge, self.sensor_range_m,
                               route_links=True)
        return objects, lights
