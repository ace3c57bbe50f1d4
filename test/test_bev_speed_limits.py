"""The speed-limit inputs: the ``speed_limit_mps`` state and the ``speed_limits`` channel, drawn and read back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset, state_vector
from vtt_ros.bev.config import STATIC_CHANNELS
from vtt_ros.bev.rasterizer import speed_limit_values
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES, ego_lane_speed_limit_mps
from vtt_ros.geometry import ego_to_pixel
from vtt_ros.scene import EgoState, Lane, LaneMap

FAST = bev_preset("fast")
LIMITS = bev_preset("fast_limits")


def two_way_road(east_mps: float = 13.89, west_mps: float = 8.33) -> LaneMap:
    """An eastbound lane at y = 0 and a westbound one at y = 3.5 (3.5 m wide, 200 m long)."""
    east = Lane(1, np.array([[-100.0, 0.0], [100.0, 0.0]]), 3.5, east_mps)
    west = Lane(2, np.array([[100.0, 3.5], [-100.0, 3.5]]), 3.5, west_mps)
    return LaneMap(lanes=[east, west])


def channel_value_at(raster: np.ndarray, cfg, x_m: float, y_m: float) -> int:
    col, row = np.round(ego_to_pixel(np.array([[x_m, y_m]]), cfg)[0]).astype(int)
    return int(raster[cfg.channel_index("speed_limits"), row, col])


def test_the_channel_is_off_by_default_and_after_the_static_ones_when_on():
    assert "speed_limits" not in FAST.channel_names and FAST.num_channels == 12  # the shipped layout
    names = LIMITS.channel_names
    assert names[:len(STATIC_CHANNELS) + 1] == [*STATIC_CHANNELS, "speed_limits"] and len(names) == 13
    assert [n for n in names if n != "speed_limits"] == FAST.channel_names


def test_each_lanes_limit_is_drawn_and_reads_back():
    ego = EgoState(0, 0.0, 0.0, 0.0)
    raster = BevRasterizer(LIMITS).rasterize(BevScene(ego, PreparedMap(two_way_road())))
    scale = LIMITS.speed_limit_max_mps / 255.0
    for y_m, limit in ((0.0, 13.89), (3.5, 8.33)):
        for x_m in (-20.0, 0.0, 30.0):
            assert channel_value_at(raster, LIMITS, x_m, y_m) * scale == pytest.approx(limit, abs=scale / 2)
    assert channel_value_at(raster, LIMITS, 0.0, 20.0) == 0  # no lane
    # the other channels are those of the layout without it, pixel for pixel
    plain = BevRasterizer(FAST).rasterize(BevScene(ego, PreparedMap(two_way_road())))
    keep = [i for i, n in enumerate(LIMITS.channel_names) if n != "speed_limits"]
    np.testing.assert_array_equal(raster[keep], plain)


def test_channel_scale_caps_infinite_limits_and_drops_unknown_ones():
    values = speed_limit_values(np.array([math.inf, 80.0, 20.0, 0.05, math.nan, 0.0, -3.0]), 40.0)
    assert values.tolist() == [255, 255, 128, 1, 0, 0, 0]


def test_the_state_is_the_limit_of_the_lane_under_the_ego():
    road = two_way_road()
    east = EgoState(0, 5.0, 0.4, 0.05, 10.0)
    west = EgoState(0, 5.0, 3.3, math.pi)
    named = dict(zip(STATE_NAMES, state_vector(east, road, None, LIMITS).tolist(), strict=True))
    assert named["speed_limit_mps"] == pytest.approx(13.89, abs=1e-5) and named["ego_speed_mps"] == 10.0
    assert ego_lane_speed_limit_mps(west, PreparedMap(road), 40.0) == pytest.approx(8.33)
    # heading east on the westbound lane: the lane of its own direction 3 m away is still within reach? no:
    # 3.3 m > 1.75 + 1.0 m, and the lane under it points the other way -> unknown
    wrong_way = EgoState(0, 5.0, 3.3, 0.0)
    assert ego_lane_speed_limit_mps(wrong_way, road, 40.0) == 0.0
    off_road = EgoState(0, 5.0, 30.0, 0.0)
    assert ego_lane_speed_limit_mps(off_road, road, 40.0) == 0.0
    assert ego_lane_speed_limit_mps(east, two_way_road(east_mps=math.inf), 40.0) == 40.0  # no limit: the cap


def test_state_vector_picks_states_by_name():
    ego = EgoState(0, 5.0, 0.0, 0.0, 7.0, 0.1)
    road = two_way_road()
    full = state_vector(ego, road, None, FAST)
    assert full.shape == (len(STATE_NAMES),) and STATE_NAMES[:7] == LEGACY_STATE_NAMES
    np.testing.assert_array_equal(state_vector(ego, road, None, FAST, LEGACY_STATE_NAMES), full[:7])
    np.testing.assert_array_equal(state_vector(ego, road, None, FAST, ("speed_limit_mps", "ego_speed_mps")),
                                  full[[7, 0]])
    with pytest.raises(ValueError, match="unknown state names"):
        state_vector(ego, road, None, FAST, ("speed_limit_kph",))


def test_the_lane_lookup_grid_finds_what_a_search_of_every_segment_finds():
    from vtt_ros.geometry import wrap_angle

    rng = np.random.default_rng(3)
    lanes = [Lane(i, np.cumsum(rng.normal(size=(8, 2)) * 12.0, axis=0) + rng.uniform(-300, 300, 2), 3.2,
                  float(rng.uniform(5.0, 30.0))) for i in range(200)]
    pm = PreparedMap(LaneMap(lanes=lanes))

    def every_segment(ego: EgoState) -> float:
        pos, ab = np.array([ego.x_m, ego.y_m]), pm.seg_end - pm.seg_start
        t = np.clip(((pos - pm.seg_start) * ab).sum(1) / np.maximum((ab ** 2).sum(1), 1e-12), 0.0, 1.0)
        dist = np.hypot(*(pm.seg_start + t[:, None] * ab - pos).T)
        ok = (np.abs(wrap_angle(pm.seg_heading - ego.yaw_rad)) < np.pi / 2) & (dist <= 0.5 * pm.seg_width + 1.0)
        return float(pm.seg_speed_limit[np.flatnonzero(ok)[np.argmin(dist[ok])]]) if ok.any() else 0.0

    found = 0
    for _ in range(400):
        lane = lanes[rng.integers(len(lanes))]
        x, y = lane.centerline[rng.integers(8)] + rng.normal(size=2) * 2.0
        ego = EgoState(0, float(x), float(y), float(rng.uniform(-np.pi, np.pi)))
        expected = every_segment(ego)
        assert ego_lane_speed_limit_mps(ego, pm, 40.0) == expected
        found += expected > 0
    assert found > 100  # most points are on a lane
