"""vtt_ros.geometry, once, on known geometry: frames, pixels, boxes, polylines, road queries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtt_ros import examples as ex
from vtt_ros.bev import bev_preset
from vtt_ros.bev.geometry import world_to_pixel
from vtt_ros.geometry import (
    LaneSurface,
    arc_lengths,
    box_corners,
    boxes_corners,
    boxes_overlap,
    crossing_arc,
    dedupe,
    ego_to_pixel,
    ego_to_world,
    footprint_boxes,
    footprint_points,
    lane_speed_limits,
    on_road,
    pixel_to_ego,
    point_at,
    point_segment_distance,
    points_in_polygon,
    poses_to_frames,
    project,
    segment_projections,
    segments_cross,
    stop_line_directions,
    world_to_ego,
    wrap_angle,
)
from vtt_ros.scene import EgoState, Lane, LaneMap, Polygon, StopLine

PAPER = bev_preset("paper")  # 0.2 m / px, ego at row 362, col 256


# --- frames ---------------------------------------------------------------------------------------------------------

def test_world_to_ego_matches_rep103():
    ego = EgoState(0, 10.0, 10.0, math.pi / 2)  # facing +y (north)
    local = world_to_ego(np.array([[10.0, 20.0], [0.0, 10.0]]), ego)
    np.testing.assert_allclose(local, [[10.0, 0.0], [0.0, 10.0]], atol=1e-12)  # ahead; west is left


def test_world_ego_round_trip_at_an_arbitrary_pose():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-100, 100, (50, 2))
    ego = EgoState(0, 317.5, -42.25, 2.7)
    back = ego_to_world(world_to_ego(pts, ego), ego.x_m, ego.y_m, ego.yaw_rad)
    np.testing.assert_allclose(back, pts, atol=1e-9)
    # distances are kept (a rigid transform)
    np.testing.assert_allclose(np.hypot(*world_to_ego(pts, ego).T), np.hypot(*(pts - [ego.x_m, ego.y_m]).T))


def test_pixel_transform_round_trip_and_axes():
    pts = np.array([[10.0, 0.0], [0.0, 5.0], [-3.0, -2.0]])
    pix = ego_to_pixel(pts, PAPER)
    assert pix[0].tolist() == [256.0, 312.0]  # 10 m ahead: 50 rows up
    assert pix[1].tolist() == [231.0, 362.0]  # 5 m left: 25 columns left
    np.testing.assert_allclose(pixel_to_ego(pix, PAPER), pts)


def test_world_to_pixel_is_world_to_ego_then_ego_to_pixel():
    ego = EgoState(0, 5.0, 5.0, math.pi)  # facing -x
    pix = world_to_pixel(np.array([[-5.0, 5.0], [5.0, 3.0]]), ego, PAPER)
    np.testing.assert_allclose(pix, [[256.0, 312.0], [246.0, 362.0]], atol=1e-9)  # 10 m ahead; 2 m left (-y)
    np.testing.assert_allclose(ego_to_world(pixel_to_ego(pix, PAPER), 5.0, 5.0, math.pi), [[-5.0, 5.0], [5.0, 3.0]],
                               atol=1e-9)


def test_poses_to_frames_broadcasts_points_against_poses():
    points = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]])  # [L, 2]
    xy = np.array([[0.0, 0.0], [1.0, 1.0]])  # [T, 2]
    yaw = np.array([0.0, math.pi / 2])  # [T]
    rel = poses_to_frames(points[None], xy[:, None], yaw[:, None])  # [T, L, 2]
    assert rel.shape == (2, 3, 2)
    for t in range(2):  # each row equals world_to_ego at that pose
        np.testing.assert_array_equal(rel[t], world_to_ego(points, EgoState(0, *xy[t], yaw[t])))
    np.testing.assert_allclose(rel[1, 2], [1.0, -1.0], atol=1e-12)  # (2, 2) from (1, 1) facing +y: ahead, right
    # one point per pose (the [R, 2] form)
    np.testing.assert_allclose(poses_to_frames(points[:2], xy, yaw), [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle(np.array([0.0, 3 * math.pi / 2, -3 * math.pi / 2, 2 * math.pi + 0.1])),
                               [0.0, -math.pi / 2, math.pi / 2, 0.1], atol=1e-12)
    assert abs(wrap_angle(math.pi)) == pytest.approx(math.pi)


# --- boxes ----------------------------------------------------------------------------------------------------------

def test_box_corners_are_counter_clockwise_from_front_left():
    corners = box_corners(10.0, 5.0, 0.0, 4.0, 2.0)
    np.testing.assert_allclose(corners, [[12.0, 6.0], [8.0, 6.0], [8.0, 4.0], [12.0, 4.0]])
    x, y = corners[:, 0], corners[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(8.0)  # positive area: CCW
    turned = box_corners(0.0, 0.0, math.pi / 2, 4.0, 2.0)  # heading +y: front-left is at (-1, 2)
    np.testing.assert_allclose(turned[0], [-1.0, 2.0], atol=1e-12)
    np.testing.assert_array_equal(boxes_corners(np.array([[10.0, 5.0, 0.0, 4.0, 2.0]]))[0], corners)


def test_footprint_boxes_and_points_sit_ahead_of_the_rear_axle():
    boxes = footprint_boxes(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([0.0, math.pi / 2]), 4.8, 1.9, 1.4)
    np.testing.assert_allclose(boxes, [[1.4, 0.0, 0.0, 4.8, 1.9], [1.0, 2.4, math.pi / 2, 4.8, 1.9]], atol=1e-12)
    pts = footprint_points(np.array([[0.0, 0.0]]), np.array([0.0]), 5.0, 2.0, 1.0, samples=5)  # [1, 25, 2]
    assert pts.shape == (1, 25, 2)
    np.testing.assert_allclose(pts[0, 0], [-1.0, -0.8])  # rear right cell centre
    np.testing.assert_allclose(pts[0, 12], [1.0, 0.0])  # the box centre
    np.testing.assert_allclose(pts[0, -1], [3.0, 0.8])  # front left
    inside = points_in_polygon(pts[0], box_corners(1.0, 0.0, 0.0, 5.0, 2.0))
    assert inside.all()


def test_box_overlap_touching_separated_rotated():
    ego = box_corners(0.0, 0.0, 0.0, 4.8, 1.9)

    def hit(other):
        return bool(boxes_overlap(ego[None], other[None])[0])

    assert hit(box_corners(4.0, 0.0, 0.0, 4.6, 1.8))  # bumpers overlap by 0.3 m
    assert not hit(box_corners(5.0, 0.0, 0.0, 4.6, 1.8))
    assert hit(box_corners(0.5, 2.0, -0.59, 4.6, 1.8))  # angled car in the next lane
    assert not hit(box_corners(0.0, 3.2, 0.0, 4.6, 1.8))  # parallel lane
    square = box_corners(0.0, 0.0, 0.0, 4.0, 2.0)[None]
    assert boxes_overlap(square, box_corners(4.0, 0.0, 0.0, 4.0, 2.0)[None])[0]  # bumpers touch: touching counts
    assert not boxes_overlap(square, box_corners(4.0 + 1e-9, 0.0, 0.0, 4.0, 2.0)[None])[0]
    # a diamond whose tip is short of the square's side, where only the square's own axes separate it
    unit = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    diamond = np.array([[0, 1.5], [-1.5, 0], [0, -1.5], [1.5, 0]]) + [2.6, 0]
    assert boxes_overlap(np.stack([unit, unit]), np.stack([unit + [1.9, 1.9], diamond])).tolist() == [True, False]
    assert boxes_overlap(unit[None], (diamond - [0.2, 0])[None]).tolist() == [True]
    # clockwise corner order gives the same answers
    assert boxes_overlap(unit[None, ::-1], (diamond - [0.2, 0])[None, ::-1]).tolist() == [True]


def test_vectorised_separating_axis_test_matches_a_per_pair_reference():
    def reference(a, b):  # the plain per-pair, per-axis loop
        for poly in (a, b):
            edges = np.roll(poly, -1, axis=0) - poly
            for nx, ny in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
                pa, pb = a @ (nx, ny), b @ (nx, ny)
                if pa.max() < pb.min() or pb.max() < pa.min():
                    return False
        return True

    rng = np.random.default_rng(3)
    n = 400
    a = boxes_corners(np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(-3.2, 3.2, n),
                                       rng.uniform(1, 5, n), rng.uniform(1, 3, n)]))
    b = boxes_corners(np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(-3.2, 3.2, n),
                                       rng.uniform(1, 5, n), rng.uniform(1, 3, n)]))
    expected = np.array([reference(a[i], b[i]) for i in range(n)])
    assert 0.1 < expected.mean() < 0.9  # both outcomes are exercised
    assert (boxes_overlap(a, b) == expected).all()


# --- polylines ------------------------------------------------------------------------------------------------------

L_SHAPE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])


def test_arc_lengths_and_dedupe():
    np.testing.assert_allclose(arc_lengths(L_SHAPE), [0.0, 10.0, 20.0])
    assert arc_lengths(L_SHAPE[:1]).tolist() == [0.0]
    line = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1e-9], [2.0, 0.0]])
    np.testing.assert_array_equal(dedupe(line), [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])


def test_projection_on_a_polyline():
    s, dist = project(np.array([[5.0, -2.0], [12.0, 4.0], [-3.0, 4.0], [10.0, 15.0]]), L_SHAPE)
    np.testing.assert_allclose(s, [5.0, 14.0, 0.0, 20.0])  # beyond the ends: clamped to them
    np.testing.assert_allclose(dist, [2.0, 2.0, 5.0, 5.0])
    s_seg, d_seg = segment_projections(np.array([[5.0, 5.0]]), L_SHAPE)  # equidistant from both segments
    np.testing.assert_allclose(s_seg, [[5.0, 15.0]])
    np.testing.assert_allclose(d_seg, [[5.0, 5.0]])


def test_point_segment_distance_including_a_zero_length_segment():
    start = np.array([[0.0, 0.0], [3.0, 3.0]])
    end = np.array([[4.0, 0.0], [3.0, 3.0]])  # the second is a point
    dist = point_segment_distance(np.array([[2.0, 1.0], [-3.0, 4.0], [3.0, 7.0]]), start, end)
    np.testing.assert_allclose(dist, [[1.0, math.hypot(1, 2)], [5.0, math.hypot(6, 1)], [7.0, 4.0]])
    # the distances of the projection and of the segment form are the same maths
    pts = np.random.default_rng(1).uniform(-5, 15, (20, 2))
    np.testing.assert_array_equal(segment_projections(pts, L_SHAPE)[1],
                                  point_segment_distance(pts, L_SHAPE[:-1], L_SHAPE[1:]))


def test_point_at_arc_lengths_and_beyond_the_ends():
    xy, heading = point_at(L_SHAPE, np.array([-2.0, 5.0, 15.0, 23.0]))
    np.testing.assert_allclose(xy, [[-2.0, 0.0], [5.0, 0.0], [10.0, 5.0], [10.0, 13.0]], atol=1e-12)
    np.testing.assert_allclose(heading, [0.0, 0.0, math.pi / 2, math.pi / 2])


def test_segments_cross_half_open_and_crossing_arc():
    gate = np.array([[5.0, -1.0]]), np.array([[5.0, 1.0]])
    p0 = np.array([[0.0, 0.0], [5.0, 0.0], [6.0, 0.0], [0.0, 2.0]])
    p1 = np.array([[5.0, 0.0], [6.0, 0.0], [7.0, 0.0], [10.0, 2.0]])
    # a vertex on the line: counted once, by the segment that starts there
    assert segments_cross(p0, p1, *gate)[:, 0].tolist() == [False, True, False, False]
    assert crossing_arc(L_SHAPE, np.array([10.0, 4.0]), np.array([12.0, 4.0])) == pytest.approx(14.0)
    assert crossing_arc(L_SHAPE, np.array([20.0, 4.0]), np.array([22.0, 4.0])) is None


# --- road -----------------------------------------------------------------------------------------------------------

def test_points_in_polygon_even_odd():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    points = np.array([[5, 5], [11, 5], [-1, -1], [9.9, 0.1]], float)
    assert points_in_polygon(points, square).tolist() == [True, False, False, True]
    ring_with_hole = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [0, 0], [3, 3], [3, 7], [7, 7], [7, 3], [3, 3]],
                              float)  # the inner square is cut out by the even-odd rule
    assert points_in_polygon(np.array([[5.0, 5.0], [1.0, 5.0]]), ring_with_hole).tolist() == [False, True]


def test_on_road_uses_lane_width_tolerance_and_polygons():
    lane_map = LaneMap(lanes=[Lane(0, [[0, 0], [50, 0]], width_m=3.2)],
                       drivable_areas=[Polygon(0, [[60, -5], [70, -5], [70, 5], [60, 5]])])
    points = np.array([[10, 1.5], [10, 2.5], [65, 4.0], [55, 0.0], [-3, 0]], float)
    assert on_road(lane_map, points, tolerance_m=0.0).tolist() == [True, False, True, False, False]
    assert on_road(lane_map, points, tolerance_m=1.0).tolist() == [True, True, True, False, False]
    surface = LaneSurface.from_lane_map(lane_map)  # built once, the same answers
    assert on_road(surface, points, tolerance_m=0.0).tolist() == [True, False, True, False, False]
    assert not on_road(LaneMap(), points).any()


def test_culled_on_road_test_agrees_with_the_plain_one():
    rng = np.random.default_rng(0)
    points = rng.uniform(-20.0, 20.0, (5000, 2))
    lane_map = ex.intersection_map()
    plain = np.zeros(len(points), dtype=bool)  # every point against every lane and polygon
    for lane in lane_map.lanes:
        dist = point_segment_distance(points, lane.centerline[:-1], lane.centerline[1:]).min(axis=1)
        plain |= dist <= lane.width_m / 2 + 0.3
    for polygon in lane_map.drivable_areas:
        plain |= points_in_polygon(points, polygon.ring)
    assert 0.2 < plain.mean() < 0.8
    assert np.array_equal(on_road(lane_map, points, chunk=333), plain)


def test_lane_speed_limits_pick_the_nearest_lane_heading_the_same_way():
    lane_map = LaneMap(lanes=[Lane(1, [[0, 0], [100, 0]], speed_limit_mps=10.0),
                              Lane(2, [[100, 3.2], [0, 3.2]], speed_limit_mps=20.0)])
    xy = np.array([[50.0, 0.5], [50.0, 2.9], [50.0, 2.9], [50.0, 30.0]])
    yaw = np.array([0.0, 0.0, math.pi, 0.0])
    limits = lane_speed_limits(lane_map, xy, yaw, search_m=5.0)
    assert limits.tolist() == [10.0, 10.0, 20.0, math.inf]  # lane 2 is nearer to (50, 2.9) but runs the other way


def test_stop_line_directions_follow_their_lane():
    lane_map = LaneMap(lanes=[Lane(1, [[0, 0], [0, 50]]), Lane(2, [[50, 10], [0, 10]])])
    stops = [StopLine(1, [[-1, 20], [1, 20]], lane_id=1), StopLine(2, [[20, 9], [20, 11]], lane_id=2),
             StopLine(3, [[0, 0], [1, 0]], lane_id=7)]
    directions = stop_line_directions(lane_map, stops)
    np.testing.assert_allclose(directions[:2], [[0.0, 1.0], [-1.0, 0.0]])
    assert np.isnan(directions[2]).all()
