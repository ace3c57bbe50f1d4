"""Hybrid planner end to end on synthetic roads with known geometry (ROS-free, fast)."""

from __future__ import annotations

import numpy as np
from hybrid_scenes import LIMIT_MPS, STOP_X_M, car, ego, lights, objects, road, route

from vtt_ros.planning.backends import BackendOutput
from vtt_ros.planning.hybrid import HybridConfig, HybridPlanner
from vtt_ros.scene import EgoState, LightState, VehicleGeometry

GEOM = VehicleGeometry()
FRONT_M = GEOM.length_m - GEOM.rear_overhang_m


def _front_x(traj: np.ndarray) -> np.ndarray:
    return traj[:, 0] + FRONT_M * np.cos(traj[:, 2])


def test_free_road_reaches_the_limit_in_the_ego_lane():
    plan = HybridPlanner().plan(ego(12.0), road(), route())
    assert plan.stop_reason is None and not plan.fallback
    assert plan.trajectory_ego[:, 3].max() >= 0.9 * LIMIT_MPS
    assert plan.trajectory_ego[:, 3].max() <= LIMIT_MPS + 0.1
    assert np.abs(plan.trajectory_ego[:, 1]).max() < 0.05  # stays on the lane centre
    assert plan.label.startswith("lane 1 ego +0.0m")


def test_stopped_car_ahead_the_plan_stops_behind_it():
    blocked = objects(car(7, 25.0, 0.0), car(8, 25.0, 3.5))  # both lanes blocked
    plan = HybridPlanner().plan(ego(8.0), road(), route(), blocked)
    assert not plan.fallback and plan.stop_reason is not None and "lead:" in plan.stop_reason
    rear_of_car = 25.0 - 4.5 / 2
    assert _front_x(plan.trajectory_ego).max() < rear_of_car
    assert plan.trajectory_ego[-1, 3] < 0.5
    assert plan.scores["no_at_fault_collision"][plan.index] == 1.0


def test_stopped_car_in_the_ego_lane_is_passed_in_the_free_neighbour_lane():
    plan = HybridPlanner().plan(ego(8.0), road(), route(), objects(car(7, 30.0, 0.0)))
    assert plan.stop_reason is None
    assert plan.trajectory_ego[-1, 1] > 2.5  # in lane 2
    assert plan.trajectory_ego[-1, 3] > 5.0


def test_approach_from_behind_is_not_the_ego_s_fault():
    # ego standing at a red light, a car closing from behind at 10 m/s: every slow proposal is hit, none at fault
    fast_behind = objects(car(3, -8.0, 0.0, speed_mps=10.0))
    plan = HybridPlanner().plan(ego(0.0, x_m=STOP_X_M - FRONT_M - 1.0), road(stop_lines=True), route(),
                                fast_behind, lights(LightState.RED))
    stop = plan.labels.index("stop")
    assert plan.scores["no_at_fault_collision"][stop] == 1.0
    assert not plan.fallback
    assert plan.trajectory_ego[:, 0].max() < 1.5  # still waiting at the line


def test_red_light_stops_before_the_line():
    plan = HybridPlanner().plan(ego(10.0), road(stop_lines=True), route(), None, lights(LightState.RED))
    assert _front_x(plan.trajectory_ego).max() < STOP_X_M
    assert plan.trajectory_ego[-1, 3] < 3.0 and np.all(np.diff(plan.trajectory_ego[:, 3]) <= 1e-6)
    full = plan.labels.index("lane 1 ego +0.0m 100%")
    assert plan.scores["red_light"][plan.index] == 1.0
    # the green-light run of the same proposal would drive through: it is rejected only while red
    green = HybridPlanner().plan(ego(10.0), road(stop_lines=True), route(), None, lights(LightState.GREEN))
    assert _front_x(green.candidates[full]).max() > STOP_X_M and green.stop_reason is None


def test_car_in_the_next_lane_does_not_slow_the_ego():
    beside = objects(car(5, 8.0, 3.5, speed_mps=10.0), car(6, -5.0, 3.5, speed_mps=12.0))
    plan = HybridPlanner().plan(ego(12.0), road(), route(), beside)
    assert plan.stop_reason is None and not plan.fallback
    assert plan.trajectory_ego[:, 3].min() >= 11.5
    assert abs(plan.trajectory_ego[-1, 1]) < 0.6


def test_blocked_lane_that_clears_drives_on_next_frame():
    planner = HybridPlanner()
    blocked = objects(car(7, 9.0, 0.0), car(8, 9.0, 3.5))
    first = planner.plan(ego(0.0), road(), route(), blocked)
    assert first.trajectory_ego[:, 0].max() < 1.0  # waits
    second = planner.plan(ego(0.0, stamp_ns=500_000_000), road(), route(), objects(stamp_ns=500_000_000))
    assert second.stop_reason is None and second.trajectory_ego[-1, 3] > 3.0
    assert second.trajectory_ego[-1, 0] > 10.0


def test_no_admissible_proposal_falls_back_to_a_stop_with_a_reason():
    # a car coming head-on in the ego lane and one in the neighbour lane: everything collides
    head_on = objects(car(1, 25.0, 0.0, 12.0, np.pi), car(2, 25.0, 3.5, 12.0, np.pi))
    plan = HybridPlanner().plan(ego(10.0), road(), route(), head_on)
    assert plan.fallback and plan.stop_reason.startswith("no admissible proposal") and "collision" in plan.stop_reason
    assert plan.label in ("stop", "stop_hard")


def test_proposals_are_trackable_by_the_bicycle():
    plan = HybridPlanner().plan(ego(10.0), road(), route(), objects(car(7, 30.0, 0.0)))
    traj = plan.candidates
    v = np.concatenate([np.full((len(traj), 1), 10.0), traj[..., 3]], axis=1)
    assert np.abs(np.diff(v, axis=1) / 0.5).max() <= 4.0 + 1e-6
    xy = np.concatenate([np.zeros((len(traj), 1, 2)), traj[..., :2]], axis=1)
    step = np.linalg.norm(np.diff(xy, axis=1), axis=2)
    dyaw = np.abs(np.diff(np.concatenate([np.zeros((len(traj), 1)), traj[..., 2]], axis=1), axis=1))
    moving = step > 0.5
    assert (dyaw[moving] / step[moving]).max() <= 0.2 + 1e-3
    assert traj.shape[1:] == (12, 4)


def _cost_maps_with_a_wall_on_the_centre(bev_cfg):
    """Cost 1 on the coarse cells right of y = 0.4 m from 8 m ahead (the ego lane), 0 elsewhere (stride 4: the
    cells are 3.2 m wide and the one left of the ego spans y = 0.4 .. 3.6 m)."""
    stride = 4
    h, w = bev_cfg.height_px // stride, bev_cfg.width_px // stride
    rows, cols = np.mgrid[0:h, 0:w]
    y = (bev_cfg.ego_col - (cols * stride + (stride - 1) / 2)) * bev_cfg.resolution_m
    x = (bev_cfg.ego_row - (rows * stride + (stride - 1) / 2)) * bev_cfg.resolution_m
    wall = ((y < 0.4) & (x > 8.0)).astype(np.float64)
    return np.repeat(wall[None], 12, axis=0), stride


def test_hybrid_follows_the_low_learned_cost_and_rules_ignores_it():
    from vtt_ros.bev import bev_preset

    bev_cfg = bev_preset("fast")
    maps, stride = _cost_maps_with_a_wall_on_the_centre(bev_cfg)
    t = 0.5 * np.arange(1, 13)
    vtt = np.stack([10 * t, 0 * t, 0 * t, 10 + 0 * t], axis=1)
    out = BackendOutput(vtt, maps, None, stride)
    hybrid = HybridPlanner(raster=bev_cfg).plan(ego(10.0), road(), route(), None, None, out)
    rules = HybridPlanner(HybridConfig(mode="rules"), raster=bev_cfg).plan(ego(10.0), road(), route(), None, None,
                                                                            out)
    assert "learned_cost" in hybrid.scores and "learned_cost" not in rules.scores
    assert "vtt" in hybrid.labels and "vtt" not in rules.labels
    assert abs(rules.trajectory_ego[-1, 1]) < 0.1  # lane centre
    assert hybrid.trajectory_ego[-1, 1] > 2.5  # into the free lane
    centre = hybrid.labels.index("lane 1 ego +0.0m 100%")
    assert hybrid.scores["learned_cost"][hybrid.index] > hybrid.scores["learned_cost"][centre]


def test_same_input_twice_gives_identical_output():
    scene = (road(stop_lines=True), route(), objects(car(7, 30.0, 0.0, 4.0), car(8, 10.0, 3.5, 9.0)),
             lights(LightState.YELLOW))
    plans = []
    for _ in range(2):
        planner = HybridPlanner()
        plans.append([planner.plan(ego(9.0, stamp_ns=k * 500_000_000, x_m=4.5 * k), *scene) for k in range(3)])
    for a, b in zip(plans[0], plans[1], strict=True):
        np.testing.assert_array_equal(a.candidates, b.candidates)
        np.testing.assert_array_equal(a.total, b.total)
        assert a.index == b.index and a.labels == b.labels and a.stop_reason == b.stop_reason
        for name in a.scores:
            np.testing.assert_array_equal(a.scores[name], b.scores[name])


def test_an_ego_partly_off_the_lane_drives_back_instead_of_stopping():
    # 1.2 m right of a 3.5 m lane's centre: the right corners are off the road now; returning is admissible
    plan = HybridPlanner().plan(EgoState(0, 0.0, -1.2, 0.0, 10.0), road(lanes=1), route())
    assert not plan.fallback and plan.stop_reason is None
    assert plan.trajectory_ego[-1, 1] > 0.7 and plan.trajectory_ego[-1, 3] > 9.0


def _step(state: EgoState, traj_ego: np.ndarray, dt_ns: int) -> EgoState:
    """Ideal tracking: the ego lands on the plan's first waypoint (0.5 s later)."""
    x, y, yaw, v = traj_ego[0]
    c, s = np.cos(state.yaw_rad), np.sin(state.yaw_rad)
    return EgoState(state.stamp_ns + dt_ns, state.x_m + c * x - s * y, state.y_m + s * x + c * y,
                    state.yaw_rad + yaw, v)


def test_closed_loop_red_then_green_with_a_slow_leader_in_the_next_lane():
    planner, state = HybridPlanner(), ego(10.0)
    lane_map, dt_ns = road(stop_lines=True), 500_000_000
    stopped_at_red, speeds = False, []
    for k in range(40):
        t_s = k * 0.5
        light = lights(LightState.RED if t_s < 8.0 else LightState.GREEN, stamp_ns=state.stamp_ns)
        slow = objects(car(9, 20.0 + 5.0 * t_s, 3.5, speed_mps=5.0), stamp_ns=state.stamp_ns)
        plan = planner.plan(state, lane_map, route(), slow, light)
        assert not plan.fallback
        if t_s < 8.0:
            assert state.x_m + FRONT_M < STOP_X_M  # never over the red line
        stopped_at_red |= t_s < 8.0 and state.speed_mps < 0.5
        state = _step(state, plan.trajectory_ego, dt_ns)
        speeds.append(state.speed_mps)
    assert stopped_at_red
    assert state.x_m > STOP_X_M + 40.0 and max(speeds[-6:]) >= 0.9 * LIMIT_MPS  # drove on after green
    assert abs(state.y_m) < 0.3  # back in / still in its lane


def test_without_a_map_it_drives_straight_and_still_stops_for_a_car():
    from vtt_ros.scene import LaneMap

    free = HybridPlanner().plan(ego(8.0), None, None, None, None)
    assert free.stop_reason is None and np.abs(free.trajectory_ego[:, 1]).max() < 1e-6
    assert free.trajectory_ego[-1, 3] > 8.0
    nan_vtt = BackendOutput(np.full((12, 4), np.nan))
    blocked = HybridPlanner().plan(ego(8.0), LaneMap(), None, objects(car(1, 20.0, 0.0)), None, nan_vtt)
    assert "vtt" not in blocked.labels  # a non-finite learned plan is no proposal
    assert not blocked.fallback and _front_x(blocked.trajectory_ego).max() < 20.0 - 2.25
