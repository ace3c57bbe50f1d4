"""The controller's plan deadline, the brake ramp and the future-stamp check (ROS-free)."""

from __future__ import annotations

import pytest

from vtt_ros.control import LivenessConfig, MpcController, PlanLiveness, future_stamp_problem
from vtt_ros.scene import EgoState

S = 1_000_000_000
MS = 1_000_000


def test_deadline_brakes_once_silent_then_needs_on_time_plans_to_resume():
    live = PlanLiveness(LivenessConfig(plan_deadline_s=0.25, resume_plans=2))
    assert live.problem(0) is None  # before the first plan: the input check's business
    for k in range(5):
        live.received(k * 100 * MS)
        assert live.problem(k * 100 * MS + 50 * MS) is None
    assert live.problem(400 * MS + 250 * MS) is None  # exactly at the deadline: still fine
    problem = live.problem(400 * MS + 260 * MS)
    assert problem and problem.startswith("plan deadline missed") and live.deadline_misses == 1
    live.received(2 * S)  # the first plan after the gap is not on time: still stopped
    assert live.problem(2 * S + 10 * MS).startswith("plan deadline missed: waiting")
    live.received(2 * S + 100 * MS)
    assert live.problem(2 * S + 110 * MS) is None
    assert live.deadline_misses == 1


def test_a_late_plan_while_recovering_restarts_the_count_and_reset_forgets():
    live = PlanLiveness(LivenessConfig(plan_deadline_s=0.2, resume_plans=3))
    live.received(0)
    assert live.problem(S)
    for t_ms in (1000, 1100, 1500, 1600):  # 1500: late again
        live.received(t_ms * MS)
    assert live.problem(1650 * MS)
    live.received(1700 * MS)
    assert live.problem(1750 * MS) is None
    live.reset()
    assert live.last_arrival_ns is None and live.problem(10 * S) is None


def test_invalid_liveness_config_is_refused():
    with pytest.raises(ValueError, match="plan_deadline_s"):
        PlanLiveness(LivenessConfig(plan_deadline_s=0.0))
    with pytest.raises(ValueError, match="resume_plans"):
        PlanLiveness(LivenessConfig(resume_plans=0))


def test_brake_ramps_the_target_speed_down_even_with_frozen_odometry():
    ctrl = MpcController()
    decel = ctrl.config.brake_decel_mps2
    frozen = EgoState(0, 0.0, 0.0, 0.0, 8.76)  # the last valid odometry, never updated again
    speeds = [ctrl.brake(frozen, k * 50 * MS, "odometry is stale").speed_mps for k in range(80)]
    assert speeds[0] == pytest.approx(8.76 - decel * ctrl.config.dt_s)
    steps = [a - b for a, b in zip(speeds, speeds[1:], strict=False) if b > 0]
    assert steps and all(step == pytest.approx(decel * 0.05) for step in steps)  # 3 m/s^2 at 20 Hz
    assert speeds[-1] == 0.0  # 8.76 m/s / 3 m/s^2 < 4 s


def test_brake_without_odometry_ramps_from_the_last_command():
    ctrl = MpcController()
    ctrl.brake(EgoState(0, 0.0, 0.0, 0.0, 6.0), 0, "start")
    first = ctrl.brake(None, 100 * MS, "no valid odometry").speed_mps
    assert first == pytest.approx(6.0 - 0.3 - 0.3)
    assert MpcController().brake(None, 0, "nothing known").speed_mps == 0.0


def test_future_stamps_are_refused_unless_the_clock_has_not_started():
    assert future_stamp_problem(10 * S + 400 * MS, 10 * S, 0.5) is None
    assert "ahead of the clock" in future_stamp_problem(10 * S + 3600 * S, 10 * S, 0.5)
    assert future_stamp_problem(3600 * S, 0, 0.5) is None  # use_sim_time before the first /clock
    assert future_stamp_problem(0, 10 * S, 0.5) is None  # old stamps are the staleness check's business
