"""DAgger relabelling (vtt_ros.dagger.relabel): a drifted state gets a feasible trajectory back to the route."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from vtt_ros.dagger.relabel import ExpertPath, RelabelConfig, relabel_state
from vtt_ros.geometry import ego_to_world
from vtt_ros.logs.reader import read_log
from vtt_ros.scene import EgoState
from vtt_ros.traj.feasible import measure_motion
from vtt_ros.units import NS_PER_S

BAGS = Path(__file__).resolve().parents[1] / "bags"
CFG = RelabelConfig()
DT_S = CFG.spec.dt_s


def straight_expert(speed_mps: float = 8.0, seconds: float = 20.0, stop: tuple[float, float] | None = None
                    ) -> list[EgoState]:
    """An expert driving east along y = 0 at 10 Hz; ``stop=(t0, t1)`` makes it stand still in between."""
    ego, x = [], 0.0
    for k in range(int(seconds * 10) + 1):
        t = k / 10
        v = 0.0 if stop and stop[0] <= t < stop[1] else speed_mps
        ego.append(EgoState(k * NS_PER_S // 10, x, 0.0, 0.0, v))
        x += v * 0.1
    return ego


def in_map(target: np.ndarray, start: EgoState) -> tuple[np.ndarray, np.ndarray]:
    """A label ``[T, 4]`` in the start's ego frame -> map positions ``[T+1, 2]`` (start included) and yaws."""
    xy = ego_to_world(target[:, :2].astype(float), start.x_m, start.y_m, start.yaw_rad)
    return (np.vstack([[start.x_m, start.y_m], xy]),
            np.concatenate([[start.yaw_rad], target[:, 2] + start.yaw_rad]))


def assert_feasible(target: np.ndarray, start: EgoState) -> None:
    xy, yaw = in_map(target, start)
    peaks = measure_motion(xy[:, 0], xy[:, 1], yaw, DT_S).max_abs()
    assert peaks["curvature_1pm"] <= CFG.limits.max_curvature_1pm * 1.05
    assert peaks["accel_mps2"] <= CFG.limits.max_accel_mps2 * 1.05
    assert np.all(target[:, 3] >= 0.0)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    speed = np.concatenate([[start.speed_mps], target[:, 3]])
    assert np.all(steps <= 0.5 * (speed[:-1] + speed[1:]) * DT_S * 1.2 + 0.3)  # no jumps: moves at its speeds


def test_a_drifted_state_is_relabelled_back_onto_a_straight_route():
    expert_ego = straight_expert()
    expert = ExpertPath(expert_ego)
    # the policy at t = 5 s: 2 m left of the route, turned 0.2 rad further left, slower than the expert
    drifted = EgoState(5 * NS_PER_S, 40.0, 2.0, 0.2, 6.0)
    label = relabel_state(drifted, expert, CFG)
    assert label.target is not None, label.reason
    assert label.offset_m == pytest.approx(2.0, abs=1e-6)
    assert label.heading_error_rad == pytest.approx(0.2, abs=1e-6)
    assert_feasible(label.target, drifted)
    xy, _ = in_map(label.target, drifted)
    lateral = np.abs(xy[1:, 1])  # distance to the route y = 0
    rejoin = int(CFG.rejoin_s / DT_S)
    assert lateral[0] > 0.5  # it starts where the policy is (no jump back onto the route)...
    assert lateral[rejoin:].max() < 0.3  # ...and is back on the route after rejoin_s
    assert abs(label.target[-1, 3] - 8.0) < 0.5  # at the expert's speed
    assert xy[-1, 0] == pytest.approx(40.0 + 8.0 * 6.0, abs=4.0)  # where the expert is 6 s later


def test_relabelling_a_drifted_state_in_a_recorded_left_turn_rejoins_the_expert_path():
    log = read_log(BAGS / "signalised_left_turn")
    expert = ExpertPath(log.ego)
    yaw_rate = np.abs([e.yaw_rate_radps for e in log.ego])
    horizon = int(CFG.spec.horizon_steps * DT_S * 10)  # 0.1 s steps
    turning = int(np.argmax(yaw_rate[:-horizon - 5]))  # in the turn, with a full horizon of log left
    now = log.ego[turning]
    turn_rad = abs(math.remainder(log.ego[turning + horizon].yaw_rad - now.yaw_rad, math.tau))
    assert now.speed_mps > 2.0 and turn_rad > 0.5  # the expert turns within the label's horizon
    c, s = math.cos(now.yaw_rad), math.sin(now.yaw_rad)
    drifted = dataclasses.replace(now, x_m=now.x_m + 1.5 * s, y_m=now.y_m - 1.5 * c,  # 1.5 m right, 0.15 rad
                                  yaw_rad=now.yaw_rad - 0.15)
    label = relabel_state(drifted, expert, CFG, near_station_m=expert.locate(now)[0])
    assert label.target is not None, label.reason
    assert label.offset_m == pytest.approx(1.5, abs=0.2)
    assert_feasible(label.target, drifted)
    xy, _ = in_map(label.target, drifted)
    start = int(CFG.rejoin_s / DT_S) + 1
    _s, dist = expert.locate(drifted)[0], [expert.locate(EgoState(0, x, y, 0.0))[1] for x, y in xy[start:]]
    assert max(dist) < 0.5  # on the expert's path from rejoin_s on


def test_the_label_waits_where_the_expert_waited_and_leaves_when_it_left():
    expert_ego = straight_expert(stop=(5.0, 10.0))  # stands at x = 40 m from 5 s to 10 s
    expert = ExpertPath(expert_ego)
    waiting = relabel_state(EgoState(7 * NS_PER_S, 40.0, 0.0, 0.0, 0.0), expert, CFG)
    late = relabel_state(EgoState(12 * NS_PER_S, 40.0, 0.0, 0.0, 0.0), expert, CFG)
    assert waiting.target is not None and late.target is not None
    # at 7 s the expert still stood there for 3 s: the label (nearly: the QP smooths the start) waits
    assert np.hypot(*waiting.target[int(2.5 / DT_S) - 1, :2]) < 1.0
    assert waiting.target[-1, 3] > 4.0  # and then drives off as the expert did at 10 s
    assert waiting.anchor_ns == 7 * NS_PER_S
    # at 12 s the expert had left at 10 s: the label leaves at once (anchored at the departure)
    assert late.anchor_ns == pytest.approx(10 * NS_PER_S, abs=NS_PER_S // 10 + 1)
    assert late.target[int(2.5 / DT_S) - 1, 0] > 3.0


def test_states_the_expert_cannot_recover_get_no_label():
    expert = ExpertPath(straight_expert())
    far = relabel_state(EgoState(5 * NS_PER_S, 40.0, CFG.max_offset_m + 1.0, 0.0, 8.0), expert, CFG)
    assert far.target is None and "from the expert's path" in far.reason
    turned = relabel_state(EgoState(5 * NS_PER_S, 40.0, 0.0, 1.2, 8.0), expert, CFG)
    assert turned.target is None and "heading" in turned.reason
    at_end = relabel_state(EgoState(19 * NS_PER_S, 152.0, 0.0, 0.0, 8.0), expert, CFG)
    assert at_end.target is None and "ends" in at_end.reason


def test_a_standing_car_beside_the_route_gets_a_label_that_leaves_along_its_axis():
    # the policy stopped 2.4 m beside the route while the expert drove on (a safe stop of the planner): the
    # augmentation's smoother (start heading free) fails here; the heading-pinned recovery must not
    expert = ExpertPath(straight_expert(speed_mps=5.0))
    standing = EgoState(5 * NS_PER_S, 25.0, 2.4, 0.0, 0.0)
    label = relabel_state(standing, expert, CFG)
    assert label.target is not None, label.reason
    assert_feasible(label.target, standing)
    xy, _ = in_map(label.target, standing)
    first = label.target[0]
    assert first[0] >= 0.0 and abs(first[1]) < 0.2 and abs(first[2]) < 0.15  # leaves along its own axis
    assert np.abs(xy[-4:, 1]).max() < 0.5  # and is back on the route by the end of the horizon
    assert label.target[-1, 3] > 3.0
