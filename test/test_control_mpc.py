"""LTV-MPC closed loop on the bicycle simulator (straight, circle, lane change), constraints, in-place OSQP
updates with warm start, solver-failure fallback, reference resampling and the bicycle model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from vtt_ros.control import (
    CommandMode,
    ControlInputLimits,
    KinematicBicycle,
    MpcConfig,
    MpcController,
    input_problem,
    resample,
)
from vtt_ros.control.bicycle import euler_step, linearize
from vtt_ros.scene import EgoState, Trajectory

S = 1_000_000_000
PLAN_DT_S, PLAN_POSES = 0.5, 12  # VTT: 12 waypoints every 0.5 s


# -- reference curves: t [M] s -> (x, y, yaw, v) [M, 4] ------------------------------------------------------
def straight(t: np.ndarray, v: float = 10.0) -> np.ndarray:
    return np.column_stack([v * t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, v)])


def circle(t: np.ndarray, radius: float = 25.0, v: float = 8.0) -> np.ndarray:
    th = v * t / radius
    return np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th)), th, np.full_like(t, v)])


def lane_change(t: np.ndarray, v: float = 10.0, width: float = 3.5, t0: float = 3.0, dur: float = 4.0) -> np.ndarray:
    s = np.clip((t - t0) / dur, 0.0, 1.0)
    y = width * (10 * s**3 - 15 * s**4 + 6 * s**5)
    dy = width * (30 * s**2 - 60 * s**3 + 30 * s**4) / dur
    yaw = np.arctan2(dy, v)
    return np.column_stack([v * t, y, yaw, np.hypot(v, dy)])


def plan(curve, plan_time_s: float) -> Trajectory:
    """A VTT-like plan: 12 poses at plan time + 0.5 k (k = 1..12), speeds from consecutive poses like
    msg_adapters.trajectory_from_path computes them."""
    t_s = PLAN_DT_S * np.arange(1, PLAN_POSES + 1)
    z = curve(plan_time_s + t_s)
    speed = np.hypot(*np.diff(z[:, :2], axis=0).T) / PLAN_DT_S
    return Trajectory(int(round(plan_time_s * S)), t_s, z[:, :2], z[:, 2], np.append(speed, speed[-1]))


def lateral_error(curve, ego: EgoState, t_now: float) -> float:
    """Distance from the rear axle to the curve near the current time (dense sampling)."""
    z = curve(np.arange(max(0.0, t_now - 5.0), t_now + 5.0, 0.005))
    return float(np.min(np.hypot(z[:, 0] - ego.x_m, z[:, 1] - ego.y_m)))


def closed_loop(curve, ego: EgoState, duration_s: float, config: MpcConfig | None = None,
                control_dt_s: float = 0.1):
    """Replan every 0.5 s from the ideal curve, control every ``control_dt_s``; returns (errors, commands, ctrl).

    No OSQP time limit here: results must not depend on how busy the test machine is.
    """
    ctrl = MpcController(config or MpcConfig(time_limit_s=0.0))
    sim = KinematicBicycle(max_steer_rad=ctrl.config.max_steer_rad)
    errors, commands = [], []
    traj = None
    for i in range(int(round(duration_s / control_dt_s))):
        t_now = i * control_dt_s
        if traj is None or t_now - traj.stamp_ns / S >= PLAN_DT_S - 1e-9:
            traj = plan(curve, t_now)
        cmd = ctrl.control(replace(ego, stamp_ns=int(round(t_now * S))), traj, int(round(t_now * S)))
        commands.append(cmd)
        ego = sim.step(ego, cmd.accel_mps2, cmd.steering_rad, control_dt_s)
        errors.append(lateral_error(curve, ego, t_now + control_dt_s))
    return np.array(errors), commands, ctrl


# -- closed loop ---------------------------------------------------------------------------------------------
def test_straight_line_converges_from_an_offset_and_standstill():
    errors, commands, _ = closed_loop(straight, EgoState(0, 0.0, 1.0, 0.1, 0.0), 15.0)
    assert all(c.mode is CommandMode.TRACK for c in commands)
    assert errors.max() < 1.2  # no overshoot beyond the initial 1 m offset
    assert errors[-50:].max() < 0.05
    assert commands[-1].speed_mps == pytest.approx(10.0, abs=0.3)


def test_circle_tracked_with_small_lateral_error():
    errors, commands, _ = closed_loop(circle, EgoState(0, 0.0, 0.0, 0.0, 8.0), 25.0)  # > one full lap
    assert errors[30:].max() < 0.15
    kappa = np.array([c.curvature_1pm for c in commands[30:]])
    assert np.median(kappa) == pytest.approx(1 / 25.0, rel=0.1)
    yaw_rate = np.array([c.yaw_rate_radps for c in commands[30:]])
    assert np.median(yaw_rate) == pytest.approx(8.0 / 25.0, rel=0.1)


def test_lane_change_tracked_with_bounded_lateral_error():
    errors, commands, _ = closed_loop(lane_change, EgoState(0, 0.0, 0.0, 0.0, 10.0), 12.0)
    assert errors.max() < 0.15
    assert errors[-10:].max() < 0.05
    assert max(abs(c.steering_rad) for c in commands) > 0.02  # it did steer


def test_controller_running_faster_than_the_mpc_grid_still_tracks():
    errors, _, _ = closed_loop(lane_change, EgoState(0, 0.0, 0.0, 0.0, 10.0), 12.0, control_dt_s=0.05)
    assert errors.max() < 0.15


# -- constraints -----------------------------------------------------------------------------------------------
def test_tight_limits_are_respected_by_commands_and_by_the_plan():
    cfg = MpcConfig(max_accel_mps2=1.0, max_decel_mps2=1.5, brake_decel_mps2=1.0, max_steer_rad=0.08,
                    max_steer_rate_radps=0.1)
    tol = 2e-3  # OSQP eps on the predicted sequence; the published command is clipped exactly
    ctrl = MpcController(cfg)
    sim = KinematicBicycle(max_steer_rad=cfg.max_steer_rad)
    ego, prev_steer, traj = EgoState(0, 0.0, 2.0, 0.0, 0.0), 0.0, None
    for i in range(120):
        now = i * S // 10
        if i % 5 == 0:
            traj = plan(lambda t: circle(t, 15.0, 12.0), now / S)  # needs more steering and accel than allowed
        cmd = ctrl.control(replace(ego, stamp_ns=now), traj, now)
        assert -1.5 <= cmd.accel_mps2 <= 1.0 and abs(cmd.steering_rad) <= 0.08
        assert abs(cmd.steering_rad - prev_steer) <= 0.1 * 0.1 + 1e-12
        planned = ctrl._previous.inputs
        assert planned[:, 0].min() >= -1.5 - tol and planned[:, 0].max() <= 1.0 + tol
        assert np.abs(planned[:, 1]).max() <= 0.08 + tol
        assert np.abs(np.diff(planned[:, 1])).max() <= 0.1 * 0.1 + tol
        prev_steer = cmd.steering_rad
        ego = sim.step(ego, cmd.accel_mps2, cmd.steering_rad, 0.1)
    assert abs(prev_steer) == pytest.approx(0.08, abs=tol)  # saturated, as the circle demands


def test_prediction_obeys_the_linearised_model():
    ctrl = MpcController()
    traj = plan(circle, 0.0)
    cmd = ctrl.control(EgoState(0, 0.5, 0.5, 0.1, 7.0), traj, 0)
    ref = resample(traj, 0, 0.1, 30, 2.8, 0.6)
    z = cmd.predicted_states
    u = ctrl._previous.inputs
    A, B = linearize(ref.states[:-1], ref.inputs, 0.1, 2.8)
    pred = (euler_step(ref.states[:-1], ref.inputs, 0.1, 2.8) + np.einsum("kij,kj->ki", A, z[:-1] - ref.states[:-1])
            + np.einsum("kij,kj->ki", B, u - ref.inputs))
    np.testing.assert_allclose(z[1:], pred, atol=2e-3)
    np.testing.assert_allclose(z[0], [0.5, 0.5, 0.1, 7.0], atol=1e-3)


# -- in-place updates, warm start, re-configuration --------------------------------------------------------------
def test_problem_is_built_once_and_updated_in_place_with_a_shifted_warm_start():
    ctrl = MpcController()
    problem = ctrl.problem
    updates, warm = [], []
    update, warm_start = problem.update, problem.warm_start
    problem.update = lambda **kw: (updates.append(sorted(kw)), update(**kw))[1]
    problem.warm_start = lambda x=None, y=None: (warm.append((x.copy(), ctrl._previous.x.copy())),
                                                 warm_start(x=x, y=y))[1]
    ego, sim, iterations = EgoState(0, 0.0, 0.3, 0.0, 8.0), KinematicBicycle(), []
    for i in range(20):
        traj = plan(circle, i // 5 * 0.5)
        cmd = ctrl.control(replace(ego, stamp_ns=i * S // 10), traj, i * S // 10)
        iterations.append(problem._solver.info.iter)
        ego = sim.step(ego, cmd.accel_mps2, cmd.steering_rad, 0.1)
    assert ctrl.problem is problem and ctrl.setup_count == 1
    assert len(updates) == 20 and all(c == ["Ax", "Px", "l", "q", "u"] for c in updates)
    assert len(warm) == 19  # every cycle after the first
    x_new, x_old = warm[-1]
    n_states = ctrl.layout.n_state_vars
    np.testing.assert_array_equal(x_new[4:n_states - 4], x_old[8:n_states])  # states shifted by one step
    np.testing.assert_array_equal(x_new[n_states:-2], x_old[n_states + 2:])  # inputs shifted by one step
    assert np.median(iterations) <= 50


def test_weights_and_limits_change_in_place_horizon_rebuilds():
    ctrl = MpcController()
    problem = ctrl.problem
    ctrl.configure(replace(ctrl.config, weight_lateral=50.0, max_accel_mps2=1.0, max_iter=300,
                                   time_limit_s=0.0))
    assert ctrl.problem is problem and ctrl.setup_count == 1
    cmd = ctrl.control(EgoState(0, 0.0, 0.0, 0.0, 0.0), plan(straight, 0.0), 0)
    assert cmd.accel_mps2 == pytest.approx(1.0, abs=1e-3)  # wants 10 m/s now, the new limit holds
    ctrl.configure(replace(ctrl.config, horizon_steps=50))
    assert ctrl.setup_count == 2 and ctrl.problem is not problem
    cmd = ctrl.control(EgoState(0, 0.0, 0.0, 0.0, 0.0), plan(straight, 0.0), 0)
    assert cmd.mode is CommandMode.TRACK, cmd.reason
    assert cmd.predicted_states.shape == (51, 4)


@pytest.mark.parametrize("bad", [{"horizon_steps": 1}, {"dt_s": 0.0}, {"horizon_steps": 300},
                                 {"brake_decel_mps2": 9.0}, {"max_steer_rad": 2.0}, {"weight_lateral": -1.0}])
def test_invalid_config_is_rejected_with_a_reason(bad):
    with pytest.raises(ValueError, match=next(iter(bad)).split("_")[0]):
        MpcConfig(**bad).validate()


# -- failure handling ---------------------------------------------------------------------------------------------
def test_solver_failure_uses_the_shifted_previous_solution_then_brakes():
    # no wall-time limit: on a loaded machine OSQP would stop on TIME_LIMIT before the iteration limit under test
    ctrl = MpcController(MpcConfig(fallback_max_s=0.3, time_limit_s=0.0))
    traj = plan(lane_change, 2.0)
    good = ctrl.control(EgoState(2 * S, 20.0, 0.0, 0.0, 10.0), traj, 2 * S)
    assert good.mode is CommandMode.TRACK
    planned = ctrl._previous.inputs.copy()
    ctrl.configure(replace(ctrl.config, max_iter=1))  # OSQP cannot converge in one iteration
    modes = []
    for k in range(1, 6):
        now = 2 * S + k * S // 10
        cmd = ctrl.control(EgoState(now, 21.0 + k, 1.5, 0.3, 10.0), traj, now)  # perturbed: not solved at once
        modes.append(cmd.mode)
        if cmd.mode is CommandMode.FALLBACK:
            assert cmd.accel_mps2 == pytest.approx(planned[k, 0], abs=1e-9)
            assert "MAX_ITER" in cmd.solver_status and f"shifted by {k} steps" in cmd.reason
    assert modes == [CommandMode.FALLBACK] * 3 + [CommandMode.BRAKE] * 2
    assert cmd.accel_mps2 == pytest.approx(-ctrl.config.brake_decel_mps2) and cmd.speed_mps < 10.0
    ctrl.configure(replace(ctrl.config, max_iter=400))
    now = 3 * S
    assert ctrl.control(EgoState(now, 30.0, 0.0, 0.0, 10.0), plan(lane_change, 3.0), now).mode is CommandMode.TRACK


def test_brake_holds_steering_and_decelerates_to_a_stop():
    ctrl = MpcController()
    ctrl.control(EgoState(0, 0.0, 0.0, 0.0, 8.0), plan(circle, 0.0), 0)
    steer = ctrl._last_steer_rad
    sim, ego = KinematicBicycle(), EgoState(0, 0.0, 0.0, 0.0, 8.0)
    for i in range(1, 40):
        cmd = ctrl.brake(ego, i * S // 10, "test")
        assert cmd.mode is CommandMode.BRAKE and cmd.steering_rad == pytest.approx(steer)
        ego = sim.step(ego, cmd.accel_mps2, cmd.steering_rad, 0.1)
    assert ego.speed_mps == 0.0 and cmd.speed_mps == 0.0
    assert ctrl.brake(None, 5 * S, "no odometry").speed_mps == 0.0


def test_non_finite_odometry_brakes_instead_of_solving():
    ctrl = MpcController()
    cmd = ctrl.control(EgoState(0, math.nan, 0.0, 0.0, 5.0), plan(straight, 0.0), 0)
    assert cmd.mode is CommandMode.BRAKE and cmd.is_finite()


def test_input_problem_names_stale_missing_and_future_inputs():
    lim = ControlInputLimits(max_path_age_s=1.0, max_odometry_age_s=0.5, max_future_s=0.5)
    traj, ego = plan(straight, 10.0), EgoState(10 * S, 0.0, 0.0, 0.0)
    assert input_problem(ego, traj, 10 * S + S // 2, lim) is None
    assert "no valid trajectory" in input_problem(ego, None, 10 * S, lim)
    assert "no valid odometry" in input_problem(None, traj, 10 * S, lim)
    assert "trajectory is stale" in input_problem(replace(ego, stamp_ns=12 * S), traj, 12 * S, lim)
    assert "odometry is stale" in input_problem(ego, plan(straight, 11.0), 11 * S, lim)
    assert "future" in input_problem(ego, plan(straight, 12.0), 10 * S, lim)


# -- reference -------------------------------------------------------------------------------------------------
def test_reference_on_the_plan_samples_and_in_between():
    traj = plan(circle, 0.0)  # first pose 0.5 s after the plan time
    ref = resample(traj, S // 2, 0.1, 30, 2.8, 0.6)
    truth = circle(0.5 + ref.t_s)
    np.testing.assert_allclose(ref.states[:, :2], truth[:, :2], atol=0.05)
    np.testing.assert_allclose(ref.states[:, 2], truth[:, 2], atol=1e-6)
    assert ref.inputs[5:, 1] == pytest.approx(math.atan(2.8 / 25.0), abs=0.01)
    assert ref.beyond_end_s == pytest.approx(0.5 + 3.0 - 6.0)


def test_reference_extrapolates_before_the_first_and_after_the_last_pose():
    traj = plan(straight, 0.0)  # poses at 0.5 .. 6.0 s
    early = resample(traj, 0, 0.1, 30, 2.8, 0.6)  # grid starts at the plan time, before the first pose
    np.testing.assert_allclose(early.states[:, 0], 10.0 * early.t_s, atol=1e-9)
    late = resample(traj, 5 * S, 0.1, 30, 2.8, 0.6)  # runs 2 s past the last pose
    np.testing.assert_allclose(late.states[:, 0], 50.0 + 10.0 * late.t_s, atol=1e-9)
    assert late.beyond_end_s == pytest.approx(2.0)
    future = resample(replace(traj, stamp_ns=2 * S), 0, 0.1, 30, 2.8, 0.6)  # plan stamped 2 s ahead
    np.testing.assert_allclose(future.states[:, 0], -20.0 + 10.0 * future.t_s, atol=1e-9)
    assert np.all(np.isfinite(future.inputs))


def test_yaw_wraps_across_pi_without_a_jump():
    def backwards(t):  # driving west along y = 0: yaw = +-pi
        return np.column_stack([-10.0 * t, np.zeros_like(t), np.full_like(t, math.pi), np.full_like(t, 10.0)])

    traj = plan(backwards, 0.0)
    traj.yaw_rad[::2] = -math.pi  # the same heading, wrapped alternately
    ref = resample(traj, 0, 0.1, 30, 2.8, 0.6)
    assert np.ptp(np.cos(ref.states[:, 2])) < 1e-9 and np.abs(np.diff(ref.states[:, 2])).max() < 1e-9
    ctrl = MpcController()
    cmd = ctrl.solve(EgoState(0, 0.0, 0.0, -math.pi + 0.01, 10.0), ref, 0)  # ego on the other branch
    assert cmd.mode is CommandMode.TRACK and abs(cmd.steering_rad) < 0.1


# -- bicycle ------------------------------------------------------------------------------------------------------
def test_bicycle_drives_the_circle_of_its_steering_angle():
    sim = KinematicBicycle()
    steer = math.atan(2.8 / 20.0)
    ego = EgoState(0, 0.0, 0.0, 0.0, 5.0)
    for _ in range(100):
        ego = sim.step(ego, 0.0, steer, 0.1)
    assert math.hypot(ego.x_m, ego.y_m - 20.0) == pytest.approx(20.0, abs=1e-6)
    assert ego.yaw_rate_radps == pytest.approx(5.0 / 20.0) and ego.stamp_ns == 10 * S


def test_bicycle_brakes_to_a_stop_without_reversing():
    sim = KinematicBicycle()
    ego = EgoState(0, 0.0, 0.0, 0.0, 3.0)
    for _ in range(30):
        ego = sim.step(ego, -3.0, 0.0, 0.1)
    assert ego.speed_mps == 0.0 and ego.x_m == pytest.approx(1.5, abs=0.01)  # v^2 / 2a


def test_linearisation_matches_finite_differences():
    z, u = np.array([[1.0, 2.0, 0.4, 6.0]]), np.array([[0.5, 0.1]])
    A, B = linearize(z, u, 0.1, 2.8)
    eps = 1e-6
    for i in range(4):
        dz = np.zeros(4)
        dz[i] = eps
        fd = (euler_step(z + dz, u, 0.1, 2.8) - euler_step(z - dz, u, 0.1, 2.8))[0] / (2 * eps)
        np.testing.assert_allclose(A[0, :, i], fd, atol=1e-6)
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        fd = (euler_step(z, u + du, 0.1, 2.8) - euler_step(z, u - du, 0.1, 2.8))[0] / (2 * eps)
        np.testing.assert_allclose(B[0, :, j], fd, atol=1e-6)


def test_odometry_is_propagated_to_the_control_time():
    from vtt_ros.control.bicycle import propagate

    ego = EgoState(0, 0.0, 0.0, 0.0, 8.0, 8.0 / 25.0)  # on the circle
    later = propagate(ego, S // 2)
    truth = circle(np.array([0.5]))[0]
    assert (later.x_m, later.y_m, later.yaw_rad) == pytest.approx(tuple(truth[:3]), abs=1e-9)
    ctrl_fresh, ctrl_late = MpcController(), MpcController()
    traj = plan(circle, 0.0)
    fresh = ctrl_fresh.control(later, traj, S // 2)
    late = ctrl_late.control(ego, traj, S // 2)  # the same vehicle, reported 0.5 s ago
    assert late.accel_mps2 == pytest.approx(fresh.accel_mps2, abs=1e-3)
    assert late.steering_rad == pytest.approx(fresh.steering_rad, abs=1e-3)
