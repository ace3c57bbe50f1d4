"""Hybrid planner stages one at a time with known geometry: lane graph, forecasts, scorer terms, pipeline modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hybrid_scenes import car, ego, objects, road, route

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset
from vtt_ros.bev.states import EgoPose
from vtt_ros.geometry import LaneSurface
from vtt_ros.planning.backends import BackendOutput, ConstantVelocityBackend
from vtt_ros.planning.hybrid.forecast import forecast
from vtt_ros.planning.hybrid.lanes import LaneGraph
from vtt_ros.planning.hybrid.scorer import (
    LocalLanes,
    ScoreWeights,
    ScoringContext,
    _to_map,
    comfort,
    learned_cost,
    no_at_fault_collision,
    score,
)
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.scene import EgoState, Lane, LaneMap, ObjectState, VehicleGeometry

GEOM = VehicleGeometry()
T = 0.5 * np.arange(1, 13)


def _straight(v_mps: float, y_m: float = 0.0) -> np.ndarray:
    """A constant-speed proposal along x at lateral ``y_m`` (ego frame)."""
    return np.stack([v_mps * T, np.full_like(T, y_m), 0 * T, np.full_like(T, v_mps)], axis=1)


def _context(ego_state: EgoState, frame=None, lane_map=None, backend=None, raster=None) -> ScoringContext:
    lane_map = lane_map or road()
    graph = LaneGraph(lane_map)
    fc = forecast(frame, graph, ego_state.stamp_ns, T)
    return ScoringContext(ego_state, GEOM, fc, LocalLanes.around(graph,
                                                                 np.array([ego_state.x_m, ego_state.y_m]), 150.0),
                          LaneSurface.from_lane_map(lane_map), route().points, [], backend, raster)


def test_lane_graph_derives_successors_and_neighbours_from_geometry():
    lanes = [Lane(1, [[0, 0], [50, 0]]), Lane(2, [[50.5, 0], [100, 0]]), Lane(3, [[0, 3.2], [100, 3.2]]),
             Lane(4, [[100, -3.2], [0, -3.2]]),  # opposite direction: never a neighbour
             Lane(5, [[50, 0], [50, -40]])]  # a right angle at lane 1's end: too sharp to continue it
    graph = LaneGraph(LaneMap(lanes=lanes))
    ids = [lane.lane_id for lane in graph.lanes]
    assert [ids[k] for k in graph.successors[ids.index(1)]] == [2]
    assert {side: ids[k] for side, k in graph.neighbours(ids.index(1), 20.0).items()} == {"left": 3}
    assert {side: ids[k] for side, k in graph.neighbours(ids.index(3), 70.0).items()} == {"right": 2}
    path = graph.path(ids.index(1), 10.0, 80.0)
    assert path[0].tolist() == [10.0, 0.0] and path[-1].tolist() == [100.0, 0.0]


def test_forecast_follows_a_curved_lane_and_pedestrians_go_straight():
    arc = np.array([[50 * math.sin(a), 50 - 50 * math.cos(a)] for a in np.linspace(0, math.pi / 2, 40)])
    graph = LaneGraph(LaneMap(lanes=[Lane(1, arc, 3.5)]))
    frame = objects(ObjectState(1, "car", 0.0, 0.3, 0.0, 4.5, 1.9, speed_mps=10.0),
                    ObjectState(2, "pedestrian", 0.0, 0.0, 0.0, 0.5, 0.5, speed_mps=1.0))
    fc = forecast(frame, graph, 0, T)
    radius = np.hypot(fc.boxes[0, :, 0], fc.boxes[0, :, 1] - 50.0)
    np.testing.assert_allclose(radius[4:], 50.0, atol=0.3)  # on the arc once the offset has settled
    assert fc.on_lane.tolist() == [True, False]
    np.testing.assert_allclose(fc.boxes[1, -1, :2], [6.0, 0.0], atol=1e-9)


def test_rear_end_by_a_faster_car_is_not_at_fault_but_driving_into_one_is():
    ego_state = ego(3.0)
    behind = objects(car(1, -6.0, 0.0, speed_mps=12.0))
    ctx = _context(ego_state, behind)
    trajs = np.stack([_straight(3.0), _straight(0.0)])  # both hit from behind
    assert no_at_fault_collision(_to_map(trajs, ctx), ctx, ScoreWeights()).tolist() == [1.0, 1.0]
    ahead = _context(ego_state, objects(car(2, 12.0, 0.0)))  # standing car ahead
    scores = score(np.stack([_straight(3.0), _straight(0.0)]), ahead, ScoreWeights())
    assert scores.terms["no_at_fault_collision"].tolist() == [0.0, 1.0]
    assert scores.admissible.tolist() == [False, True]


def test_drivable_area_and_driving_direction_terms():
    one_way = LaneMap(lanes=[Lane(1, [[-50, 0], [300, 0]], 3.5), Lane(2, [[300, 3.5], [-50, 3.5]], 3.5)])
    ctx = _context(ego(8.0), lane_map=one_way)
    trajs = np.stack([_straight(8.0), _straight(8.0, 3.5), _straight(8.0, -4.0)])
    scores = score(trajs, ctx, ScoreWeights())
    assert scores.terms["drivable_area"].tolist() == [1.0, 1.0, 0.0]
    assert scores.terms["driving_direction"].tolist() == [1.0, 0.0, 1.0]


def test_comfort_penalises_harsh_braking():
    ctx = _context(ego(10.0))
    harsh = _straight(10.0)
    harsh[:, 3] = np.maximum(0.0, 10.0 - 6.0 * T)
    assert comfort(np.stack([_straight(10.0), harsh]), ctx, ScoreWeights()).tolist()[0] == 1.0
    assert comfort(np.stack([_straight(10.0), harsh]), ctx, ScoreWeights()).tolist()[1] < 1.0


def test_learned_cost_prefers_the_proposal_through_low_cost():
    cfg = bev_preset("fast")
    stride = 4
    maps = np.zeros((12, cfg.height_px // stride, cfg.width_px // stride))
    cols = np.arange(maps.shape[2])
    y = (cfg.ego_col - (cols * stride + (stride - 1) / 2)) * cfg.resolution_m
    maps[:, :, y < 0.4] = 1.0  # costly right of the ego, cheap to its left
    ctx = _context(ego(8.0), backend=BackendOutput(_straight(8.0), maps, None, stride), raster=cfg)
    value = learned_cost(np.stack([_straight(8.0), _straight(8.0, 3.5)]), ctx, ScoreWeights())
    assert value[1] > 0.95 and value[0] < 0.5
    # the SVF prior lifts a proposal on the expert-like route
    svf = np.zeros((cfg.height_px // 2, cfg.width_px // 2))
    svf[:, : svf.shape[1] // 2] = 1.0  # left of y = 0.4 m
    ctx.backend = BackendOutput(_straight(8.0), np.zeros_like(maps), svf, stride, svf_stride_px=2)
    prior = learned_cost(np.stack([_straight(8.0), _straight(8.0, 3.5)]), ctx, ScoreWeights(svf_prior=0.5))
    assert prior[1] > prior[0]


CFG = bev_preset("fast")
POSE = EgoPose(0.0, 0.0, 0.0)
BEV = BevRasterizer(CFG).rasterize(BevScene(ego=EgoState(0, 0.0, 0.0, 0.0), lane_map=PreparedMap(road())))
STATES = np.array([10.0, 0, 1, 0, 0, 0, 60.0], dtype=np.float32)


@pytest.mark.parametrize("mode", ["hybrid", "rules"])
def test_pipeline_modes_publish_the_hybrid_choice(mode):
    pipeline = PlanningPipeline(ConstantVelocityBackend(), CFG, mode=mode)
    blocked = objects(car(7, 20.0, 0.0), car(8, 20.0, 3.5))
    result = pipeline.plan(BEV, STATES, POSE, 0, blocked, road(), route(), None)
    assert result.hybrid is not None and result.gate.ok and not result.safe_stop_used
    assert result.gate.reasons and "lead:" in result.gate.reasons[0]
    np.testing.assert_array_equal(result.trajectory_ego, result.hybrid.trajectory_ego)
    assert result.trajectory.xy_m[:, 0].max() < 20.0 - 2.25 - 3.0
    assert ("constant_velocity" in str(result.hybrid.labels)) is False
    assert ("vtt" in result.hybrid.labels) == (mode == "hybrid")
    assert "hybrid_scoring_ms" in result.timings_ms


def test_pipeline_default_mode_is_the_gate_and_rejects_unknown_modes():
    assert PlanningPipeline(ConstantVelocityBackend(), CFG).plan(BEV, STATES, POSE, 0).hybrid is None
    with pytest.raises(ValueError, match="mode"):
        PlanningPipeline(ConstantVelocityBackend(), CFG, mode="fancy")


def test_creeping_into_a_standing_car_is_at_fault_standing_still_is_not():
    ctx = _context(ego(0.4), objects(car(2, 7.5, 0.0)))  # its rear 1.45 m ahead of the ego's front bumper
    creep = _straight(0.4)
    stand = _straight(0.0)
    assert no_at_fault_collision(_to_map(np.stack([creep, stand]), ctx), ctx, ScoreWeights()).tolist() == [0.0, 1.0]


def _crossing_car(track_id: int, x_m: float, y0_m: float, speed_mps: float) -> ObjectState:
    """A car driving north (+y) across the east-west road, off every lane (forecast at constant velocity)."""
    return ObjectState(track_id, "car", x_m, y0_m, math.pi / 2, 4.5, 1.9, 1.5, speed_mps)


def test_a_faster_car_crossing_into_the_egos_side_is_at_fault_not_a_rear_end():
    # at first contact (t ~ 1.75 s) the crossing car's centre is behind the ego's centre and it is faster than
    # the ego: that used to pass as "hit from behind"; it is a side impact of a car going the other way
    ctx = _context(ego(5.0), objects(_crossing_car(1, 9.0, -20.0, 10.0)))
    trajs = np.stack([_straight(5.0), _straight(0.0)])
    assert no_at_fault_collision(_to_map(trajs, ctx), ctx, ScoreWeights()).tolist() == [0.0, 1.0]


def test_a_fast_crossing_car_between_two_waypoints_is_still_a_collision():
    # at 20 m/s it is 6 m short of the ego's path at t = 2.0 s and 4 m past it at 2.5 s: only between the
    # 0.5 s waypoints do the boxes overlap
    ctx = _context(ego(10.0), objects(_crossing_car(1, 23.9, -46.0, 20.0)))
    trajs = np.stack([_straight(10.0)])
    kin = _to_map(trajs, ctx)
    assert no_at_fault_collision(kin, ctx, ScoreWeights()).tolist() == [0.0]
    coarse = ScoreWeights(collision_substeps=1)
    assert no_at_fault_collision(kin, ctx, coarse).tolist() == [1.0]  # what the waypoints alone would say
