"""vtt_ros.sim.drivable and the U-turn width rule of the route planner."""

import numpy as np

from vtt_ros.scene import Lane, LaneMap, Polygon
from vtt_ros.sim.drivable import on_road_mask, points_in_polygon
from vtt_ros.sim.net import NetSpec, generate_net, read_net
from vtt_ros.sim.routes import check_route, plan_route


def test_points_in_polygon_even_odd():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    points = np.array([[5, 5], [11, 5], [-1, -1], [9.9, 0.1]], float)
    assert points_in_polygon(points, square).tolist() == [True, False, False, True]


def test_on_road_mask_uses_lane_width_and_polygons():
    lane_map = LaneMap(lanes=[Lane(0, [[0, 0], [50, 0]], width_m=3.2)],
                       drivable_areas=[Polygon(0, [[60, -5], [70, -5], [70, 5], [60, 5]])])
    points = np.array([[10, 1.5], [10, 2.5], [65, 4.0], [55, 0.0], [-3, 0]], float)
    assert on_road_mask(lane_map, points, tolerance_m=0.0).tolist() == [True, False, True, False, False]


def test_no_u_turn_plans_on_single_lane_roads(tmp_path):
    narrow = read_net(generate_net(NetSpec(lanes_per_direction=1, turnarounds="all"), tmp_path / "one.net.xml"))
    wide = read_net(generate_net(NetSpec(lanes_per_direction=2, turnarounds="all"), tmp_path / "two.net.xml"))
    assert plan_route(narrow, np.random.default_rng(0), "u_turn") is None
    plan = plan_route(wide, np.random.default_rng(0), "u_turn")
    assert plan is not None and "t" in check_route(wide, plan.route_edges)


def test_box_overlap():
    from vtt_ros.sim.drivable import box_corners, boxes_overlap

    ego = box_corners(0.0, 0.0, 0.0, 4.8, 1.9)
    np.testing.assert_allclose(ego.min(axis=0), [-2.4, -0.95])
    assert boxes_overlap(ego, box_corners(4.0, 0.0, 0.0, 4.6, 1.8))  # bumpers overlap by 0.3 m
    assert not boxes_overlap(ego, box_corners(5.0, 0.0, 0.0, 4.6, 1.8))
    assert boxes_overlap(ego, box_corners(0.5, 2.0, -0.59, 4.6, 1.8))  # angled car in the next lane
    assert not boxes_overlap(ego, box_corners(0.0, 3.2, 0.0, 4.6, 1.8))  # parallel lane
