"""Planning pipeline: map-frame output, safety fallback along the last valid path, cost-grid geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.bev.states import EgoPose
from vtt_ros.planning.backends import BackendOutput, ConstantVelocityBackend
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.scene import EgoState, Lane, LaneMap, ObjectsFrame, ObjectState

CFG = bev_preset("fast")
POSE = EgoPose(100.0, 50.0, math.pi / 2)  # heading north
ROAD = LaneMap(lanes=[Lane(1, [[100.0, 0.0], [100.0, 300.0]], width_m=3.5)])
BEV = BevRasterizer(CFG).rasterize(BevScene(ego=EgoState(0, POSE.x_m, POSE.y_m, POSE.yaw_rad),
                                            lane_map=PreparedMap(ROAD)))
STATES = np.array([8.0, 0, 1, 0, 0, 0, 60.0], dtype=np.float32)


class FixedBackend:
    name = "fixed"

    def __init__(self, traj, cost_maps=None, stride=4):
        self.traj, self.cost_maps, self.stride = traj, cost_maps, stride

    def infer(self, bev, states):
        return BackendOutput(self.traj, self.cost_maps, None, self.stride)


def test_constant_velocity_plan_lands_in_map_frame():
    result = PlanningPipeline(ConstantVelocityBackend(), CFG).plan(BEV, STATES, POSE, 10**9)
    assert result.gate.ok and not result.safe_stop_used
    np.testing.assert_allclose(result.trajectory.xy_m[-1], [100.0, 50.0 + 8.0 * 6.0], atol=1e-9)
    assert result.trajectory.t_s.tolist() == pytest.approx([0.5 * k for k in range(1, 13)])
    assert result.trajectory.yaw_rad[0] == pytest.approx(math.pi / 2)


def test_unsafe_plan_is_replaced_by_a_stop_along_the_last_valid_path():
    t = 0.5 * np.arange(1, 13)
    good = np.stack([8 * t, 0 * t, 0 * t, 8 + 0 * t], axis=1)
    backend = FixedBackend(good)
    pipeline = PlanningPipeline(backend, CFG)
    assert not pipeline.plan(BEV, STATES, POSE, 10**9).safe_stop_used
    backend.traj = np.stack([8 * t, 3.0 * t, np.full_like(t, 0.36), 8 + 0 * t], axis=1)  # veers off the road
    result = pipeline.plan(BEV, STATES, POSE, 2 * 10**9)
    assert result.safe_stop_used and any("off-road" in r for r in result.gate.reasons)
    assert result.trajectory_ego[-1, 3] == 0.0 and np.abs(result.trajectory_ego[:, 1]).max() < 1e-6


def test_a_vetoed_plan_stops_short_of_a_crossing_car_and_says_so():
    t = 0.5 * np.arange(1, 13)
    backend = FixedBackend(np.stack([8 * t, 0 * t, 0 * t, 8 + 0 * t], axis=1))  # straight on at 8 m/s
    # a car crossing from the left 12 m ahead, on the ego's line at 2 s (map frame: the ego heads north)
    crossing = ObjectsFrame(10**9, [ObjectState(3, "car", POSE.x_m - 10.0, POSE.y_m + 12.0, 0.0, 4.5, 1.9, 1.5,
                                                5.0)])
    result = PlanningPipeline(backend, CFG).plan(BEV, STATES, POSE, 10**9, objects=crossing)
    assert result.safe_stop_used and any("collision" in r for r in result.gate.reasons)
    assert any(r.startswith("firm stop at") for r in result.gate.reasons)
    speeds = np.concatenate([[8.0], result.trajectory_ego[:, 3]])
    assert (-np.diff(speeds) / 0.5).max() > 3.0 + 1e-6 and result.trajectory_ego[-1, 3] == 0.0


def test_cost_grid_origin_is_the_raster_corner_for_any_stride():
    costs = np.zeros((12, CFG.height_px // 4, CFG.width_px // 4))
    fine = PlanningPipeline(FixedBackend(np.zeros((12, 4)), np.zeros((12, 128, 128)), 1), CFG).plan(
        BEV, STATES, POSE, 1).grid
    coarse = PlanningPipeline(FixedBackend(np.zeros((12, 4)), costs, 4), CFG).plan(BEV, STATES, POSE, 1).grid
    np.testing.assert_allclose(fine.origin_pose(), coarse.origin_pose(), atol=1e-9)
    assert coarse.resolution_m == pytest.approx(4 * CFG.resolution_m)
    i, j = coarse.world_to_map(POSE.x_m, POSE.y_m)  # the ego's own cell
    assert (i, j) == (int((CFG.height_px - 1 - CFG.ego_row) / 4), int((CFG.width_px - 1 - CFG.ego_col) / 4))


def test_wrong_channel_count_is_a_clear_error():
    with pytest.raises(ValueError, match="channels"):
        PlanningPipeline(ConstantVelocityBackend(), CFG).plan(BEV[:5], STATES, POSE, 1)


def test_wrong_raster_size_is_refused_before_the_backend_runs():
    class Counting(ConstantVelocityBackend):
        calls = 0

        def infer(self, bev, states):
            Counting.calls += 1
            return super().infer(bev, states)

    small = np.zeros((CFG.num_channels, 64, 64), dtype=np.uint8)
    with pytest.raises(ValueError, match=rf"64 x 64 px \(H x W\), the model expects {CFG.height_px} x {CFG.width_px}"):
        PlanningPipeline(Counting(), CFG).plan(small, STATES, POSE, 1)
    with pytest.raises(ValueError, match=r"\[C, H, W\]"):
        PlanningPipeline(Counting(), CFG).plan(BEV[0], STATES, POSE, 1)
    assert Counting.calls == 0


def test_the_loaded_models_raster_wins_over_the_pipelines():
    class Trained(ConstantVelocityBackend):
        bev_cfg = bev_preset("fast")  # a model trained on the 128 x 128 raster

    paper = bev_preset("paper")
    bev = np.zeros((paper.num_channels, paper.height_px, paper.width_px), dtype=np.uint8)
    with pytest.raises(ValueError, match="the model expects 128 x 128"):
        PlanningPipeline(Trained(), paper).plan(bev, STATES, POSE, 1)
