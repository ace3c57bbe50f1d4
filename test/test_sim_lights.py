"""Which tls link a stop line reports: the ego's route movement, in world-sim also once the ego is in the junction."""

from __future__ import annotations

import numpy as np

from vtt_ros.scene import LightState
from vtt_ros.sim.episode import LightLink, _lights_frame
from vtt_ros.sim.world import StepRecord

# a right-lane stop line with a right turn (link 3, on its green arrow) and straight on (link 4, red)
LINK = LightLink(32, "B0", 4, {"B0B1": 3, "B0A0": 4}, np.array([133.3, 4.8]), "C0B0")
ROUTE_NEXT = {"C0B0": "B0B1", "B0B1": "B1B2"}  # the ego turns right at B0


def _record(ego_lane: str) -> StepRecord:
    return StepRecord(11.0, 136.7, 4.8, np.pi, 9.0, ego_lane, np.inf, np.zeros((0, 7)), [], {"B0": "GGgGrrrrrr"})


def _state(ego_lane: str, route_links: bool) -> LightState:
    frame = _lights_frame(0, _record(ego_lane), np.array([136.7, 4.8]), [LINK], ROUTE_NEXT, 60.0, route_links)
    return frame.lights[0].state


def test_on_the_stop_lines_edge_the_route_movement_is_reported_either_way():
    assert _state("C0B0_0", route_links=False) == LightState.GREEN
    assert _state("C0B0_0", route_links=True) == LightState.GREEN


def test_in_the_junction_world_sim_keeps_the_route_movement_and_logs_fall_back_to_straight():
    assert _state(":B0_3_0", route_links=True) == LightState.GREEN  # the green arrow the ego turns on
    assert _state(":B0_3_0", route_links=False) == LightState.RED  # the recorded logs' rule (see _lights_frame)


def test_a_stop_line_off_the_route_reports_its_straight_link():
    other = LightLink(40, "B0", 4, {"B0B1": 3, "B0A0": 4}, np.array([133.3, 4.8]), "A0B0")  # not a route edge
    frame = _lights_frame(0, _record(":B0_3_0"), np.array([136.7, 4.8]), [other], ROUTE_NEXT, 60.0, True)
    assert frame.lights[0].state == LightState.RED
