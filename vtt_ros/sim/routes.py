"""Ego route planning on a sumolib network, aimed at one scenario type. ROS-free."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.sim.net import is_vehicle_lane
from vtt_ros.sim.sumo_env import SimError

SCENARIO_TYPES = ("cruise", "car_following", "left_turn", "right_turn", "lane_change", "u_turn")
TURN_TYPES = {"l": "left_turn", "L": "left_turn", "r": "right_turn", "R": "right_turn", "t": "u_turn"}
TARGETS = ("left_turn", "right_turn", "u_turn", "lane_change", "straight")


@dataclass
class EgoPlan:
    """An ego route (SUMO edge ids) and how it departs; ``target`` is what it was planned for."""

    route_edges: list[str]
    depart_lane: str = "best"  # 'best' or a lane index as text
    target: str = "straight"


def drivable_edges(net: object) -> list[object]:
    """Normal edges that passenger cars may use, sorted by id (deterministic)."""
    edges = [e for e in net.getEdges() if e.getFunction() in ("", "normal")
             and any(is_vehicle_lane(lane) for lane in e.getLanes())]
    return sorted(edges, key=lambda e: e.getID())


def connection_direction(net: object, from_edge: str, to_edge: str) -> str:
    """SUMO direction of the connection between two edges ('s', 'l', 'r', 't', 'L', 'R'); SimError if none."""
    edge = net.getEdge(from_edge)
    for target, connections in edge.getOutgoing().items():
        if target.getID() == to_edge and connections:
            return connections[0].getDirection()
    raise SimError(f"route cannot be driven: no connection from edge '{from_edge}' to '{to_edge}'")


def check_route(net: object, route_edges: list[str]) -> list[str]:
    """Directions of every consecutive pair; raises SimError naming the first unknown or unconnected edge."""
    for edge_id in route_edges:
        if not net.hasEdge(edge_id):
            raise SimError(f"route cannot be driven: edge '{edge_id}' is not in the network")
    return [connection_direction(net, a, b) for a, b in zip(route_edges[:-1], route_edges[1:], strict=True)]


def _successors(edge: object) -> list[tuple[object, str]]:
    out = []
    for target, connections in sorted(edge.getOutgoing().items(), key=lambda kv: kv[0].getID()):
        if connections and target.getFunction() in ("", "normal") and any(
                is_vehicle_lane(c.getFromLane()) and is_vehicle_lane(c.getToLane()) for c in connections):
            out.append((target, connections[0].getDirection()))
    return out


def _walk(start: object, rng: np.random.Generator, want: str | None, min_length_m: float,
          max_edges: int = 8, want_within: int = 3) -> tuple[list[object], list[str]]:
    edges, dirs, length, done = [start], [], start.getLength(), want is None
    while len(edges) < max_edges and (length < min_length_m or not done):
        if not done and len(dirs) >= want_within:
            break
        options = _successors(edges[-1])
        if not options:
            break
        wanted = [o for o in options if TURN_TYPES.get(o[1]) == want and (o[1] != "t" or _wide_turnaround(
            edges[-1], o[0]))] if not done else []
        straight = [o for o in options if o[1] == "s"]
        non_uturn = [o for o in options if o[1] != "t"] or options
        if wanted:
            choice = wanted[int(rng.integers(len(wanted)))]
        elif straight and rng.random() < 0.7:
            choice = straight[0]
        else:
            choice = non_uturn[int(rng.integers(len(non_uturn)))]
        edges.append(choice[0])
        dirs.append(choice[1])
        length += choice[0].getLength()
        done = done or TURN_TYPES.get(choice[1]) == want
    return edges, dirs


def _wide_turnaround(edge: object, back: object, min_lanes: int = 2) -> bool:
    """A U-turn fits a kinematic bicycle (radius >= 5 m) only on roads with >= 2 lanes each way."""
    return min(len(edge.getLanes()), len(back.getLanes())) >= min_lanes


def plan_route(net: object, rng: np.random.Generator, target: str, min_length_m: float = 250.0,
               tries: int = 60) -> EgoPlan | None:
    """A route of at least ``min_length_m`` whose connections include ``target`` (None if the net has none).

    Targets: 'left_turn', 'right_turn', 'u_turn' (a turnaround between roads of >= 2 lanes each way, wide
    enough for the 5 m turning radius), 'lane_change' (departs on a lane
    that cannot take the first turn, so the ego must change lanes), 'straight' (no turns required).
    """
    edges = drivable_edges(net)
    if not edges:
        raise SimError("the network has no edge that passenger cars may use")
    want = {"straight": None, "lane_change": None}.get(target, target)
    for _ in range(tries):
        start = edges[int(rng.integers(len(edges)))]
        if target == "lane_change" and len(start.getLanes()) < 2:
            continue
        route, dirs = _walk(start, rng, want, min_length_m)
        if want is not None and want not in (TURN_TYPES.get(d) for d in dirs):
            continue
        if target == "straight" and any(d == "t" for d in dirs):
            continue
        if target == "lane_change":
            lane = _wrong_lane(route[0], route[1]) if len(route) > 1 else None
            if lane is None:
                continue
            return EgoPlan([e.getID() for e in route], str(lane), target)
        if sum(e.getLength() for e in route) >= 0.5 * min_length_m:
            return EgoPlan([e.getID() for e in route], "best", target)
    return None


def _wrong_lane(edge: object, next_edge: object) -> int | None:
    """Index of a lane of ``edge`` with no connection to ``next_edge`` (forces a lane change), if any."""
    connected = {c.getFromLane().getIndex() for c in edge.getOutgoing().get(next_edge, [])}
    candidates = [lane.getIndex() for lane in edge.getLanes()
                  if is_vehicle_lane(lane) and lane.getIndex() not in connected]
    if not connected or not candidates:
        return None
    farthest = max(candidates, key=lambda i: min(abs(i - j) for j in connected))
    return farthest


def route_polyline(net: object, route_edges: list[str], spacing_m: float = 2.0) -> np.ndarray:
    """Centerline points [N, 2] m along the route, at most ``spacing_m`` apart: one lane per edge plus the
    junction-internal lanes between edges (so the polyline is continuous)."""
    points: list[np.ndarray] = []
    for i, edge_id in enumerate(route_edges):
        edge = net.getEdge(edge_id)
        next_edge = net.getEdge(route_edges[i + 1]) if i + 1 < len(route_edges) else None
        connections = edge.getOutgoing().get(next_edge, []) if next_edge is not None else []
        lane = connections[0].getFromLane() if connections else edge.getLanes()[0]
        points.append(np.asarray(lane.getShape(), dtype=float)[:, :2])
        if connections:
            points += _internal_chain(net, connections[0].getViaLaneID())
    xy = np.vstack(points)
    keep = np.concatenate([[True], np.hypot(*np.diff(xy, axis=0).T) > 0.05])
    return densify(xy[keep], spacing_m)


def _internal_chain(net: object, via_lane_id: str, max_depth: int = 4) -> list[np.ndarray]:
    shapes = []
    while via_lane_id and len(shapes) < max_depth:
        try:
            lane = net.getLane(via_lane_id)
        except KeyError:
            break
        shapes.append(np.asarray(lane.getShape(), dtype=float)[:, :2])
        onward = [c for c in lane.getOutgoing() if c.getToLane().getEdge().getFunction() == "internal"]
        via_lane_id = onward[0].getToLane().getID() if onward else ""
    return shapes


def densify(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Insert points so that consecutive points of polyline ``xy`` [N, 2] are at most ``spacing_m`` apart."""
    pieces = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        count = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing_m)))
        pieces.append(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    return np.vstack(pieces)
