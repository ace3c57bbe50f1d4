"""World-sim core (vtt_ros.sim.world_sim): re-creating a log's SUMO world, replaying it, reactive traffic."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from vtt_ros.geometry import box_corners, boxes_overlap
from vtt_ros.logs.reader import read_log
from vtt_ros.sim.world_sim import WorldSim

LOG_DIR = Path(__file__).resolve().parents[1] / "bags" / "lane_change"
SAMPLE_SENSOR_RANGE_M = 50.0  # vtt_ros.logs.samples records the sample bags with a 50 m sensor


@pytest.fixture(scope="module")
def log():
    return read_log(LOG_DIR)


def _track_deviations_m(log_frame, sim_frame) -> dict[int, float]:
    sim_by_id = {o.track_id: o for o in sim_frame.objects}
    return {o.track_id: math.hypot(sim_by_id[o.track_id].x_m - o.x_m, sim_by_id[o.track_id].y_m - o.y_m)
            for o in log_frame.objects if o.track_id in sim_by_id}


def test_reset_returns_the_logs_first_frame(log):
    with WorldSim(log.path, log.world, sensor_range_m=SAMPLE_SENSOR_RANGE_M) as sim:
        stamp_ns, ego = sim.reset(track_reference=log.objects[0])
        objects, lights = sim.frames()
    first = log.ego[0]
    assert stamp_ns == first.stamp_ns == log.objects[0].stamp_ns  # same time base as the log
    assert math.hypot(ego.x_m - first.x_m, ego.y_m - first.y_m) < 0.05
    assert abs(math.remainder(ego.yaw_rad - first.yaw_rad, 2 * math.pi)) < 0.01
    assert abs(ego.speed_mps - first.speed_mps) < 0.1
    assert len(objects.objects) == len(log.objects[0].objects)
    deviations = _track_deviations_m(log.objects[0], objects)
    assert len(deviations) == len(log.objects[0].objects)  # every logged agent found again, by its track id
    # a stopped 12 m bus comes back from the saved state with a slightly different heading (0.26 m box centre)
    assert max(deviations.values()) < 0.5
    assert sorted(deviations.values())[len(deviations) // 2] < 0.01
    assert [(li.stop_line_id, li.state) for li in lights.lights] == \
        [(li.stop_line_id, li.state) for li in log.lights[0].lights]
    assert {o.object_class for o in objects.objects} <= {"car", "truck", "bus", "bicycle", "pedestrian"}


def test_replaying_the_logged_ego_reproduces_the_log(log):
    steps = 30  # 3 s
    with WorldSim(log.path, log.world, sensor_range_m=SAMPLE_SENSOR_RANGE_M) as sim:
        sim.reset(track_reference=log.objects[0])
        worst_m = 0.0
        for i in range(1, steps + 1):
            objects, lights = sim.step(log.ego[i])
            assert objects.stamp_ns == lights.stamp_ns == log.objects[i].stamp_ns == sim.stamp_ns
            x_m, y_m, _ = sim.sumo_ego_pose()
            assert math.hypot(x_m - log.ego[i].x_m, y_m - log.ego[i].y_m) < 0.01  # moveToXY puts it exactly
            assert len(objects.objects) == len(log.objects[i].objects)
            worst_m = max(worst_m, *_track_deviations_m(log.objects[i], objects).values())
            assert [(li.stop_line_id, li.state) for li in lights.lights] == \
                [(li.stop_line_id, li.state) for li in log.lights[i].lights]
    assert worst_m < 0.5  # measured 0.26 m (the bus above); every other agent within 0.03 m


def test_stopped_ego_makes_the_follower_react(log):
    """Park the ego 32 m ahead of a car driving at 9.9 m/s in its lane: the car must brake and not drive
    through it (in the log, without the parked ego, it passes that spot at ~10 m/s within 3.5 s)."""
    follower_id = 91  # southbound on B1B0 lane 0, ahead of the expert in the log
    with WorldSim(log.path, log.world, sensor_range_m=SAMPLE_SENSOR_RANGE_M) as sim:
        _, ego = sim.reset(track_reference=log.objects[0])
        parked = replace(ego, y_m=50.0, speed_mps=0.0)  # same lane (x = 105.2 m), heading south
        length_m, width_m = sim.sumo_world.geometry.length_m, sim.sumo_world.geometry.width_m
        center_y_m = parked.y_m - sim.sumo_world.geometry.center_offset_m  # heading south: centre is below
        ego_box = box_corners(parked.x_m, center_y_m, parked.yaw_rad, length_m, width_m)
        speeds_mps = []
        for _ in range(60):
            objects, _ = sim.step(parked)
            car = next(o for o in objects.objects if o.track_id == follower_id)
            speeds_mps.append(car.speed_mps)
            car_box = box_corners(car.x_m, car.y_m, car.yaw_rad, car.length_m, car.width_m)
            assert not boxes_overlap(ego_box[None], car_box[None])[0]
            if abs(car.x_m - parked.x_m) < 1.0:  # still in the ego's lane: stays behind its rear bumper
                assert car.y_m - car.length_m / 2 > parked.y_m + sim.sumo_world.geometry.rear_overhang_m
    logged = {i: o for i in range(1, 41) for o in log.objects[i].objects if o.track_id == follower_id}
    assert min(o.speed_mps for o in logged.values()) > 9.0  # without the parked ego it does not slow (4 s)
    assert logged[35].y_m < parked.y_m  # ... and drives through the spot where the ego is parked
    assert min(speeds_mps[:40]) < 3.0  # measured 1.8 m/s at 4 s, then it changes lane around the parked ego


def test_close_then_a_new_world_sim_restarts(log):
    sim = WorldSim(log.path, log.world)
    first = sim.reset()
    sim.step(log.ego[1])
    sim.close()
    sim.close()  # twice is fine
    again = WorldSim(log.path, log.world)
    try:
        assert again.reset() == first
        objects, _ = again.step(log.ego[1])
        assert objects.stamp_ns == log.ego[1].stamp_ns
    finally:
        again.close()


SPIN_BEHIND_A_JUNCTION = """
import math, sys
from dataclasses import replace
from vtt_ros.logs.reader import read_log
from vtt_ros.sim.world_sim import WorldSim

log = read_log(sys.argv[1])
with WorldSim(log.path, log.world) as sim:
    _, ego = sim.reset()
    back = 2.0  # the front bumper 2 m into the first edge: the ego's back on the junction's lane before it
    lane_starts = 0
    for i in range(1, 101):  # the ego spins at a standstill there (turning 0.1 rad a step): an off-road pose
        sim.step(replace(ego, x_m=ego.x_m - back * math.cos(ego.yaw_rad), y_m=ego.y_m - back * math.sin(ego.yaw_rad),
                         yaw_rad=ego.yaw_rad - 0.1 * i, speed_mps=1.0))
        lane_starts += sim._straddles_lane_start()
print("steps", i, "at a lane start", lane_starts)
"""


def test_an_ego_spinning_off_the_road_behind_a_junction_does_not_crash_sumo():
    """Issue 18: moveToXY taking the ego off the network while its back is still on the lane before (here the
    junction behind its first edge) made libsumo 1.28 segfault in simulationStep (at step 72 of these poses,
    before the guard in WorldSim.step). Run in a child process: a regression is a crash, not a dead pytest."""
    result = subprocess.run([sys.executable, "-c", SPIN_BEHIND_A_JUNCTION, str(LOG_DIR)], capture_output=True,
                            text=True, timeout=120, env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    assert result.returncode == 0, result.stderr[-2000:]
    words = result.stdout.split()  # steps N at a lane start M
    steps, at_lane_start = int(words[1]), int(words[-1])
    assert steps == 100 and at_lane_start > 0  # the guarded position was reached, and survived
