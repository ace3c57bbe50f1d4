"""Safety gate and safe stop: each check fires on a crafted violation and stays quiet on a good plan; the stop
that replaces a vetoed plan brakes harder only where that avoids a predicted overlap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.planning.prediction import predict_boxes_ego, predict_objects_ego
from vtt_ros.planning.safety import (
    SafetyLimits,
    check_trajectory,
    choose_safe_stop,
    first_overlap_s,
    safe_stop,
    stop_decels_mps2,
)
from vtt_ros.scene import EgoState, Lane, LaneMap, ObjectsFrame, ObjectState

CFG = bev_preset("fast")
DT = 0.5
T = DT * np.arange(1, 13)
EGO = EgoState(10**10, 0.0, 0.0, 0.0, 8.0)
ROAD = LaneMap(lanes=[Lane(1, [[-50.0, 0.0], [200.0, 0.0]], width_m=3.5)])
RASTER = BevRasterizer(CFG).rasterize(BevScene(ego=EGO, lane_map=PreparedMap(ROAD)))
LIMITS = SafetyLimits()


def straight(v_mps: float = 8.0) -> np.ndarray:
    return np.stack([v_mps * T, 0 * T, 0 * T, v_mps + 0 * T], axis=1)


def test_a_good_plan_passes():
    result = check_trajectory(straight(), 8.0, DT, RASTER, CFG, None, LIMITS)
    assert result.ok, result.reasons


def test_leaving_the_road_is_caught():
    plan = straight()
    plan[:, 1] = 1.5 * T  # drifting 1.5 m left per second: 4.5 m off at 3 s
    plan[:, 2] = math.atan2(1.5, 8.0)
    result = check_trajectory(plan, 8.0, DT, RASTER, CFG, None, LIMITS)
    assert not result.ok and any("off-road" in r for r in result.reasons)


def test_kinematic_limits_are_caught():
    fast_start = straight(8.0)
    fast_start[:, 3] = 8.0 + 6.0 * T  # +6 m/s^2
    assert any("acceleration" in r for r in check_trajectory(fast_start, 8.0, DT, RASTER, CFG, None, LIMITS).reasons)
    sharp = straight(8.0)
    sharp[:, 2] = 1.5 * np.arange(1, 13)  # 1.5 rad of heading change per 4 m step: 0.375 1/m
    assert any("curvature" in r for r in check_trajectory(sharp, 8.0, DT, RASTER, CFG, None, LIMITS).reasons)
    nan = straight()
    nan[3, 0] = math.nan
    assert check_trajectory(nan, 8.0, DT, RASTER, CFG, None, LIMITS).reasons == ["non-finite waypoint"]


def test_collision_with_a_stopped_car_ahead_is_caught_and_an_oncoming_lane_is_not():
    stopped = ObjectsFrame(EGO.stamp_ns, [ObjectState(1, "car", 15.0, 0.0, 0.0, 4.5, 1.9, 1.5, 0.0)])
    result = check_trajectory(straight(), 8.0, DT, RASTER, CFG, predict_objects_ego(stopped, EGO, T), LIMITS)
    assert not result.ok and result.first_collision_s == pytest.approx(1.5)
    oncoming = ObjectsFrame(EGO.stamp_ns, [ObjectState(2, "car", 60.0, 3.5, math.pi, 4.5, 1.9, 1.5, 8.0)])
    assert check_trajectory(straight(), 8.0, DT, RASTER, CFG, predict_objects_ego(oncoming, EGO, T), LIMITS).ok


def test_prediction_moves_boxes_at_their_speed():
    frame = ObjectsFrame(EGO.stamp_ns, [ObjectState(1, "car", 10.0, 0.0, math.pi / 2, 4.0, 2.0, 1.5, 2.0)])
    boxes = predict_boxes_ego(frame, EGO, np.array([0.0, 1.0]))
    np.testing.assert_allclose(boxes[1].mean(axis=1) - boxes[0].mean(axis=1), [[0.0, 2.0]], atol=1e-9)


def test_safe_stop_decelerates_comfortably_along_the_path():
    arc = np.stack([10 * np.sin(T / 3), 10 * (1 - np.cos(T / 3)), T / 3, 8 + 0 * T], axis=1)  # a left arc
    stop = safe_stop(arc, 8.0, DT, 12, 3.0)
    assert stop[:, 3].tolist() == pytest.approx(np.maximum(0, 8 - 3 * T).tolist())
    decel = -np.diff(np.concatenate([[8.0], stop[:, 3]])) / DT
    assert decel.max() <= 3.0 + 1e-9
    stopped_at = np.hypot(*stop[-1, :2])
    assert stopped_at == pytest.approx(10 * 2 * math.sin((8 * 8 / 6) / 10 / 2), rel=0.05)  # chord of 10.7 m arc
    assert stop[-1, 1] > 0.5  # it follows the curve, not a straight line
    straight_stop = safe_stop(None, 8.0, DT, 12, 3.0)
    assert straight_stop[-1, 0] == pytest.approx(8 * 8 / 6) and np.all(straight_stop[:, 1] == 0)




def _crossing(x_m: float) -> np.ndarray:
    """Predicted boxes of a car crossing the ego's road from the left at ``x_m`` ahead, on the ego's line at 2 s."""
    frame = ObjectsFrame(EGO.stamp_ns, [ObjectState(3, "car", x_m, 10.0, -math.pi / 2, 4.5, 1.9, 1.5, 5.0)])
    return predict_boxes_ego(frame, EGO, T)


def test_stop_decelerations_run_from_the_comfortable_to_the_firmest():
    assert stop_decels_mps2(LIMITS) == pytest.approx([3.0, 4.0, 5.0, 6.0])
    assert stop_decels_mps2(SafetyLimits(firm_stop_decel_mps2=3.0)) == [3.0]  # never firmer
    assert stop_decels_mps2(SafetyLimits(firm_stop_levels=0)) == [3.0]


def test_a_stop_that_would_end_in_a_crossing_cars_path_brakes_harder():
    boxes = _crossing(12.0)
    comfortable = safe_stop(None, 8.0, DT, 12, LIMITS.safe_stop_decel_mps2)
    assert first_overlap_s(comfortable, DT, CFG, boxes, LIMITS.collision_horizon_s) is not None  # the situation
    choice = choose_safe_stop(None, 8.0, DT, 12, CFG, boxes, LIMITS)
    assert choice.first_collision_s is None and choice.decel_mps2 > LIMITS.safe_stop_decel_mps2
    softer = [d for d in stop_decels_mps2(LIMITS) if d < choice.decel_mps2]
    for decel in softer:  # it is the softest stop that stays clear
        stop = safe_stop(None, 8.0, DT, 12, decel)
        assert first_overlap_s(stop, DT, CFG, boxes, LIMITS.collision_horizon_s) is not None
    speeds = np.concatenate([[8.0], choice.trajectory[:, 3]])
    assert (-np.diff(speeds) / DT).max() == pytest.approx(choice.decel_mps2)
    assert choice.trajectory[-1, 3] == 0.0 and "firm stop" in choice.note and "t = " in choice.note
    never_firmer = SafetyLimits(firm_stop_decel_mps2=LIMITS.safe_stop_decel_mps2)
    assert choose_safe_stop(None, 8.0, DT, 12, CFG, boxes, never_firmer).decel_mps2 == 3.0


def test_a_clear_road_and_a_car_closing_from_behind_keep_the_comfortable_stop():
    clear = choose_safe_stop(None, 8.0, DT, 12, CFG, None, LIMITS)
    assert clear.decel_mps2 == LIMITS.safe_stop_decel_mps2 and clear.note is None
    far = choose_safe_stop(None, 8.0, DT, 12, CFG, _crossing(40.0), LIMITS)  # crosses well beyond any stop
    assert far.decel_mps2 == LIMITS.safe_stop_decel_mps2 and far.note is None
    behind = ObjectsFrame(EGO.stamp_ns, [ObjectState(4, "car", -8.0, 0.0, 0.0, 4.5, 1.9, 1.5, 14.0)])
    choice = choose_safe_stop(None, 8.0, DT, 12, CFG, predict_boxes_ego(behind, EGO, T), LIMITS)
    # braking harder only brings the overlap sooner: the comfortable stop stays, and the note says why
    assert choice.decel_mps2 == LIMITS.safe_stop_decel_mps2 and choice.first_collision_s is not None
    assert "no firmer stop" in choice.note


def _gate(plan: np.ndarray, *objects: ObjectState, limits: SafetyLimits = LIMITS):
    predicted = predict_objects_ego(ObjectsFrame(EGO.stamp_ns, list(objects)), EGO, T)
    return check_trajectory(plan, float(plan[0, 3]), DT, RASTER, CFG, predicted, limits)


def test_only_contacts_that_are_the_egos_fault_veto_a_plan():
    every_overlap = SafetyLimits(collision_at_fault_only=False)
    slow = straight(3.0)
    follower = ObjectState(5, "car", -9.0, 0.0, 0.0, 4.5, 1.9, 1.5, 9.0)  # closing from behind at 6 m/s more
    assert not _gate(slow, follower, limits=every_overlap).ok  # the old gate stopped the car for it
    assert _gate(slow, follower).ok  # a stop would only invite the rear-end
    lead = ObjectState(6, "car", 12.0, 0.0, 0.0, 4.5, 1.9, 1.5, 1.0)  # a slow car ahead: the ego runs into it
    assert not _gate(straight(8.0), lead).ok
    slower_behind = ObjectState(7, "car", -7.0, 0.0, 0.0, 4.5, 1.9, 1.5, 2.0)  # the ego reverses into it
    reversing = straight(-2.5)
    reversing[:, 3] = 2.5  # at 2.5 m/s, faster than the car behind: the contact is the ego's fault
    assert not _gate(reversing, slower_behind).ok
    crossing = ObjectState(3, "car", 12.0, 10.0, -math.pi / 2, 4.5, 1.9, 1.5, 5.0)  # side impact: never "behind"
    assert not _gate(straight(8.0), crossing).ok
    standing = np.zeros((12, 4))
    through = ObjectState(9, "car", 1.5, 10.0, -math.pi / 2, 4.5, 1.9, 1.5, 5.0)  # crosses where the ego stands
    assert _gate(standing, through).ok and not _gate(standing, through, limits=every_overlap).ok
    creeping = straight(0.3)  # below standing_mps, rolling into a standing truck 7.5 m ahead: the ego's fault
    truck = ObjectState(10, "truck", 7.5, 0.0, 0.0, 7.0, 2.5, 3.0, 0.0)
    assert not _gate(creeping, truck).ok
    touching = ObjectState(8, "car", 3.0, 1.0, 0.0, 4.5, 1.9, 1.5, 8.0)  # overlaps the ego already now
    assert _gate(straight(8.0), touching).ok and not _gate(straight(8.0), touching, limits=every_overlap).ok
