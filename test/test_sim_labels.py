"""Scenario labelling on crafted routes driven in SUMO, plus route validation errors."""

import numpy as np
import pytest

from vtt_ros.sim.demand import generate_trips, write_vehicle_types
from vtt_ros.sim.episode import drive_ego, episode_labels
from vtt_ros.sim.labels import label_scenarios, lane_change_count, visited_edges
from vtt_ros.sim.net import NetSpec, generate_net, read_net
from vtt_ros.sim.routes import EgoPlan, check_route, connection_direction, plan_route
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.sim.world import SumoWorld, WorldSpec

DT = 0.1


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """3x3 signalised grid, 2 lanes per direction, turnarounds everywhere, light background traffic."""
    root = tmp_path_factory.mktemp("labels")
    generate_net(NetSpec(junctions_per_side=3, lanes_per_direction=2, block_x_m=120.0, block_y_m=120.0,
                         turnarounds="all", signalised_fraction=1.0, seed=1), root / "net.net.xml")
    write_vehicle_types(root / "vtypes.add.xml")
    generate_trips(root / "net.net.xml", root / "bg.rou.xml", root / "vtypes.add.xml", seed=1, end_s=1200,
                   period_s=6.0)
    spec = WorldSpec(net_file="net.net.xml", route_files=["vtypes.add.xml", "bg.rou.xml"], seed=1)
    net = read_net(root / "net.net.xml")
    with SumoWorld(spec, base_dir=root) as running:
        running.advance(10.0)
        yield running, net


def _drive(world, plan):
    running, net = world
    episode = drive_ego(running, plan, max_duration_s=80.0)
    assert episode.end_reason == "arrived"
    return episode_labels(episode, net, DT), episode


def test_crafted_directions_are_what_the_grid_says(world):
    _, net = world
    assert connection_direction(net, "A0B0", "B0B1") == "l"  # east then north
    assert connection_direction(net, "A1B1", "B1B0") == "r"  # east then south
    assert connection_direction(net, "A1B1", "B1A1") == "t"
    assert connection_direction(net, "A1B1", "B1C1") == "s"


def test_left_turn_is_labelled(world):
    labels, _ = _drive(world, EgoPlan(["A0B0", "B0B1"], "best", "left_turn"))
    assert "left_turn" in labels and "right_turn" not in labels and "u_turn" not in labels


def test_right_turn_is_labelled(world):
    labels, _ = _drive(world, EgoPlan(["A1B1", "B1B0"], "best", "right_turn"))
    assert "right_turn" in labels and "left_turn" not in labels and "u_turn" not in labels


def test_u_turn_is_labelled(world):
    labels, _ = _drive(world, EgoPlan(["A1B1", "B1A1"], "best", "u_turn"))
    assert "u_turn" in labels and "left_turn" not in labels


def test_straight_route_has_no_turn_label(world):
    labels, _ = _drive(world, EgoPlan(["A1B1", "B1C1"], "best", "straight"))
    assert not {"left_turn", "right_turn", "u_turn"} & set(labels)


def test_forced_lane_change_is_labelled_and_continuous(world):
    # the left turn A0B0 -> B0B1 leaves from lane 1 only; departing on lane 0 forces a lane change
    labels, episode = _drive(world, EgoPlan(["A0B0", "B0B1"], "0", "lane_change"))
    assert "lane_change" in labels and "left_turn" in labels
    steps = np.hypot(np.diff([r.ego_x_m for r in episode.records]), np.diff([r.ego_y_m for r in episode.records]))
    assert steps.max() < 2.5  # sublane model: lateral motion is continuous, no jump to the next lane


def test_unconnected_route_is_a_clear_error(world):
    running, net = world
    with pytest.raises(SimError, match="route cannot be driven"):
        check_route(net, ["A0B0", "C2C1"])
    with pytest.raises(SimError, match="not in the network"):
        check_route(net, ["A0B0", "nowhere"])
    with pytest.raises(SimError, match="cannot"):
        running.add_ego(["A0B0", "C2C1"])
    assert not running.ego_present()


def test_planner_finds_each_target(world):
    _, net = world
    rng = np.random.default_rng(0)
    for target in ("left_turn", "right_turn", "u_turn", "lane_change", "straight"):
        plan = plan_route(net, rng, target)
        assert plan is not None, target
        directions = check_route(net, plan.route_edges)
        if target in ("left_turn", "right_turn"):
            assert target[0] in {d.lower() for d in directions}
        if target == "u_turn":
            assert "t" in directions
        if target == "lane_change":
            assert plan.depart_lane != "best"


def test_event_labels_from_synthetic_samples():
    class NoNet:
        pass

    lanes = ["a_0"] * 50 + ["a_1"] * 50
    speed = np.full(100, 8.0)
    assert lane_change_count(lanes) == 1
    assert visited_edges(lanes + [":j_0_0", "b_0"]) == ["a", "b"]
    near = np.full(100, 15.0)
    assert label_scenarios(NoNet(), lanes, speed, near, DT) == ["car_following", "lane_change"]
    free = np.full(100, np.inf)
    assert label_scenarios(NoNet(), ["a_0"] * 100, speed, free, DT) == ["cruise"]
    assert label_scenarios(NoNet(), ["a_0"] * 100, np.zeros(100), near, DT) == []
