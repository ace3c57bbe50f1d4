"""Closed-loop measures, driving score and the lane-follow baseline on hand-made episodes with known answers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vtt_ros import examples as ex
from vtt_ros.metrics.closed_loop import (
    ClosedLoopEpisode,
    EpisodeMetrics,
    collision_class,
    evaluate_episode,
)
from vtt_ros.metrics.score import ScoreConfig, score
from vtt_ros.planning.lane_follow import LaneFollowPlanner, follow_plan
from vtt_ros.scene import EgoState, Lane, LaneMap, LightState, ObjectsFrame, ObjectState, Route, VehicleGeometry

DT_S = 0.1
NS = 1_000_000_000
ROAD = LaneMap(lanes=[Lane(1, [[-50.0, 0.0], [300.0, 0.0]], width_m=3.5, speed_limit_mps=10.0)])
ROUTE = Route(0, [[0.0, 0.0], [100.0, 0.0]])


def egos(x, y=None, yaw=None, speed=None) -> list[EgoState]:
    """Ego states every DT_S from arrays (y, yaw default 0; speed defaults to the finite-difference speed)."""
    x = np.asarray(x, dtype=float)
    y = np.zeros_like(x) if y is None else np.asarray(y, dtype=float)
    yaw = np.zeros_like(x) if yaw is None else np.asarray(yaw, dtype=float)
    speed = np.hypot(np.gradient(x, DT_S), np.gradient(y, DT_S)) if speed is None else np.asarray(speed, float)
    return [EgoState(int(round(k * DT_S * NS)), float(x[k]), float(y[k]), float(yaw[k]), float(speed[k]))
            for k in range(len(x))]


def times(duration_s: float) -> np.ndarray:
    return DT_S * np.arange(int(round(duration_s / DT_S)) + 1)


def episode(ego, route=ROUTE, lane_map=ROAD, objects=(), lights=(), types=("cruise",), name="ep"):
    return ClosedLoopEpisode(name, list(ego), route, lane_map, list(objects), list(lights), tuple(types))


# --- route completion ---------------------------------------------------------------------------------------------

def test_route_completion_on_a_straight_route():
    half = evaluate_episode(episode(egos(5.0 * times(10.0))))  # 0 -> 50 m of 100 m
    assert half.status == "log_ended"
    assert half.route_completion == pytest.approx(0.5)
    assert half.distance_m == pytest.approx(50.0)
    full = evaluate_episode(episode(egos(5.0 * times(25.0))))  # drives past the end
    assert full.status == "completed" and full.route_completion == 1.0
    assert full.end_time_s == pytest.approx((100.0 - 3.0) / 5.0)  # within route_end_tolerance_m = 3 m


def test_route_completion_counts_from_the_start_and_is_monotone():
    late_start = evaluate_episode(episode(egos(20.0 + 5.0 * times(8.0))))  # 20 -> 60 m: 40 of the 80 m left
    assert late_start.route_length_m == pytest.approx(80.0)
    assert late_start.route_completion == pytest.approx(0.5)
    t = times(14.0)
    x = np.where(t <= 10.0, 5.0 * t, 50.0 - 5.0 * (t - 10.0))  # to 50 m, then back to 30 m
    back = evaluate_episode(episode(egos(x)))
    assert back.progress_m == pytest.approx(50.0)


def test_a_car_two_lanes_beside_the_route_that_changes_over_late_keeps_its_progress():
    # the route names one lane of a 3-lane road; the ego starts two 3.2 m lanes to its left and changes over
    # between 30 and 40 m (beyond the 15 m search window): progress must count all along, not stay at 0
    t = times(20.0)
    x = 5.0 * t
    y = np.interp(x, [0.0, 30.0, 40.0, 100.0], [6.4, 6.4, 0.0, 0.0])
    wide = LaneMap(lanes=[Lane(k, [[-50.0, 3.2 * k], [300.0, 3.2 * k]], width_m=3.2) for k in range(3)])
    late = evaluate_episode(episode(egos(x, y), lane_map=wide))
    assert late.status == "completed" and late.route_completion == 1.0
    beside = evaluate_episode(episode(egos(x, np.full_like(x, 6.4)), lane_map=wide))  # never changes over
    assert beside.route_completion == 1.0


def test_progress_does_not_count_off_the_routes_road_but_resumes_where_the_car_is():
    t = times(20.0)
    x = 5.0 * t
    y = np.where((x > 20.0) & (x < 60.0), 12.0, 0.0)  # on a parallel road 12 m to the side (beyond
    two_roads = LaneMap(lanes=[ROAD.lanes[0], Lane(2, [[-50.0, 12.0], [300.0, 12.0]], width_m=3.5)])  # route_lateral_m)
    away = evaluate_episode(episode(egos(x, y), lane_map=two_roads))
    assert away.route_completion == 1.0  # back on the route at 60 m: progress follows the car again
    t_half = times(8.0)  # 0 -> 40 m, the last 20 m of it 12 m to the side
    x_half = 5.0 * t_half
    stray = evaluate_episode(episode(egos(x_half, np.where(x_half > 20.0, 12.0, 0.0)), lane_map=two_roads))
    assert stray.progress_m == pytest.approx(20.0, abs=0.6)


def test_progress_at_the_experts_time_is_reported_beside_route_completion():
    slow = episode(egos(2.5 * times(20.0)))  # 0 -> 50 m in 20 s; the expert took 10 s for the 100 m
    metrics = evaluate_episode(dataclasses.replace(slow, expert_duration_s=10.0))
    assert metrics.progress_at_expert_time == pytest.approx(0.25)  # 25 m at t = 10 s
    assert metrics.route_completion == pytest.approx(0.5)  # the timeout allowed 20 s
    fast = evaluate_episode(dataclasses.replace(episode(egos(20.0 * times(6.0))), expert_duration_s=10.0))
    assert fast.status == "completed" and fast.progress_at_expert_time == 1.0
    assert evaluate_episode(slow).progress_at_expert_time is None
    table = score([metrics, fast])["overall"]
    assert table["progress_pct"] == pytest.approx(62.5) and table["route_completion_pct"] == pytest.approx(75.0)


# --- collisions ---------------------------------------------------------------------------------------------------

def test_collision_classes():
    assert [collision_class(c) for c in ("pedestrian", "Car", "truck", "bus", "bicycle", "motorcycle", "cone")] == [
        "pedestrian", "vehicle", "vehicle", "vehicle", "vehicle", "vehicle", "static"]


def test_crossing_pedestrian_is_one_pedestrian_collision():
    t = times(10.0)
    ego = egos(5.0 * t)  # box from x - 1 to x + 3.8 (default geometry), |y| <= 0.95
    # the pedestrian crosses x = 30 walking +y at 1.5 m/s; at t = 5.5 s it is at y = 0, the ego front at x = 31.3
    frames = [ObjectsFrame(e.stamp_ns, [ObjectState(7, "pedestrian", 30.0, 1.5 * (k * DT_S - 5.5), math.pi / 2,
                                                    0.6, 0.6, 1.8, 1.5)]) for k, e in enumerate(ego)]
    m = evaluate_episode(episode(ego, objects=frames))
    assert m.collisions == {"pedestrian": 1, "vehicle": 0, "static": 0}
    assert len(m.collision_events) == 1 and m.collision_events[0].track_id == 7
    assert 5.0 <= m.collision_events[0].time_s <= 5.6


def test_separate_contacts_with_the_same_car_count_twice_and_a_far_car_never():
    ego = egos(5.0 * times(10.0))
    touching = {10, 11, 12, 50, 51}  # frames in which car 3 sits on the ego (2 contacts 4 s apart)
    frames = []
    for k, e in enumerate(ego):
        objs = [ObjectState(4, "car", e.x_m + 1.4, 10.0, 0.0, 4.5, 1.9)]  # alongside, 10 m left
        if k in touching:
            objs.append(ObjectState(3, "car", e.x_m + 5.0, 0.0, 0.0, 4.5, 1.9))
        frames.append(ObjectsFrame(e.stamp_ns, objs))
    m = evaluate_episode(episode(ego, objects=frames))
    assert m.collisions["vehicle"] == 2
    assert [ev.time_s for ev in m.collision_events] == pytest.approx([1.0, 5.0])


def test_the_ego_itself_among_the_objects_is_ignored():
    ego = egos(5.0 * times(3.0))
    frames = [ObjectsFrame(e.stamp_ns, [ObjectState(99, "car", e.x_m + 1.4, 0.0, 0.0, 4.8, 1.9)]) for e in ego]
    ep = dataclasses.replace(episode(ego, objects=frames), ego_track_id=99)
    assert evaluate_episode(ep).collisions["vehicle"] == 0


# --- off-road, blocked --------------------------------------------------------------------------------------------

def test_off_road_for_longer_than_the_tolerance_ends_the_route():
    t = times(10.0)
    y = np.where(t < 5.0 - 1e-9, 0.0, 4.0)  # jumps 4 m left of the 3.5 m lane at t = 5 s
    m = evaluate_episode(episode(egos(5.0 * t, y, speed=np.full_like(t, 5.0))))
    assert m.status == "off_road"
    assert m.end_time_s == pytest.approx(5.6)  # off-road from 5.0 s, ends after more than 0.5 s
    assert m.offroad_time_s == pytest.approx(0.7)
    assert m.route_completion == pytest.approx(28.0 / 100.0)  # progress stops counting at the end


def test_brief_off_road_excursion_is_counted_but_does_not_end_the_route():
    t = times(10.0)
    y = np.where((t > 4.95) & (t < 5.35), 4.0, 0.0)  # 4 samples = 0.3 s
    m = evaluate_episode(episode(egos(5.0 * t, y, speed=np.full_like(t, 5.0))))
    assert m.status == "log_ended" and m.offroad_time_s == pytest.approx(0.4)


def test_blocked_for_more_than_20_s_ends_the_route_and_progress_stops_counting():
    t = times(45.0)
    x = np.piecewise(t, [t <= 5.0, (t > 5.0) & (t <= 35.0), t > 35.0], [lambda s: 5.0 * s, 25.0,
                                                                         lambda s: 25.0 + 5.0 * (s - 35.0)])
    speed = np.where((t > 5.0) & (t <= 35.0), 0.0, 5.0)
    m = evaluate_episode(episode(egos(x, speed=speed)))
    assert m.status == "blocked"
    assert m.end_time_s == pytest.approx(25.2)  # stopped from 5.1 s: the first sample more than 20 s later
    assert m.route_completion == pytest.approx(0.25)


def test_waiting_behind_a_stopped_lead_car_is_not_blocked():
    t = times(45.0)
    x = np.minimum(5.0 * t, 25.0)
    ego = egos(x, speed=np.where(5.0 * t < 25.0, 5.0, 0.0))
    lead = ObjectState(5, "car", 25.0 + 3.8 + 3.0 + 2.25, 0.0, 0.0, 4.5, 1.9)  # its rear 3 m ahead of the front
    m = evaluate_episode(episode(ego, objects=[ObjectsFrame(e.stamp_ns, [lead]) for e in ego]))
    assert m.status == "log_ended" and m.collisions["vehicle"] == 0
    assert m.blocked_max_s == 0.0


# --- red lights -----------------------------------------------------------------------------------------------------

def _northbound(y):
    y = np.asarray(y, dtype=float)
    return egos(np.full_like(y, ex.LANE_W_M / 2), y, np.full_like(y, math.pi / 2))


def _lights(ego, state):
    return [ex.lights(e.stamp_ns, state) for e in ego]


def test_red_light_run_vs_green_vs_stopping_at_the_line():
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    through = _northbound(-40.0 + 8.0 * times(6.0))  # crosses stop line 201 (y = -7) at t = 4.125 s
    red = evaluate_episode(episode(through, route, m_map, lights=_lights(through, LightState.RED)))
    assert red.red_light_violations == 1
    assert red.red_light_events[0].stop_line_id == 201 and red.red_light_events[0].time_s == pytest.approx(4.2)
    green = evaluate_episode(episode(through, route, m_map, lights=_lights(through, LightState.GREEN)))
    assert green.red_light_violations == 0
    t = times(40.0)
    stopping = _northbound(np.minimum(-40.0 + 8.0 * t, -12.0))  # stops with its front bumper 1.2 m before the line
    waited = evaluate_episode(episode(stopping, route, m_map, lights=_lights(stopping, LightState.RED)))
    assert waited.red_light_violations == 0
    assert waited.status == "log_ended"  # 36 s standing at a red light is waiting, not blocked


def test_crossing_a_stop_line_against_its_lane_direction_is_no_red_light_violation():
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    wrong_way = _northbound(-2.0 - 8.0 * times(3.0))  # southbound over line 201, which controls northbound traffic
    m = evaluate_episode(episode(wrong_way, route, m_map, lights=_lights(wrong_way, LightState.RED)))
    assert m.red_light_violations == 0


# --- speeding, comfort ----------------------------------------------------------------------------------------------

def test_speed_excess_over_the_lane_limit():
    t = times(10.0)
    speed = np.where(t < 5.0 - 1e-9, 12.0, 8.0)  # limit 10 m/s: 2 m/s over for 5 s
    long_route = Route(0, [[0.0, 0.0], [300.0, 0.0]])
    m = evaluate_episode(episode(egos(np.cumsum(speed) * DT_S, speed=speed), route=long_route))
    assert m.status == "log_ended"
    assert m.speed_excess_max_mps == pytest.approx(2.0)
    assert m.speeding_time_s == pytest.approx(5.0)
    assert m.speed_excess_mean_mps == pytest.approx(2.0 * 5.0 / 10.1)  # samples weigh their step, 101 x 0.1 s


def test_speed_limit_of_the_lane_heading_the_ego_way():
    two_way = LaneMap(lanes=[Lane(1, [[0.0, -1.75], [300.0, -1.75]], 3.5, 10.0),
                             Lane(2, [[300.0, 1.75], [0.0, 1.75]], 3.5, 20.0)])
    t = times(5.0)
    speed = np.full_like(t, 15.0)
    m = evaluate_episode(episode(egos(15.0 * t, np.full_like(t, 0.5), speed=speed), lane_map=two_way))
    assert m.speed_excess_max_mps == pytest.approx(5.0)  # the nearer lane runs the other way


def test_comfort_from_known_profiles():
    t = times(10.0)
    x = np.where(t <= 5.0, 5.0 * t + t ** 2, 50.0 + 15.0 * (t - 5.0))  # 2 m/s^2 from 5 m/s for 5 s, then 15 m/s
    m = evaluate_episode(episode(egos(x), route=Route(0, [[0.0, 0.0], [300.0, 0.0]])))
    assert m.max_abs_lon_accel_mps2 == pytest.approx(2.0, rel=0.01)  # the fit across the accel step overshoots < 1 %
    assert m.max_abs_lat_accel_mps2 == pytest.approx(0.0, abs=1e-9)
    ramp = evaluate_episode(episode(egos(0.5 * t ** 3 / 6.0), route=Route(0, [[0.0, 0.0], [300.0, 0.0]])))
    assert ramp.max_abs_lon_jerk_mps3 == pytest.approx(0.5, abs=1e-6)  # jerk 0.5 m/s^3 throughout
    assert ramp.max_abs_lon_accel_mps2 == pytest.approx(5.0, abs=1e-6)  # 0.5 * 10 s
    assert ramp.comfortable is False  # 5 m/s^2 > 2.4
    radius_m, v = 20.0, 10.0
    ang = v / radius_m * t
    circle = ClosedLoopEpisode("circle", egos(radius_m * np.sin(ang), radius_m * (1 - np.cos(ang)), ang), ROUTE, ROAD)
    c = evaluate_episode(circle)
    assert c.max_abs_lat_accel_mps2 == pytest.approx(v ** 2 / radius_m, rel=1e-3)
    assert c.max_abs_yaw_rate_radps == pytest.approx(v / radius_m, rel=1e-6)
    assert c.max_abs_lon_accel_mps2 == pytest.approx(0.0, abs=1e-3)


# --- driving score --------------------------------------------------------------------------------------------------

def _metrics(name, types, rc, ped=0, veh=0, static=0, red=0, distance_m=1000.0) -> EpisodeMetrics:
    return EpisodeMetrics(
        name=name, scenario_types=tuple(types), status="completed" if rc == 1.0 else "log_ended", end_time_s=100.0,
        route_length_m=1000.0, progress_m=1000.0 * rc, route_completion=rc, distance_m=distance_m,
        collisions={"pedestrian": ped, "vehicle": veh, "static": static}, collision_events=[],
        red_light_violations=red, red_light_events=[], offroad_time_s=0.0, max_route_deviation_m=0.0,
        blocked_max_s=0.0, speed_excess_mean_mps=0.0, speed_excess_max_mps=0.0, speeding_time_s=0.0,
        max_abs_lon_accel_mps2=1.0, max_abs_lon_jerk_mps3=1.0, max_abs_lat_accel_mps2=1.0,
        max_abs_yaw_rate_radps=0.1, comfortable=True)


def test_driving_score_arithmetic_with_known_penalties():
    a = _metrics("a", ("left_turn", "car_following"), 0.8, ped=1, veh=2, red=1)
    b = _metrics("b", ("left_turn",), 1.0, static=1)
    c = _metrics("c", ("cruise",), 0.5)
    out = score([a, b, c])
    ds = [0.8 * 0.5 * 0.6 ** 2 * 0.7, 1.0 * 0.65, 0.5]
    assert [e["driving_score"] for e in out["episodes"]] == pytest.approx(ds)
    assert out["overall"]["driving_score_pct"] == pytest.approx(100 * np.mean(ds))
    assert out["overall"]["route_completion_pct"] == pytest.approx(100 * np.mean([0.8, 1.0, 0.5]))
    assert out["overall"]["collisions_per_km"] == pytest.approx(4 / 3.0)
    assert out["overall"]["red_lights_per_route"] == pytest.approx(1 / 3)
    assert list(out["per_scenario"]) == ["cruise", "car_following", "left_turn"]  # the paper's order
    assert out["per_scenario"]["left_turn"]["driving_score_pct"] == pytest.approx(100 * np.mean(ds[:2]))
    assert out["per_scenario"]["car_following"]["driving_score_pct"] == pytest.approx(100 * ds[0])
    assert out["per_scenario"]["car_following"]["episodes"] == 1
    custom = score([a], ScoreConfig(pedestrian_penalty=1.0, vehicle_penalty=1.0, red_light_penalty=0.5))
    assert custom["overall"]["driving_score_pct"] == pytest.approx(100 * 0.8 * 0.5)


# --- the left turn: expert vs wrong planners, lane-follow baseline --------------------------------------------------

def _drive(planner_step, ego: EgoState, duration_s: float, state=LightState.GREEN) -> tuple[list[EgoState], list]:
    states, lights = [ego], []
    for _ in range(int(round(duration_s / DT_S))):
        lights.append(ex.lights(ego.stamp_ns, state))
        ego = planner_step(ego, lights[-1])
        states.append(ego)
    lights.append(ex.lights(ego.stamp_ns, state))
    return states, lights


def _lane_follow_step(planner, objects=None):
    return lambda ego, lights: follow_plan(ego, planner.plan(ego, objects, lights), 0.5, DT_S)


def _straight_step(ego, _lights):
    return dataclasses.replace(ego, stamp_ns=ego.stamp_ns + int(DT_S * NS),
                               x_m=ego.x_m + ego.speed_mps * DT_S * math.cos(ego.yaw_rad),
                               y_m=ego.y_m + ego.speed_mps * DT_S * math.sin(ego.yaw_rad))


def _late_turn_step(ego, _lights):
    """Straight until the far side of the junction, then a sharp left: ends up beside the road."""
    turn = ego.y_m > ex.JUNCTION_M + 3.0 and ego.yaw_rad < math.pi
    yaw = min(math.pi, ego.yaw_rad + 0.5 * DT_S * 2) if turn else ego.yaw_rad
    return dataclasses.replace(_straight_step(ego, _lights), yaw_rad=yaw)


def test_driving_straight_through_a_left_turn_scores_below_the_expert():
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    start = ex.ego_approaching(stamp_ns=0)
    runs = {"expert": _lane_follow_step(LaneFollowPlanner(m_map, route)), "straight": _straight_step,
            "late_turn": _late_turn_step}
    metrics = {}
    for name, step in runs.items():
        ego, lights = _drive(step, start, 30.0)
        metrics[name] = evaluate_episode(episode(ego, route, m_map, lights=lights, types=("left_turn",), name=name))
    assert metrics["expert"].status == "completed" and metrics["expert"].offroad_time_s == 0.0
    assert metrics["straight"].status == "route_deviation" and metrics["straight"].route_completion < 0.3
    assert metrics["late_turn"].status == "off_road" and metrics["late_turn"].route_completion < 0.3
    scored = {name: score([m])["overall"]["driving_score_pct"] for name, m in metrics.items()}
    assert scored["expert"] == pytest.approx(100.0)
    assert scored["straight"] < 30.0 and scored["late_turn"] < 30.0


def test_lane_follow_baseline_follows_the_curved_route_within_the_lane():
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    planner = LaneFollowPlanner(m_map, route)
    start = ex.ego_approaching(stamp_ns=0)
    plan = planner.plan(start)
    assert plan.shape == (12, 4) and np.all(plan[:, 3] >= 0)
    steps_m = np.hypot(*np.diff(np.vstack([[0.0, 0.0], plan[:, :2]]), axis=0).T)
    mean_speeds = 0.5 * (np.concatenate([[start.speed_mps], plan[:-1, 3]]) + plan[:, 3])
    assert steps_m == pytest.approx(0.5 * mean_speeds, rel=0.03)  # 0.5 s apart at the planned speeds (chords)
    ego, _ = _drive(_lane_follow_step(planner), start, 25.0)
    m = evaluate_episode(episode(ego, route, m_map))
    assert m.status == "completed" and m.max_route_deviation_m < 0.5
    assert m.max_abs_lat_accel_mps2 < 4.0  # slowed down for the 8.75 m radius turn
    assert math.cos(ego[-1].yaw_rad - math.pi) > 0.99  # heading west at the end


def test_lane_follow_baseline_stops_behind_a_stopped_lead_car():
    route = Route(0, [[0.0, 0.0], [200.0, 0.0]])
    geometry = VehicleGeometry()
    planner = LaneFollowPlanner(ROAD, route, geometry=geometry)
    lead = ObjectState(2, "car", 60.0, 0.0, 0.0, 4.5, 1.9)
    objects = ObjectsFrame(0, [lead])
    ego, _ = _drive(_lane_follow_step(planner, objects), EgoState(0, 0.0, 0.0, 0.0, 10.0), 25.0)
    gap_m = (lead.x_m - lead.length_m / 2) - (ego[-1].x_m + geometry.length_m - geometry.rear_overhang_m)
    assert ego[-1].speed_mps < 0.05
    assert 1.0 < gap_m < 4.0  # IDM minimum gap 2 m
    frames = [ObjectsFrame(e.stamp_ns, [lead]) for e in ego]
    m = evaluate_episode(episode(ego, route, ROAD, objects=frames))
    assert m.collisions["vehicle"] == 0 and m.status == "log_ended"


def test_lane_follow_baseline_stops_at_a_red_light():
    m_map, route = ex.intersection_map(), ex.left_turn_route()
    planner = LaneFollowPlanner(m_map, route)
    ego, lights = _drive(_lane_follow_step(planner), ex.ego_approaching(stamp_ns=0), 20.0, LightState.RED)
    front_y = ego[-1].y_m + VehicleGeometry().length_m - VehicleGeometry().rear_overhang_m
    assert ego[-1].speed_mps < 0.05 and -ex.JUNCTION_M - 3.0 < front_y < -ex.JUNCTION_M
    m = evaluate_episode(episode(ego, route, m_map, lights=lights))
    assert m.red_light_violations == 0 and m.status == "log_ended"


# --- free-road speed -----------------------------------------------------------------------------------------------

def test_free_road_speed_is_the_top_speed_over_the_limit_on_long_free_stretches():
    t = times(16.0)
    speed = np.minimum(1.0 * t, 9.0)  # accelerates at 1 m/s^2 to 9 m/s on a 10 m/s road
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * DT_S)])
    long_route = Route(0, [[0.0, 0.0], [300.0, 0.0]])
    free = evaluate_episode(episode(egos(x, speed=speed), route=long_route))
    assert free.free_road_speed_ratio == pytest.approx(0.9)
    # a standing car 20 m ahead of the bumper all along: never free, so no value (the ego is not blamed)
    lead = [ObjectsFrame(e.stamp_ns, [ObjectState(7, "car", e.x_m + 25.0, 0.0, 0.0, 4.5, 1.9)])
            for e in egos(x, speed=speed)]
    held = evaluate_episode(episode(egos(x, speed=speed), route=long_route, objects=lead))
    assert held.free_road_speed_ratio is None
    short = evaluate_episode(episode(egos(x[:60], speed=speed[:60]), route=long_route))  # 6 s: too short to count
    assert short.free_road_speed_ratio is None
    summary = score([free, held])["overall"]
    assert summary["free_road_speed_pct"] == pytest.approx(90.0) and summary["free_road_episodes"] == 1
