"""Turn bulge metric on crafted turns with known geometry."""

import numpy as np
import pytest

from vtt_ros.metrics.turns import (
    LEFT,
    NO_TURN,
    RIGHT,
    expert_futures,
    outward_excursions,
    turn_bulge_metrics,
    turn_bulge_summary,
    turn_directions,
)

DT = 0.1


def _right_turn(bulge_m: float = 0.0, radius_m: float = 10.0, speed_mps: float = 6.0) -> np.ndarray:
    """Ego-frame waypoints [60, 2] every 0.1 s: 6 m straight, then a 90-degree right arc; the straight part
    first drifts ``bulge_m`` to the left and back (a sine bump), as a bulging plan does."""
    s = speed_mps * DT * np.arange(1, 61)
    straight = np.minimum(s, 6.0)
    y = bulge_m * np.sin(np.pi * straight / 6.0)
    arc = np.clip(s - 6.0, 0.0, np.pi / 2 * radius_m) / radius_m
    x = straight + radius_m * np.sin(arc)
    y = y - radius_m * (1 - np.cos(arc))
    return np.stack([x, y], axis=1)


def test_directions_from_the_expert_future():
    right = _right_turn()
    left = right * [1.0, -1.0]
    straight = np.stack([np.linspace(0.6, 36.0, 60), np.zeros(60)], axis=1)
    u_turn = np.stack([5 * np.sin(np.linspace(0.1, np.pi, 60)), 5 - 5 * np.cos(np.linspace(0.1, np.pi, 60))], 1)
    standing = np.zeros((60, 2))
    got = turn_directions(np.stack([right, left, straight, u_turn, standing]))
    assert got.tolist() == [RIGHT, LEFT, NO_TURN, NO_TURN, NO_TURN]


def _swing_then_left(swing_rad: float) -> np.ndarray:
    """Ego-frame waypoints [60, 2] every 0.1 s at 6 m/s: the heading goes ``swing_rad`` to the right over the
    first 2 s, then 1.5 rad to the left by 6 s (a U-turn's outward swing, cut by the horizon)."""
    t = DT * np.arange(1, 61)
    heading = np.where(t < 2.0, -swing_rad * t / 2.0, -swing_rad + (swing_rad + 1.5) * (t - 2.0) / 4.0)
    xy = np.cumsum(6.0 * DT * np.stack([np.cos(heading), np.sin(heading)], 1), axis=0)
    return xy


def test_a_u_turns_outward_swing_is_no_left_turn():
    """The start of a U-turn the horizon cuts (0.66 rad out, as the SUMO experts swing) ends at 1.5 rad like a
    left turn; the swing out is not a bulge of a left turn. A small wobble (0.2 rad) still is a left turn."""
    got = turn_directions(np.stack([_swing_then_left(0.66), _swing_then_left(0.2)]))
    assert got.tolist() == [NO_TURN, LEFT]
    assert turn_directions(_swing_then_left(0.66)[None], max_opposite_rad=1.0).tolist() == [LEFT]


def test_excursion_opposite_to_the_turn_within_two_seconds():
    plans = np.stack([_right_turn(0.0), _right_turn(0.8), _right_turn(0.8) * [1.0, -1.0], _right_turn(-0.5)])
    directions = np.array([RIGHT, RIGHT, LEFT, RIGHT])
    excursion = outward_excursions(plans, directions, DT)
    # an exact arc never leaves the turn's side; a 0.8 m bump at 3 m (0.5 s at 6 m/s) counts fully;
    # a swing *into* the turn is not a bulge
    assert excursion == pytest.approx([0.0, 0.8, 0.8, 0.0], abs=0.02)
    late = _right_turn(0.0)
    late[25:, 1] += 1.5  # a jump to the left after 2.5 s is outside the 2 s window
    assert outward_excursions(late[None], np.array([RIGHT]), DT)[0] == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(outward_excursions(plans[:1], np.array([NO_TURN]), DT)[0])


def test_summary_and_expert_futures_of_a_logged_track():
    # a track driving east, then turning right on a 10 m radius: the future of its first frame is the turn
    plan = _right_turn(0.3)
    x = np.concatenate([[0.0], plan[:, 0]]) + 100.0
    y = np.concatenate([[0.0], plan[:, 1]]) - 50.0
    futures = expert_futures(x, y, np.zeros(len(x)), horizon=60, frames=np.array([0]))  # heading east at frame 0
    assert futures[0] == pytest.approx(plan, abs=1e-9)
    rotated = expert_futures(-y, x, np.full(len(x), np.pi / 2), horizon=60, frames=np.array([0]))  # turned 90 deg
    assert rotated[0] == pytest.approx(plan, abs=1e-9)
    directions = turn_directions(futures)
    summary = turn_bulge_summary(outward_excursions(futures, directions, DT), directions)
    assert summary["right_turn_frames"] == 1 and summary["left_turn_frames"] == 0
    assert summary["right_turn_bulge_max_m"] == pytest.approx(0.3, abs=0.02)
    assert np.isnan(summary["left_turn_bulge_mean_m"])


def test_bulge_metrics_of_an_evaluations_arrays():
    expert = np.stack([_right_turn(0.0), _right_turn(0.0) * [1.0, -1.0], np.stack([np.arange(1, 61) * 0.6,
                                                                                    np.zeros(60)], 1)])
    pred = np.stack([_right_turn(1.2), _right_turn(0.4) * [1.0, -1.0], _right_turn(2.0)])  # 3rd: no turn frame
    pred4 = np.concatenate([pred, np.zeros((3, 60, 2))], axis=-1)  # x, y, yaw, speed as the evaluation stores
    got = turn_bulge_metrics(pred4, expert, DT)
    assert got["right_turn_frames"] == 1 and got["left_turn_frames"] == 1
    assert got["right_turn_bulge_max_m"] == pytest.approx(1.2, abs=0.02)
    assert got["left_turn_bulge_mean_m"] == pytest.approx(0.4, abs=0.02)
    assert got["expert_right_turn_bulge_max_m"] == pytest.approx(0.0, abs=1e-9)
