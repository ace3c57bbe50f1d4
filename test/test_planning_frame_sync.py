"""InputSync: a BEV frame is planned with the perception / light frames it was drawn from, whatever the order they
arrive in; a lost one costs at most the timeout and is named; frames leave in stamp order."""

from __future__ import annotations

import numpy as np
import pytest

import msg_adapters as ma
from vtt_ros.bev.states import STATE_NAMES, EgoPose
from vtt_ros.planning.frame_sync import InputSync, PendingFrame
from vtt_ros.units import NS_PER_S

S = NS_PER_S


def _frame(stamp_s: float, arrived_s: float = 0.0, **wanted_s: float) -> PendingFrame:
    return PendingFrame(int(stamp_s * S), f"bev@{stamp_s}", {k: int(v * S) for k, v in wanted_s.items()},
                        int(arrived_s * S))


def test_a_frame_waits_for_the_drawn_perception_instead_of_taking_the_previous_stamp():
    sync = InputSync(timeout_s=1.0)
    sync.add_input("perception", 9 * S, "objects@9")
    sync.add_frame(_frame(10, perception=10))
    assert sync.release(int(0.5 * S)) == []  # objects@9 is there, but the frame was drawn from objects@10
    sync.add_input("perception", 10 * S, "objects@10")
    (released,) = sync.release(int(0.6 * S))
    assert released.payload == "bev@10" and released.inputs["perception"] == "objects@10"
    assert released.missing == []


def _released_in_order(inputs_first: bool) -> list[tuple]:
    sync = InputSync(timeout_s=1.0)
    inputs = [("perception", "objects@10"), ("lights", "lights@10")]
    steps = [("input", i) for i in inputs]
    steps = steps + [("frame", None)] if inputs_first else [("frame", None)] + steps
    released = []
    for kind, item in steps:
        if kind == "input":
            sync.add_input(item[0], 10 * S, item[1])
        else:
            sync.add_frame(_frame(10, perception=10, lights=10))
        released += sync.release(0)
    return [(r.payload, r.inputs, r.missing) for r in released]


def test_either_arrival_order_gives_the_same_inputs():
    expected = [("bev@10", {"perception": "objects@10", "lights": "lights@10"}, [])]
    assert _released_in_order(True) == _released_in_order(False) == expected


def test_a_frame_that_names_no_input_stamps_uses_the_newest_not_after_its_stamp_at_once():
    sync = InputSync()
    sync.add_input("perception", 9 * S, "objects@9")
    sync.add_input("perception", 11 * S, "objects@11")  # newer than the frame: never used for it
    sync.add_frame(_frame(10))
    (released,) = sync.release(0)
    assert released.inputs == {"perception": "objects@9", "lights": None} and released.missing == []


def test_a_lost_input_costs_the_timeout_and_is_named():
    sync = InputSync(timeout_s=0.2)
    sync.add_input("perception", 9 * S, "objects@9")
    sync.add_frame(_frame(10, arrived_s=1.0, perception=10))
    assert sync.release(int(1.15 * S)) == []
    (released,) = sync.release(int(1.25 * S))
    assert released.missing == ["perception"] and released.inputs["perception"] == "objects@9"


def test_an_input_that_can_no_longer_come_does_not_wait_for_the_timeout():
    sync = InputSync(timeout_s=60.0)
    sync.add_frame(_frame(10, perception=10))
    sync.add_input("perception", 11 * S, "objects@11")  # one publisher, in order: objects@10 was lost
    (released,) = sync.release(0)
    assert released.missing == ["perception"] and released.inputs["perception"] is None


def test_frames_leave_in_stamp_order_and_a_waiting_one_holds_back_newer_ones():
    sync = InputSync(timeout_s=60.0)
    sync.add_frame(_frame(10, perception=10))
    sync.add_frame(_frame(10.1))  # needs nothing, but must not overtake the frame of 10 s
    assert sync.release(0) == []
    sync.add_input("perception", 10 * S, "objects@10")
    assert [r.payload for r in sync.release(0)] == ["bev@10", "bev@10.1"]


def test_pending_frames_and_buffers_are_bounded_and_cleared_on_a_time_jump():
    sync = InputSync(timeout_s=60.0, buffer=3, max_pending=2)
    for k in range(5):
        sync.add_input("perception", k * S, k)
        sync.add_frame(_frame(100 + k, perception=100 + k))
    assert sorted(sync.frames["perception"]) == [2 * S, 3 * S, 4 * S]
    assert [f.stamp_ns for f in sync.pending] == [103 * S, 104 * S] and sync.dropped == 3
    sync.clear()
    assert sync.pending == [] and sync.frames == {"perception": {}, "lights": {}}


@pytest.mark.parametrize("stamp_ns", [0, 5, 1_734_000_000_123_456_789])
def test_input_stamps_travel_exactly_with_the_states(stamp_ns):
    factory = ma.RclpyFactory()
    values = np.zeros(len(STATE_NAMES), dtype=np.float32)
    msg = ma.states_to_msg(values, EgoPose(1.0, 2.0, 0.5), 7, factory,
                           input_stamps_ns={"perception": stamp_ns, "lights": stamp_ns + 1})
    assert ma.input_stamps_from_msg(msg) == {"perception": stamp_ns, "lights": stamp_ns + 1}
    stamp, states, pose = ma.states_from_msg(msg)  # the extra names do not disturb the states
    assert stamp == 7 and states.tolist() == values.tolist() and pose == EgoPose(1.0, 2.0, 0.5)
    assert ma.input_stamps_from_msg(ma.states_to_msg(values, pose, 7, factory)) == {}
    with pytest.raises(ma.AdapterError, match="unknown streams"):
        ma.states_to_msg(values, pose, 7, factory, input_stamps_ns={"radar": 1})
