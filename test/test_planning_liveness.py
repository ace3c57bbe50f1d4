"""The planner's BEV-frame watchdog: stop plans while frames are missing (ROS-free)."""

from __future__ import annotations

import numpy as np
import pytest

from vtt_ros.planning.liveness import FrameLivenessConfig, FrameWatchdog, state_on, stop_along
from vtt_ros.scene import Trajectory

S = 1_000_000_000
MS = 1_000_000
SPEED = 10.0


def straight(stamp_ns: int, x0_m: float = 0.0) -> Trajectory:
    t_s = 0.5 * np.arange(1, 13)
    xy = np.column_stack([x0_m + SPEED * t_s, np.zeros(12)])
    return Trajectory(stamp_ns, t_s, xy, np.zeros(12), np.full(12, SPEED))


def test_no_stop_while_frames_come_or_before_the_first_plan():
    dog = FrameWatchdog(FrameLivenessConfig(frame_deadline_s=0.3))
    assert dog.check(10 * S) is None
    for k in range(10):
        dog.planned(straight(k * 100 * MS), k * 100 * MS)
        assert dog.check(k * 100 * MS + 90 * MS) is None
    assert dog.check(900 * MS + 300 * MS) is None  # at the deadline


def test_missing_frames_give_one_continuous_stop_along_the_last_plan():
    cfg = FrameLivenessConfig(frame_deadline_s=0.3, stop_period_s=0.1, stop_decel_mps2=2.0)
    dog = FrameWatchdog(cfg)
    dog.planned(straight(0), 0)
    assert dog.check(250 * MS) is None
    first = dog.check(400 * MS)
    assert first is not None and "no BEV frame for 0.40 s" in first.reason
    traj = first.trajectory
    assert traj.stamp_ns == 400 * MS and len(traj) == 12
    # from where the plan puts the ego now (x = 4 m at 10 m/s), decelerating at 2 m/s^2 along y = 0
    start = state_on(traj, 0.0)
    assert start.x_m == pytest.approx(4.0, abs=1e-6) and start.speed_mps == pytest.approx(SPEED)
    np.testing.assert_allclose(traj.speed_mps[:4], np.maximum(0.0, SPEED - 2.0 * traj.t_s[:4]), atol=1e-9)
    assert np.allclose(traj.xy_m[:, 1], 0.0) and np.all(np.diff(traj.xy_m[:, 0]) >= -1e-9)
    assert dog.check(450 * MS) is None  # not due yet: one per stop_period_s
    second = dog.check(500 * MS)
    assert second is not None
    # the same deceleration profile continued, not a fresh stop from the first stop's speed
    assert state_on(second.trajectory, 0.0).speed_mps == pytest.approx(SPEED - 2.0 * 0.1, abs=1e-6)
    later = [dog.check(t * MS) for t in range(600, 8000, 100)]
    final = [s for s in later if s is not None][-1].trajectory
    assert np.all(final.speed_mps == 0.0) and dog.stop_plans >= 70
    stop_x = 4.0 + SPEED**2 / (2 * 2.0)  # v^2 / 2a past where the stop began
    assert final.xy_m[-1, 0] == pytest.approx(stop_x, abs=0.6)


def test_a_real_plan_ends_the_stop_and_a_clock_going_back_resets():
    dog = FrameWatchdog()
    dog.planned(straight(0), 0)
    assert dog.check(S) is not None
    dog.planned(straight(S, 10.0), S)
    assert dog.check(S + 100 * MS) is None
    assert dog.check(S // 2) is None and dog.last_frame_ns is None  # the clock went back: reset
    assert dog.check(10 * S) is None


def test_the_stop_stays_on_the_plans_time_line_when_it_is_not_the_node_clock():
    dog = FrameWatchdog(FrameLivenessConfig(frame_deadline_s=0.3))
    bag_stamp = 5 * S  # a BEV stamped in bag time, the node on the wall clock
    wall = 1_700_000_000 * S
    dog.planned(straight(bag_stamp), wall)
    stop = dog.check(wall + 400 * MS)
    assert stop.trajectory.stamp_ns == bag_stamp + 400 * MS
    assert state_on(stop.trajectory, 0.0).x_m == pytest.approx(4.0, abs=1e-6)


def test_stop_along_a_plan_already_stopped_stays_put():
    stopped = Trajectory(0, 0.5 * np.arange(1, 13), np.tile([[5.0, 1.0]], (12, 1)), np.zeros(12), np.zeros(12))
    out = stop_along(stopped, 2 * S, 2.0)
    assert np.all(out.speed_mps == 0.0)
    np.testing.assert_allclose(out.xy_m, np.tile([[5.0, 1.0]], (12, 1)), atol=1e-9)


def test_invalid_config_is_refused_and_a_zero_deadline_is_off():
    with pytest.raises(ValueError, match="stop_decel_mps2"):
        FrameWatchdog(FrameLivenessConfig(stop_decel_mps2=0.0))
    with pytest.raises(ValueError, match="frame_deadline_s"):
        FrameWatchdog(FrameLivenessConfig(frame_deadline_s=-1.0))
    off = FrameWatchdog(FrameLivenessConfig(frame_deadline_s=0.0))
    off.planned(straight(0), 0)
    assert off.check(10 * S) is None
