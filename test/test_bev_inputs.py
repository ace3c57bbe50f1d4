"""BevInputs (the node's cache and checks), the object history and the dynamic-state vector."""

from __future__ import annotations

import math

import pytest

from vtt_ros import examples
from vtt_ros.bev import BevInputLimits, BevInputs, bev_preset, state_vector
from vtt_ros.bev.history import ObjectHistory
from vtt_ros.bev.states import STATE_NAMES, relevant_light
from vtt_ros.scene import EgoState, LaneMap, LightState, ObjectsFrame, Route

S = 1_000_000_000
CFG = bev_preset("paper")


def ready_inputs(now_ns: int = 10 * S) -> BevInputs:
    inputs = BevInputs(CFG)
    assert inputs.update_map(examples.intersection_map()) is None
    assert inputs.update_route(examples.left_turn_route()) is None
    for k in range(21):
        assert inputs.update_objects(examples.traffic(now_ns - 2 * S + k * S // 10, 0.0)) is None
    assert inputs.update_ego(examples.ego_approaching(now_ns)) is None
    return inputs


def test_waits_for_map_and_odometry():
    inputs = BevInputs(CFG)
    assert inputs.scene(0) == (None, "waiting for /map/lanes")
    inputs.update_map(examples.intersection_map())
    assert inputs.scene(0)[1] == "waiting for /localization/odometry"


def test_empty_map_is_rejected_and_previous_map_kept():
    inputs = ready_inputs()
    before = inputs.prepared_map
    assert "no lanes" in inputs.update_map(LaneMap())
    assert inputs.prepared_map is before


def test_scene_has_one_frame_per_history_age():
    inputs = ready_inputs()
    scene, reason = inputs.scene(10 * S)
    assert reason == "" and len(scene.object_frames) == len(CFG.history_offsets_s)
    stamps = [f.stamp_ns for f in scene.object_frames]
    assert stamps == [10 * S - int(age * S) for age in CFG.history_offsets_s]


def test_missing_history_frames_are_none_not_duplicates():
    inputs = BevInputs(CFG)
    inputs.update_map(examples.intersection_map())
    inputs.update_objects(examples.traffic(10 * S, 0.0))  # only the current frame
    inputs.update_ego(examples.ego_approaching(10 * S))
    scene, _ = inputs.scene(10 * S)
    assert scene.object_frames[0] is not None and all(f is None for f in scene.object_frames[1:])


def test_stale_odometry_is_skipped_with_reason():
    inputs = ready_inputs()
    scene, reason = inputs.scene(12 * S)
    assert scene is None and "stale" in reason


def test_same_odometry_is_not_drawn_twice():
    inputs = ready_inputs()
    scene, _ = inputs.scene(10 * S)
    inputs.mark_drawn(scene.ego.stamp_ns)
    assert inputs.scene(10 * S)[0] is None


def test_out_of_order_and_nan_odometry_are_rejected():
    inputs = ready_inputs()
    assert "out-of-order" in inputs.update_ego(examples.ego_approaching(9 * S))
    assert "NaN" in inputs.update_ego(EgoState(11 * S, math.nan, 0.0, 0.0))
    assert inputs.ego.stamp_ns == 10 * S


def test_out_of_order_objects_do_not_rewrite_history():
    history = ObjectHistory(2.0, 0.25)
    assert history.add(ObjectsFrame(5 * S)) is None
    assert "out-of-order" in history.add(ObjectsFrame(4 * S))
    assert len(history) == 1


def test_history_drops_old_frames():
    history = ObjectHistory(2.0, 0.25)
    for k in range(100):
        history.add(ObjectsFrame(k * S // 10))
    assert len(history) <= 26


def test_stale_perception_draws_no_obstacles():
    inputs = BevInputs(CFG, BevInputLimits(max_objects_age_s=1.0))
    inputs.update_map(examples.intersection_map())
    inputs.update_objects(examples.traffic(5 * S, 0.0))
    inputs.update_ego(examples.ego_approaching(10 * S))
    scene, _ = inputs.scene(10 * S)
    assert all(f is None for f in scene.object_frames)


def test_empty_route_is_rejected():
    inputs = ready_inputs()
    assert "no points" in inputs.update_route(Route(0, []))
    assert len(inputs.route.points) > 0


def test_state_vector_reports_speed_and_red_light_ahead():
    ego = examples.ego_approaching(distance_m=20.0, speed_mps=8.0)
    values = state_vector(ego, examples.intersection_map(), examples.lights(0, LightState.RED), CFG)
    named = dict(zip(STATE_NAMES, values.tolist(), strict=True))
    assert named["ego_speed_mps"] == 8.0 and named["light_red"] == 1.0 and named["light_green"] == 0.0
    assert named["stop_line_distance_m"] == pytest.approx(20.0)


def test_light_of_the_crossing_road_is_not_ours():
    ego = examples.ego_approaching(distance_m=20.0)
    state, _ = relevant_light(ego, examples.intersection_map(), examples.lights(0, LightState.GREEN), 60.0)
    assert state == LightState.GREEN  # ours is green, the crossing road's red stop lines are ignored
    behind = EgoState(0, ego.x_m, 10.0, math.pi / 2)  # past the junction: no stop line ahead
    assert relevant_light(behind, examples.intersection_map(), examples.lights(0), 60.0) == (LightState.UNKNOWN,
                                                                                             60.0)


def test_a_stamp_far_ahead_of_the_clock_is_refused_and_does_not_poison_later_ones():
    now = 10 * S
    inputs = ready_inputs(now)
    hour = 3600 * S
    assert "ahead of the clock" in inputs.update_ego(examples.ego_approaching(now + hour), now)
    assert "ahead of the clock" in inputs.update_objects(examples.traffic(now + hour, 0.0), now)
    assert "ahead of the clock" in inputs.update_lights(examples.lights(now + hour), now)
    later = now + S // 10
    assert inputs.update_objects(examples.traffic(later, 0.0), later) is None
    assert inputs.update_ego(examples.ego_approaching(later), later) is None
    scene, reason = inputs.scene(later)
    assert reason == "" and scene.ego.stamp_ns == later and inputs.time_resets == 0
    # without a clock (offline replays) nothing is refused, as before
    assert inputs.update_ego(examples.ego_approaching(later + hour)) is None


def test_a_clock_that_went_back_resets_the_stamped_caches():
    first = 100 * S
    inputs = ready_inputs(first)
    inputs.update_lights(examples.lights(first), first)
    inputs.mark_drawn(first)
    again = 10 * S  # the same bag played again: the clock and every stamp are 90 s earlier
    assert inputs.update_objects(examples.traffic(again, 0.0), again) is None
    assert inputs.time_resets == 1 and inputs.ego is None and inputs.lights is None and len(inputs.history) == 1
    assert inputs.update_lights(examples.lights(again), again) is None
    assert inputs.update_ego(examples.ego_approaching(again), again) is None
    scene, reason = inputs.scene(again)
    assert reason == "" and scene.ego.stamp_ns == again and scene.object_frames[0] is not None
    assert inputs.prepared_map is not None and inputs.route is not None  # kept: not stamped in time
    # a merely reordered message (the cache is not ahead of the clock) is still rejected, not a reset
    assert "out-of-order" in inputs.update_ego(examples.ego_approaching(again - S // 10), again)
    assert inputs.time_resets == 1


def test_reset_time_keeps_map_and_route():
    inputs = ready_inputs()
    inputs.reset_time()
    assert inputs.ego is None and len(inputs.history) == 0 and inputs.last_drawn_stamp_ns is None
    assert inputs.prepared_map is not None and inputs.route is not None
    assert inputs.scene(10 * S)[1] == "waiting for /localization/odometry"


def test_the_first_frame_waits_for_a_stream_not_seen_yet_and_later_frames_do_not():
    now = 10 * S
    inputs = ready_inputs(now)  # perception is in, no traffic light has come yet
    assert not inputs.inputs_caught_up()  # the lights of the first stamp may be on their way
    assert inputs.update_lights(examples.lights(now)) is None
    assert inputs.inputs_caught_up()
    without_lights = ready_inputs(now)
    without_lights.mark_drawn(now)  # drawn without them (the node's sync_timeout_s ran out): no light publisher
    assert without_lights.update_objects(examples.traffic(now + S // 10, 0.0)) is None
    assert without_lights.update_ego(examples.ego_approaching(now + S // 10)) is None
    assert without_lights.inputs_caught_up()  # from then on only the streams seen are waited for
