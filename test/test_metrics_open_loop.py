"""Open-loop metrics on hand-made cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.metrics.open_loop import displacement_errors, open_loop_metrics, svf_diff_percent
from vtt_ros.scene import EgoState, Lane, LaneMap

CFG = bev_preset("fast")
T = 0.5 * np.arange(1, 13)
ROAD = LaneMap(lanes=[Lane(1, [[-50.0, 0.0], [200.0, 0.0]], width_m=4.0)])
BEV = BevRasterizer(CFG).rasterize(BevScene(ego=EgoState(0, 0, 0, 0), lane_map=PreparedMap(ROAD)))


def straight(v=8.0, lateral=None):
    y = np.zeros_like(T) if lateral is None else lateral
    return np.stack([v * T, y, np.zeros_like(T), np.full_like(T, v)], axis=1)[None]


def test_ade_fde_with_known_offsets():
    expert = straight()
    pred = straight(lateral=np.full_like(T, 1.0))
    m = displacement_errors(pred, expert, 0.5)
    assert m["ade_3s_m"] == pytest.approx(1.0) and m["fde_6s_m"] == pytest.approx(1.0)
    growing = straight(lateral=T.copy())  # error = t
    m = displacement_errors(growing, expert, 0.5)
    assert m["fde_3s_m"] == pytest.approx(3.0) and m["fde_6s_m"] == pytest.approx(6.0)
    assert m["ade_3s_m"] == pytest.approx(np.mean(T[:6])) and m["ade_6s_m"] == pytest.approx(np.mean(T))


def test_crash_rate_counts_overlap_with_future_occupancy_only_at_the_same_time():
    pred = straight()
    occ = np.zeros((1, 12, CFG.height_px, CFG.width_px), dtype=np.uint8)
    # an object sitting where the ego will be at t = 4 s (32 m ahead), only in the 4 s slice
    row = CFG.ego_row - int(round((32.0 + CFG.vehicle.center_offset_m) / CFG.resolution_m))
    occ[0, 7, row - 1:row + 2, CFG.ego_col - 1:CFG.ego_col + 2] = 1
    m = open_loop_metrics(pred, pred, np.repeat(BEV[None], 1, 0), occ, CFG)
    assert m["crash_rate_3s_pct"] == 0.0 and m["crash_rate_6s_pct"] == 100.0
    occ_other_time = np.zeros_like(occ)
    occ_other_time[0, 2, row - 1:row + 2, CFG.ego_col - 1:CFG.ego_col + 2] = 1  # there at 1.5 s, ego is not
    assert open_loop_metrics(pred, pred, BEV[None], occ_other_time, CFG)["crash_rate_6s_pct"] == 0.0


def test_offroad_rate_for_a_plan_that_leaves_the_lane_late():
    lateral = np.where(T > 3.0, (T - 3.0) * 2.0, 0.0)  # leaves the 4 m lane after 3 s
    pred = straight(lateral=lateral)
    pred[0, :, 2] = np.where(T > 3.0, np.arctan2(2.0, 8.0), 0.0)
    occ = np.zeros((2, 12, CFG.height_px, CFG.width_px), dtype=np.uint8)
    m = open_loop_metrics(np.concatenate([pred, straight()]), np.concatenate([straight(), straight()]),
                          np.repeat(BEV[None], 2, 0), occ, CFG)
    assert m["offroad_rate_3s_pct"] == 0.0 and m["offroad_rate_6s_pct"] == 50.0


def test_svf_diff():
    maps = np.zeros((1, 12, 4, 4))
    targets = np.zeros_like(maps)
    targets[0, :, 0, 0] = 1.0
    assert svf_diff_percent(maps, targets) == pytest.approx(100.0 / 16)
