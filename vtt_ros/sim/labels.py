"""Scenario labels of one expert log from the connections it drove and the events it saw. ROS-free.

Types (``vtt_ros.sim.routes.SCENARIO_TYPES``): ``left_turn`` / ``right_turn`` / ``u_turn`` when the ego
drove through such a connection, ``lane_change`` when its lane index changed on one edge, ``car_following``
when a leader stayed within ``follow_gap_m`` while moving for ``min_follow_s``, ``cruise`` when it drove above
``cruise_speed_mps`` with no leader within ``free_gap_m`` for ``min_cruise_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.sim.routes import SCENARIO_TYPES, TURN_TYPES, connection_direction


@dataclass
class LabelThresholds:
    """Event thresholds (seconds, metres, m/s)."""

    follow_gap_m: float = 30.0
    min_follow_s: float = 3.0
    free_gap_m: float = 50.0
    cruise_speed_mps: float = 5.0
    min_cruise_s: float = 5.0
    moving_speed_mps: float = 1.0


def split_lane(lane_id: str) -> tuple[str, int]:
    """SUMO lane id 'edge_2' -> ('edge', 2); internal lanes (':...') and '' -> ('', -1)."""
    if not lane_id or lane_id.startswith(":"):
        return "", -1
    edge, _, index = lane_id.rpartition("_")
    return edge, int(index) if index.isdigit() else -1


def visited_edges(lane_ids: list[str]) -> list[str]:
    """Normal edges in the order the ego drove them (consecutive duplicates removed)."""
    edges: list[str] = []
    for lane_id in lane_ids:
        edge, _ = split_lane(lane_id)
        if edge and (not edges or edges[-1] != edge):
            edges.append(edge)
    return edges


def lane_change_count(lane_ids: list[str]) -> int:
    """Number of lane-index changes while staying on the same normal edge."""
    count, last = 0, ("", -1)
    for lane_id in lane_ids:
        edge, index = split_lane(lane_id)
        if not edge:
            continue
        if edge == last[0] and index != last[1]:
            count += 1
        last = (edge, index)
    return count


def label_scenarios(net: object, lane_ids: list[str], speed_mps: np.ndarray, leader_gap_m: np.ndarray,
                    dt_s: float, thresholds: LabelThresholds | None = None) -> list[str]:
    """Scenario types of one log, in ``SCENARIO_TYPES`` order.

    ``lane_ids`` [T] are the ego's SUMO lanes per step, ``speed_mps`` [T] its speed, ``leader_gap_m`` [T]
    the gap to its leader (inf when none).
    """
    th = thresholds or LabelThresholds()
    found: set[str] = set()
    edges = visited_edges(lane_ids)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        kind = TURN_TYPES.get(connection_direction(net, a, b))
        if kind:
            found.add(kind)
    if lane_change_count(lane_ids) > 0:
        found.add("lane_change")
    speed, gap = np.asarray(speed_mps, float), np.asarray(leader_gap_m, float)
    following = (gap < th.follow_gap_m) & (speed > th.moving_speed_mps)
    if following.sum() * dt_s >= th.min_follow_s:
        found.add("car_following")
    free = (gap >= th.free_gap_m) & (speed > th.cruise_speed_mps)
    if free.sum() * dt_s >= th.min_cruise_s:
        found.add("cruise")
    return [name for name in SCENARIO_TYPES if name in found]
