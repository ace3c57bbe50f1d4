"""The U-turn width rule of the route planner (vtt_ros.sim.routes)."""

import numpy as np

from vtt_ros.sim.net import NetSpec, generate_net, read_net
from vtt_ros.sim.routes import check_route, plan_route


def test_no_u_turn_plans_on_single_lane_roads(tmp_path):
    narrow = read_net(generate_net(NetSpec(lanes_per_direction=1, turnarounds="all"), tmp_path / "one.net.xml"))
    wide = read_net(generate_net(NetSpec(lanes_per_direction=2, turnarounds="all"), tmp_path / "two.net.xml"))
    assert plan_route(narrow, np.random.default_rng(0), "u_turn") is None
    plan = plan_route(wide, np.random.default_rng(0), "u_turn")
    assert plan is not None and "t" in check_route(wide, plan.route_edges)


