"""vtt_ros.traj.feasible: closest trajectory within curvature / acceleration bounds."""

import numpy as np
import pytest

from vtt_ros.traj.feasible import FeasibilityLimits, feasible_trajectory, measure_motion

DT = 0.1
LIMITS = FeasibilityLimits()


def _along(points, speed_mps, dt=DT):
    points = np.asarray(points, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    t = np.arange(0.0, s[-1] / speed_mps, dt)
    return np.stack([np.interp(speed_mps * t, s, points[:, 0]), np.interp(speed_mps * t, s, points[:, 1])], 1)


def _corner():
    return _along([(0, 0), (40, 0), (40, 40)], 8.0)


def _hairpin(radius_m=1.6):
    arc = np.linspace(-np.pi / 2, np.pi / 2, 40)
    pts = np.vstack([np.stack([np.linspace(0, 30, 60), np.zeros(60)], 1),
                     np.stack([30 + radius_m * np.cos(arc), radius_m + radius_m * np.sin(arc)], 1),
                     np.stack([np.linspace(30, 0, 60), np.full(60, 2 * radius_m)], 1)])
    return _along(pts, 5.0)


def _assert_within_bounds(traj):
    peaks = measure_motion(traj.x_m, traj.y_m, traj.yaw_rad, DT).max_abs()
    assert peaks["curvature_1pm"] <= LIMITS.max_curvature_1pm
    assert peaks["accel_mps2"] <= LIMITS.max_accel_mps2
    assert peaks["lat_accel_mps2"] <= LIMITS.max_lat_accel_mps2
    assert peaks["step_m"] < 3.0  # no position jumps at 10 Hz
    assert np.all(traj.speed_mps >= -1e-9)


def test_raw_corner_violates_and_solution_satisfies_bounds():
    ref = _corner()
    ref_yaw = np.arctan2(*np.gradient(ref, axis=0)[:, ::-1].T)
    raw = measure_motion(ref[:, 0], ref[:, 1], ref_yaw, DT).max_abs()
    assert raw["lat_accel_mps2"] > 10.0  # the test input really is infeasible
    traj = feasible_trajectory(ref, DT)
    assert len(traj.x_m) == len(ref)
    _assert_within_bounds(traj)


def test_hairpin_u_turn_becomes_drivable():
    ref = _hairpin()
    traj = feasible_trajectory(ref, DT)
    _assert_within_bounds(traj)
    heading_change = np.unwrap(traj.yaw_rad)[-1] - np.unwrap(traj.yaw_rad)[0]
    assert abs(abs(heading_change) - np.pi) < 0.3  # it still turns around
    assert traj.y_m.max() - traj.y_m.min() >= 2.0 / LIMITS.max_curvature_1pm - 0.5  # a loop of radius >= 5 m


def test_feasible_reference_is_kept():
    arc = np.linspace(0, np.pi / 2, 200)
    ref = _along(np.stack([30 * np.sin(arc), 30 - 30 * np.cos(arc)], 1), 6.0)  # radius 30 m at 6 m/s
    traj = feasible_trajectory(ref, DT)
    assert np.max(np.hypot(traj.x_m - ref[:, 0], traj.y_m - ref[:, 1])) < 0.3
    assert np.mean(traj.speed_mps[5:-5]) == pytest.approx(6.0, abs=0.3)
    _assert_within_bounds(traj)


def test_pin_start_keeps_the_first_pose():
    ref = _corner() + np.array([0.0, 0.7])
    traj = feasible_trajectory(ref, DT, pin_start=True)
    assert traj.x_m[0] == pytest.approx(ref[0, 0], abs=1e-3) and traj.y_m[0] == pytest.approx(ref[0, 1], abs=1e-3)


def test_harsh_braking_is_limited():
    t = np.arange(0, 6, DT)
    speed = np.where(t < 3, 12.0, 0.0)  # instant stop
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * DT)])
    ref = np.stack([x, np.zeros_like(x)], 1)
    traj = feasible_trajectory(ref, DT, ref_speed_mps=speed)
    _assert_within_bounds(traj)


def test_standing_reference():
    ref = np.tile([[3.0, 4.0]], (20, 1))
    traj = feasible_trajectory(ref, DT, ref_yaw_rad=np.full(20, 0.5))
    assert np.all(traj.speed_mps == 0.0) and np.all(traj.yaw_rad == 0.5)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        feasible_trajectory(np.zeros((1, 2)), DT)
    with pytest.raises(ValueError, match="NaN"):
        feasible_trajectory(np.array([[0.0, 0.0], [np.nan, 1.0]]), DT)


def test_sharp_corner_fit_does_not_swing_out():
    # a 90-degree left corner far tighter than the curvature bound: the plain least-squares fit swings out to
    # the right before the corner (so that it can turn later); the no-outward constraint only cuts the inside
    ref = _corner()
    plain = feasible_trajectory(ref, DT, pin_start=True)
    bounded = feasible_trajectory(ref, DT, pin_start=True, no_outward_m=20.0)
    assert plain.y_m.min() < -0.25
    assert bounded.y_m.min() > -0.1 and bounded.x_m.max() < 40.1
    _assert_within_bounds(bounded)
    assert np.max(np.hypot(bounded.x_m - ref[:, 0], bounded.y_m - ref[:, 1])) < 6.0
    mirrored = feasible_trajectory(ref * [1.0, -1.0], DT, pin_start=True, no_outward_m=20.0)  # a right corner
    assert mirrored.y_m.max() < 0.1


def test_no_outward_constraint_falls_back_when_it_cannot_hold():
    ref = _corner()
    ref[0] += [0.0, -1.0]  # the pinned start lies 1 m outside the turn: the constraint cannot hold there
    traj = feasible_trajectory(ref, DT, pin_start=True, no_outward_m=20.0)
    assert traj.y_m[0] == pytest.approx(-1.0, abs=1e-3)
    _assert_within_bounds(traj)


def test_a_kink_before_the_corner_does_not_hide_its_outside():
    # SUMO's rear axle slides outward as a junction begins: a 0.17 rad kink to the left before a right corner.
    # The turn still has an outside (left), unlike an S-bend (a lane change), which has none.
    from vtt_ros.traj.feasible import resample_path, turn_signs_near

    kink = [40.0 + 2.0 * np.cos(0.17), 2.0 * np.sin(0.17)]
    ref = _along([(0, 0), (40, 0), kink, (kink[0], -40.0)], 8.0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref, axis=0).T))])
    signs = turn_signs_near(resample_path(ref, s, 0.5), 20.0)
    assert signs[int(30 / 0.5)] == -1  # 10 m before the corner: a right turn ahead
    s_bend = _along([(0, 0), (20, 0), (30, 3), (60, 3)], 8.0)
    s_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(s_bend, axis=0).T))])
    assert turn_signs_near(resample_path(s_bend, s_s, 0.5), 20.0)[int(15 / 0.5)] == 0
    bounded = feasible_trajectory(ref, DT, pin_start=True, no_outward_m=20.0)
    assert bounded.y_m[bounded.x_m < 40.0].max() < 0.1
    _assert_within_bounds(bounded)
