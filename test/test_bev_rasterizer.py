"""BEV rasterizer: known geometry lands on known pixels; handedness; goal blocks; culling; channels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtt_ros import examples
from vtt_ros.bev import BevConfig, BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.bev.rasterizer import STOP_LINE_VALUES, goal_pixel
from vtt_ros.geometry import ego_to_pixel
from vtt_ros.scene import (
    EgoState,
    Lane,
    LaneMap,
    LightState,
    ObjectsFrame,
    ObjectState,
    Polygon,
    Route,
    StopLine,
    TrafficLight,
    TrafficLightsFrame,
)

CFG = bev_preset("paper")
EMPTY_MAP = PreparedMap(LaneMap(lanes=[Lane(1, [[-1000, -1000], [-999, -1000]])]))


def raster_of(scene: BevScene, cfg: BevConfig = CFG) -> np.ndarray:
    return BevRasterizer(cfg).rasterize(scene)


def channel(raster: np.ndarray, name: str, cfg: BevConfig = CFG) -> np.ndarray:
    return raster[cfg.channel_index(name)]


def one_object_scene(ego: EgoState, obj: ObjectState) -> BevScene:
    frames = [ObjectsFrame(ego.stamp_ns, [obj])] + [None] * (len(CFG.history_offsets_s) - 1)
    return BevScene(ego=ego, lane_map=EMPTY_MAP, object_frames=frames)


def test_paper_geometry_and_channels():
    assert (CFG.height_px, CFG.width_px, CFG.resolution_m, CFG.ego_row, CFG.ego_col) == (512, 512, 0.2, 362, 256)
    assert CFG.channel_names[:5] == ["drivable_area", "centerlines", "boundaries", "stop_lines", "crosswalks"]
    assert CFG.history_offsets_s == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert CFG.channel_names[-2:] == ["ego", "goal"] and CFG.num_channels == 12


def test_box_at_known_pose_lands_on_expected_pixels():
    # ego at the origin heading +x (map) -> a 4 x 2 m box 20 m ahead spans rows 252..272, cols 251..261.
    ego = EgoState(0, 0.0, 0.0, 0.0)
    raster = raster_of(one_object_scene(ego, ObjectState(1, "car", 20.0, 0.0, 0.0, 4.0, 2.0)))
    occ = channel(raster, "obstacles_t-0.0s") > 0
    rows, cols = np.nonzero(occ)
    assert rows.min() >= 251 and rows.max() <= 273 and cols.min() >= 250 and cols.max() <= 262
    assert occ[253:272, 252:261].all()  # every pixel whose centre is inside by a margin
    assert abs(occ.sum() - (4.0 * 2.0) / 0.2**2) <= 2 * (20 + 10) + 4  # area within one perimeter of pixels


def test_left_of_the_car_is_left_in_the_image_for_any_heading():
    for yaw in (0.0, 1.0, math.pi / 2, -2.5, math.pi):
        ego = EgoState(0, 100.0, -50.0, yaw)
        left = (100.0 - 10.0 * math.sin(yaw), -50.0 + 10.0 * math.cos(yaw))  # 10 m to the ego's left
        raster = raster_of(one_object_scene(ego, ObjectState(1, "car", *left, yaw, 2.0, 2.0)))
        rows, cols = np.nonzero(channel(raster, "obstacles_t-0.0s"))
        assert abs(rows.mean() - CFG.ego_row) < 1.0
        assert abs(cols.mean() - (CFG.ego_col - 50)) < 1.0


def test_object_rotation_is_counter_clockwise():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    # a long thin box 20 m ahead rotated +45 deg (towards the left): its far end is up-left in the image
    raster = raster_of(one_object_scene(ego, ObjectState(1, "car", 20.0, 0.0, math.pi / 4, 10.0, 0.4)))
    rows, cols = np.nonzero(channel(raster, "obstacles_t-0.0s"))
    top = rows < rows.mean()
    assert cols[top].mean() < cols[~top].mean()


def test_objects_outside_the_view_are_ignored():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    for x, y in ((80.0, 0.0), (-35.0, 0.0), (0.0, 60.0), (5000.0, 5000.0)):
        raster = raster_of(one_object_scene(ego, ObjectState(1, "car", x, y, 0.0, 4.0, 2.0)))
        assert not channel(raster, "obstacles_t-0.0s").any()
    # partly visible: clipped, not dropped
    raster = raster_of(one_object_scene(ego, ObjectState(1, "car", 72.4, 0.0, 0.0, 4.0, 2.0)))
    assert channel(raster, "obstacles_t-0.0s")[:12].any()


def test_history_frames_go_to_their_channels():
    ego = EgoState(10**10, 0.0, 0.0, 0.0)
    frames = [ObjectsFrame(ego.stamp_ns - int(age * 1e9), [ObjectState(1, "car", 10.0 + 10 * age, 0, 0, 4, 2)])
              for age in CFG.history_offsets_s]
    raster = raster_of(BevScene(ego=ego, lane_map=EMPTY_MAP, object_frames=frames))
    centres = [np.nonzero(channel(raster, f"obstacles_t-{age:.1f}s"))[0].mean() for age in CFG.history_offsets_s]
    expected = [CFG.ego_row - (10.0 + 10 * age) / 0.2 for age in CFG.history_offsets_s]
    np.testing.assert_allclose(centres, expected, atol=1.0)


def test_ego_footprint_uses_rear_axle_origin():
    raster = raster_of(BevScene(ego=EgoState(0, 0, 0, 0), lane_map=EMPTY_MAP))
    rows, cols = np.nonzero(channel(raster, "ego"))
    v = CFG.vehicle
    assert rows.max() == pytest.approx(CFG.ego_row + v.rear_overhang_m / 0.2, abs=1)
    assert rows.min() == pytest.approx(CFG.ego_row - (v.length_m - v.rear_overhang_m) / 0.2, abs=1)
    assert cols.max() - cols.min() == pytest.approx(v.width_m / 0.2, abs=1)


def test_route_beyond_view_gives_goal_blocks_at_the_border():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    straight = Route(0, [[-10.0, 0.0], [500.0, 0.0]])  # straight ahead, leaves at the top border
    goal = channel(raster_of(BevScene(ego=ego, lane_map=EMPTY_MAP, route=straight)), "goal") > 0
    rows, cols = np.nonzero(goal)
    assert rows.min() == 0 and rows.max() < 2 * CFG.goal_block_px
    assert cols.min() <= CFG.ego_col <= cols.max()
    assert goal.sum() <= (2 * CFG.goal_dilate_blocks + 1) ** 2 * CFG.goal_block_px ** 2
    left_turn = Route(0, [[-10.0, 0.0], [20.0, 0.0], [20.0, 400.0]])  # turns left: leaves at the left border
    rows, cols = np.nonzero(channel(raster_of(BevScene(ego=ego, lane_map=EMPTY_MAP, route=left_turn)), "goal"))
    assert cols.min() == 0 and abs(rows.mean() - (CFG.ego_row - 100)) <= 1.5 * CFG.goal_block_px


def test_goal_block_grid_is_low_definition():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    route = Route(0, [[0.0, 0.0], [30.0, 3.1]])  # ends inside the view
    goal = channel(raster_of(BevScene(ego=ego, lane_map=EMPTY_MAP, route=route)), "goal") > 0
    rows, cols = np.nonzero(goal)
    block = CFG.goal_block_px
    assert rows.min() % block == 0 and (rows.max() + 1) % block == 0 and cols.min() % block == 0
    end_pix = ego_to_pixel(np.array([[30.0, 3.1]]), CFG)[0]
    assert goal[int(end_pix[1]), int(end_pix[0])]


def test_goal_ignores_the_route_behind_and_the_opposite_leg():
    # a U-turn route: the return leg passes 4 m left of the ego, going the other way
    ego = EgoState(0, 0.0, 0.0, 0.0)
    route = Route(0, [[-50.0, 0.0], [40.0, 0.0], [40.0, 4.0], [-500.0, 4.0]])
    target = goal_pixel(route, ego, CFG)
    assert target[1] == pytest.approx(CFG.height_px - 1)  # leaves at the bottom (behind), after the U-turn
    assert target[0] < CFG.ego_col


def test_map_layers_and_stop_line_states():
    lane_map = examples.intersection_map()
    ego = examples.ego_approaching(distance_m=20.0)
    for state in (LightState.RED, LightState.GREEN, LightState.YELLOW):
        lights = examples.lights(ego.stamp_ns, state)
        raster = raster_of(BevScene(ego=ego, lane_map=PreparedMap(lane_map), lights=lights))
        # the ego's own stop line is 20 m ahead (100 rows up), right of the centreline
        stop = channel(raster, "stop_lines")[CFG.ego_row - 102:CFG.ego_row - 98, CFG.ego_col - 2:CFG.ego_col + 8]
        assert stop.max() == STOP_LINE_VALUES[state]
    drivable = channel(raster, "drivable_area")
    assert drivable[CFG.ego_row, CFG.ego_col] == 255
    assert drivable[CFG.ego_row, CFG.ego_col + 60] == 0  # 12 m right of the ego is off-road
    centre = channel(raster, "centerlines")[CFG.ego_row - 20, CFG.ego_col - 3:CFG.ego_col + 3]
    assert 120 <= centre.max() <= 136  # own lane points the ego's way: ~128
    opposite = channel(raster, "centerlines")[CFG.ego_row - 20, CFG.ego_col - 20:CFG.ego_col - 15]
    assert opposite.max() < 10 or opposite.max() > 245


def test_overlapping_drivable_polygons_do_not_cancel():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    lane_map = LaneMap(drivable_areas=[Polygon(1, [[0, -5], [20, -5], [20, 5], [0, 5]]),
                                       Polygon(2, [[10, -5], [30, -5], [30, 5], [10, 5]])])
    raster = raster_of(BevScene(ego=ego, lane_map=PreparedMap(lane_map)))
    assert channel(raster, "drivable_area")[CFG.ego_row - 75, CFG.ego_col] == 255  # 15 m ahead: in both


def test_far_away_map_geometry_is_culled_and_huge_coordinates_are_safe():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    lane_map = LaneMap(lanes=[Lane(1, [[-1e6, 0.0], [1e6, 0.0]]), Lane(2, [[5e5, 5e5], [5e5 + 10, 5e5]])])
    raster = raster_of(BevScene(ego=ego, lane_map=PreparedMap(lane_map)))
    rows, cols = np.nonzero(channel(raster, "centerlines"))
    assert set(cols.tolist()) == {CFG.ego_col}  # the lane along the ego's heading: one column, straight up
    assert rows.min() == 0 and rows.max() == CFG.height_px - 1  # crosses the whole raster
    assert rows.size == CFG.height_px  # and nothing from the far-away lane


def test_fast_config_rasterizes_the_same_scene_consistently():
    fast = bev_preset("fast")
    ego = EgoState(0, 0.0, 0.0, 0.0)
    obj = ObjectState(1, "car", 20.0, 0.0, 0.0, 4.0, 2.0)
    frames = [ObjectsFrame(0, [obj])] + [None] * (len(fast.history_offsets_s) - 1)
    raster = BevRasterizer(fast).rasterize(BevScene(ego=ego, lane_map=EMPTY_MAP, object_frames=frames))
    rows, cols = np.nonzero(raster[fast.channel_index("obstacles_t-0.0s")])
    assert abs(rows.mean() - (fast.ego_row - 25)) <= 1 and abs(cols.mean() - fast.ego_col) <= 1


def test_invalid_config_is_rejected_with_reason():
    with pytest.raises(ValueError, match="ego pixel"):
        BevConfig(height_px=100, ego_row=200)
    with pytest.raises(ValueError, match="unknown BEV config keys"):
        BevConfig.from_dict({"hieght_px": 10})
    with pytest.raises(ValueError, match="preset"):
        bev_preset("huge")


def test_stop_line_of_unsignalised_junction_is_unknown_value():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    lane_map = LaneMap(lanes=[Lane(1, [[0, 0], [50, 0]])], stop_lines=[StopLine(9, [[20, -2], [20, 2]], 1, False)])
    lights = TrafficLightsFrame(0, [TrafficLight(9, LightState.RED)])
    raster = raster_of(BevScene(ego=ego, lane_map=PreparedMap(lane_map), lights=lights))
    assert channel(raster, "stop_lines").max() == STOP_LINE_VALUES[LightState.UNKNOWN]
