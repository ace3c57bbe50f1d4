"""Input validation gaps closed: unset orientations and degenerate drivable rings are refused with a reason."""

from __future__ import annotations

import numpy as np
import pytest

import msg_adapters as ma
from msg_adapters.map_markers import ring_problem
from vtt_ros.scene import EgoState, LaneMap, Polygon

FACTORIES = [ma.RclpyFactory(), ma.rosbags_factory()]


@pytest.mark.parametrize("factory", FACTORIES, ids=["rclpy", "rosbags"])
@pytest.mark.parametrize("quaternion", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), (0.0, 0.0, float("nan"), 1.0)])
def test_odometry_with_a_zero_or_unnormalised_quaternion_is_refused(factory, quaternion):
    msg = ma.ego_to_odometry(EgoState(10**9, 1.0, 2.0, 0.3, 4.0), factory)
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion
    with pytest.raises(ma.AdapterError, match="quaternion has norm"):
        ma.ego_from_odometry(msg)


@pytest.mark.parametrize("factory", FACTORIES, ids=["rclpy", "rosbags"])
def test_odometry_with_a_unit_quaternion_still_converts(factory):
    ego = ma.ego_from_odometry(ma.ego_to_odometry(EgoState(10**9, 1.0, 2.0, 0.3, 4.0), factory))
    assert ego.yaw_rad == pytest.approx(0.3)


SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
BOWTIE_WITH_AREA = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 4.0], [10.0, 10.0], [0.0, 10.0]])  # edges 1 and 3 cross


def test_ring_problems_name_zero_area_and_self_intersection():
    assert ring_problem(SQUARE) is None
    assert ring_problem(np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])) == "a polygon with zero area (0 m^2)"
    assert ring_problem(BOWTIE_WITH_AREA) == "a self-intersecting polygon"
    concave = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [5.0, 5.0], [0.0, 10.0]])
    assert ring_problem(concave) is None  # concave is fine: only crossing edges are refused


@pytest.mark.parametrize("factory", FACTORIES, ids=["rclpy", "rosbags"])
def test_degenerate_drivable_rings_are_dropped_with_a_warning(factory):
    lane_map = LaneMap(drivable_areas=[Polygon(1, SQUARE), Polygon(2, BOWTIE_WITH_AREA),
                                       Polygon(3, np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))])
    parsed, warnings = ma.lane_map_from_markers(ma.lane_map_to_markers(lane_map, 10**9, factory))
    assert [p.polygon_id for p in parsed.drivable_areas] == [1]
    assert any("2: a self-intersecting polygon" in w for w in warnings)
    assert any("3: a polygon with zero area" in w for w in warnings)
