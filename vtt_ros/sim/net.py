"""SUMO road networks: generate them with ``netgenerate`` and convert them into :class:`vtt_ros.scene.LaneMap`.

ROS-free. Geometry is in SUMO's network coordinates (metres, x east, y north), which become the ``map`` frame.
Turn geometry matters for the expert: ``--junctions.internal-link-detail`` and a large
``--default.junctions.radius`` give smooth junction lanes whose curvature the kinematic bicycle can follow.
"""

from __future__ import annotations

import hashlib
import logging
import subprocess
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vtt_ros.geometry import segments_cross
from vtt_ros.scene import Lane, LaneMap, Polygon, Polyline, StopLine
from vtt_ros.sim.sumo_env import SimError, strip_generation_date, sumo_binary, sumo_home

LAYOUTS = ("grid", "spider", "rand")
# vehicle classes that drive on the road surface (a lane allowing any of them is part of the carriageway);
# sidewalks (pedestrian), rails, ships and aircraft are not
ROAD_CLASSES = frozenset({"passenger", "private", "taxi", "bus", "coach", "delivery", "truck", "trailer",
                          "emergency", "authority", "army", "vip", "hov", "custom1", "custom2", "motorcycle",
                          "moped", "evehicle", "bicycle", "scooter"})
_LOG = logging.getLogger(__name__)


@dataclass
class NetSpec:
    """Parameters of one generated network (all lengths in metres, speeds in m/s)."""

    layout: str = "grid"  # grid | spider | rand
    seed: int = 0
    junctions_per_side: int = 3  # grid: junctions per direction; spider: arms / 2; rand: iterations / 10
    block_x_m: float = 120.0
    block_y_m: float = 120.0
    lanes_per_direction: int = 2
    random_lane_number: bool = False  # draw each edge's lane count from [1, lanes_per_direction]
    speed_limit_mps: float = 13.89
    junction_radius_m: float = 10.0
    signalised_fraction: float = 1.0  # share of junctions with traffic lights, the rest are priority junctions
    turnarounds: str = "unsignalised"  # all | unsignalised | none
    internal_link_detail: int = 20
    sidewalks_and_crossings: bool = False
    mixed_speed_limits: bool = False  # each street gets 0.6 / 0.8 / 1.0 / 1.2 x speed_limit_mps (8.3..19.4 m/s)
    irregular: bool = False  # rand: junctions placed freely (no --rand.grid), streets at any angle >= 60 deg

    def netgenerate_args(self) -> list[str]:
        """Layout-specific netgenerate arguments (without output / tls selection)."""
        if self.layout == "grid":
            return ["--grid", "--grid.x-number", str(self.junctions_per_side),
                    "--grid.y-number", str(self.junctions_per_side),
                    "--grid.x-length", f"{self.block_x_m:.1f}", "--grid.y-length", f"{self.block_y_m:.1f}"]
        if self.layout == "spider":
            return ["--spider", "--spider.arm-number", str(max(3, 2 * self.junctions_per_side)),
                    "--spider.circle-number", str(max(2, self.junctions_per_side - 1)),
                    "--spider.space-radius", f"{self.block_x_m:.1f}", "--spider.omit-center"]
        if self.layout == "rand":
            return ["--rand", "--rand.iterations", str(10 * self.junctions_per_side),
                    "--rand.min-distance", f"{min(self.block_x_m, self.block_y_m):.1f}",
                    "--rand.max-distance", f"{max(self.block_x_m, self.block_y_m) * 1.5:.1f}",
                    "--rand.min-angle", "60", *([] if self.irregular else ["--rand.grid"])]
        raise SimError(f"unknown net layout '{self.layout}' (expected one of {LAYOUTS})")


def sample_net_spec(rng: np.random.Generator, layout: str | None = None) -> NetSpec:
    """A random but drivable network spec: 1-3 lanes, 80-200 m blocks, 8.3-16.7 m/s, mixed junction control."""
    lanes = int(rng.choice([1, 2, 3], p=[0.2, 0.45, 0.35]))  # lane changes and U-turns need >= 2 lanes
    spec = NetSpec(
        layout=layout or str(rng.choice(LAYOUTS, p=[0.6, 0.2, 0.2])),
        seed=int(rng.integers(0, 2**31 - 1)),
        junctions_per_side=int(rng.integers(3, 5)),
        block_x_m=float(rng.uniform(80.0, 200.0)),
        block_y_m=float(rng.uniform(80.0, 200.0)),
        lanes_per_direction=lanes,
        random_lane_number=bool(lanes > 1 and rng.random() < 0.4),
        speed_limit_mps=float(rng.choice([8.33, 11.11, 13.89, 16.67])),
        junction_radius_m=float(rng.uniform(9.0, 14.0)),
        signalised_fraction=float(rng.choice([0.0, 0.5, 0.8, 1.0])),
        turnarounds=str(rng.choice(["all", "unsignalised", "none"], p=[0.3, 0.5, 0.2])),
        mixed_speed_limits=bool(rng.random() < 0.5),
    )
    spec.irregular = bool(spec.layout == "rand" and rng.random() < 0.7)  # drawn last: earlier draws unchanged
    return spec


def generate_net(spec: NetSpec, out_path: Path) -> Path:
    """Run netgenerate for ``spec`` and write ``out_path`` (a ``.net.xml``). Deterministic for a given spec."""
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    base = [sumo_binary("netgenerate"), *spec.netgenerate_args(), "--seed", str(spec.seed),
            "-L", str(spec.lanes_per_direction), "-S", f"{spec.speed_limit_mps:.2f}",
            "--default.junctions.radius", f"{spec.junction_radius_m:.1f}",
            "--junctions.internal-link-detail", str(spec.internal_link_detail),
            "--junctions.limit-turn-speed", "3.0", "-j", "traffic_light", "--no-warnings"]
    if spec.random_lane_number:
        base.append("--random-lanenumber")
    if spec.turnarounds == "none":
        base.append("--no-turnarounds")
    elif spec.turnarounds == "unsignalised":
        base.append("--no-turnarounds.tls")
    _run_tool([*base, "-o", str(out_path)], "netgenerate")
    unset = _unsignalised_nodes(out_path, spec)
    if unset:
        _run_tool([*base, "--tls.unset", ",".join(unset), "-o", str(out_path)], "netgenerate")
    if spec.mixed_speed_limits:
        _patch_speed_limits(out_path, spec)
    if spec.sidewalks_and_crossings:
        # every street gets sidewalks (netconvert's guess skips streets faster than 13.89 m/s by default: a net
        # of fast streets then had no walkable edge at all)
        _run_tool([sumo_binary("netconvert"), "-s", str(out_path), "--sidewalks.guess", "--crossings.guess",
                   "--sidewalks.guess.max-speed", "40",
                   "--junctions.internal-link-detail", str(spec.internal_link_detail), "--no-warnings",
                   "-o", str(out_path)], "netconvert")
    strip_generation_date(out_path)
    return out_path


def _patch_speed_limits(net_path: Path, spec: NetSpec) -> None:
    """Give every street (both directions alike) its own speed limit by patching the net with netconvert."""
    import sumolib

    net = sumolib.net.readNet(str(net_path))
    rng = np.random.default_rng(spec.seed + 1)
    speed_by_street: dict[tuple[str, str], float] = {}
    lines = ["<edges>"]
    for edge in sorted(net.getEdges(), key=lambda e: e.getID()):
        street = tuple(sorted((edge.getFromNode().getID(), edge.getToNode().getID())))
        if street not in speed_by_street:
            factor = float(rng.choice([0.6, 0.8, 1.0, 1.2]))
            speed_by_street[street] = float(np.clip(factor * spec.speed_limit_mps, 8.33, 19.44))
        lines.append(f'  <edge id="{edge.getID()}" speed="{speed_by_street[street]:.2f}"/>')
    patch = net_path.with_suffix(".speeds.edg.xml")
    patch.write_text("\n".join([*lines, "</edges>", ""]))
    try:
        _run_tool([sumo_binary("netconvert"), "-s", str(net_path), "-e", str(patch),
                   "--junctions.internal-link-detail", str(spec.internal_link_detail),
                   "--junctions.limit-turn-speed", "3.0", "--no-warnings", "-o", str(net_path)], "netconvert")
    finally:
        patch.unlink(missing_ok=True)


def _unsignalised_nodes(net_path: Path, spec: NetSpec) -> list[str]:
    import sumolib

    net = sumolib.net.readNet(str(net_path))
    node_ids = sorted(node.getID() for node in net.getNodes() if node.getType() == "traffic_light")
    rng = np.random.default_rng(spec.seed)
    keep = rng.random(len(node_ids)) < spec.signalised_fraction
    return [node_id for node_id, signalised in zip(node_ids, keep, strict=True) if not signalised]


def _run_tool(cmd: list[str], name: str) -> None:
    sumo_home()
    result = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise SimError(f"{name} failed ({result.returncode}): {result.stderr.strip()[-800:]}")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file (to tie a log to the exact network it was recorded on)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_net(net_path: Path) -> object:
    """Load a ``.net.xml`` with sumolib (internal lanes included); clear SimError when missing or invalid."""
    net_path = Path(net_path)
    if not net_path.is_file():
        raise SimError(f"network file not found: {net_path}")
    sumo_home()
    import sumolib

    try:
        return sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
    except Exception as err:  # sumolib raises bare SAX / parse errors
        raise SimError(f"cannot read network {net_path}: {err}") from err


@dataclass
class MapIndex:
    """Ids that tie a converted LaneMap back to the SUMO network."""

    lane_id_by_sumo: dict[str, int] = field(default_factory=dict)
    stop_line_by_lane: dict[str, int] = field(default_factory=dict)  # controlled SUMO lane id -> stop line id
    # road-surface lanes closed to passenger cars (bus, bicycle, taxi-only ...): SUMO lane id -> allowed classes.
    # They are in the drivable area and the boundaries, never in ``LaneMap.lanes`` (what planners route on).
    restricted_lanes: dict[str, list[str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # what the conversion skipped or repaired, one line each

    def warning_summary(self) -> str:
        """One line with the number of warnings of each kind (the text before the first ':'), '' when none."""
        counts: dict[str, int] = {}
        for text in self.warnings:
            kind = text.split(":")[0]
            counts[kind] = counts.get(kind, 0) + 1
        return "; ".join(f"{count} x {kind}" for kind, count in sorted(counts.items()))


def is_vehicle_lane(lane: object) -> bool:
    """True for lanes that passenger cars may use."""
    return bool(lane.allows("passenger"))


def is_road_lane(lane: object) -> bool:
    """True for lanes of the road surface: any road vehicle class may use them (bus, bicycle lanes included)."""
    return bool(ROAD_CLASSES & set(lane.getPermissions()))


def lane_map_from_net(net: object, log_warnings: bool = True) -> tuple[LaneMap, MapIndex]:
    """Convert a sumolib network into a LaneMap.

    - lanes: every passenger lane (normal and junction-internal) with its centerline in travel direction,
      width and speed limit; ``name`` is the SUMO lane id.
    - boundaries: left and right edges of each normal road-surface lane (lane width / 2 off the centerline),
      restricted lanes (bus, bicycle ...) included.
    - drivable_areas: one ring per normal edge (the outer boundaries of all its road-surface lanes, so bus and
      other restricted lanes are drivable area, sidewalks are not) and every junction shape.
    - stop_lines: across the end of each lane whose connections are signal-controlled (``signalised=True``),
      and of lanes entering stop / allway-stop junctions (``signalised=False``).
    - crosswalks: the shapes of SUMO ``crossing`` edges.

    Road lanes closed to cars are listed in ``MapIndex.restricted_lanes``. What the conversion skipped or
    repaired is in ``MapIndex.warnings``; with ``log_warnings`` a summary (counts per kind) is logged as a
    warning of this module's logger.
    """
    lane_map, index = LaneMap(), MapIndex()
    for edge in sorted(net.getEdges(), key=lambda e: e.getID()):
        function = edge.getFunction()
        if function == "crossing":
            for lane in edge.getLanes():
                ring = _ring_from_lane(np.asarray(lane.getShape(), dtype=float)[:, :2], lane.getWidth())
                lane_map.crosswalks.append(Polygon(len(lane_map.crosswalks), ring))
            continue
        if function not in ("", "normal", "internal"):
            continue
        _add_edge(lane_map, index, edge, internal=function == "internal")
    for node in sorted(net.getNodes(), key=lambda n: n.getID()):
        _add_junction(lane_map, index, node)
    if log_warnings and index.warnings:
        _LOG.warning("SUMO net conversion: %d warnings (%s)", len(index.warnings), index.warning_summary())
    return lane_map, index


def _add_junction(lane_map: LaneMap, index: MapIndex, node: object) -> None:
    """The junction's shape as a drivable area (invalid shapes are skipped with a warning: a junction with
    internal lanes is still covered by its lanes' rings through :func:`_add_area`)."""
    raw = node.getShape()
    if not raw:
        return
    shape = _open(np.asarray(raw, dtype=float).reshape(-1, 3 if _has_z(raw) else 2)[:, :2])
    if len(shape) < 3:
        if len(raw) >= 3:  # a closed ring of two distinct points: a degenerate shape SUMO wrote
            index.warnings.append(f"degenerate junction shape: {node.getID()} has {len(shape)} distinct points")
        return
    _add_area(lane_map, index, shape, f"junction {node.getID()}")


def _add_area(lane_map: LaneMap, index: MapIndex, ring: np.ndarray, what: str,
              pieces: list[np.ndarray] | None = None) -> None:
    """Add ``ring`` as a drivable area; when it has no area or crosses itself (a tight curve folds the offset
    boundary), add the convex ``pieces`` instead (or nothing) and record a warning."""
    problem = ring_problem(ring)
    if problem is None:
        lane_map.drivable_areas.append(Polygon(len(lane_map.drivable_areas), ring))
        return
    kept = [piece for piece in pieces or [] if ring_problem(piece) is None]
    for piece in kept:
        lane_map.drivable_areas.append(Polygon(len(lane_map.drivable_areas), piece))
    index.warnings.append(f"invalid drivable area: {what} is {problem}"
                          + (f", replaced by {len(kept)} quads" if pieces else ", skipped"))


MIN_RING_AREA_M2 = 1e-3


def ring_problem(ring: np.ndarray) -> str | None:
    """Why an open ring ``[N, 2]`` cannot be a polygon, or None (the check the map reader applies: fewer than
    3 points, zero area, self-intersecting)."""
    if len(ring) < 3:
        return f"a ring of {len(ring)} points"
    x, y = ring[:, 0], ring[:, 1]
    area_m2 = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if not area_m2 >= MIN_RING_AREA_M2:
        return f"a polygon with zero area ({area_m2:.2g} m^2)"
    start, end = ring, np.roll(ring, -1, axis=0)
    index = np.arange(len(ring))
    gap = np.abs(index[:, None] - index[None, :])
    adjacent = (gap <= 1) | (gap == len(ring) - 1)  # neighbouring edges share a vertex
    if np.any(segments_cross(start, end, start, end) & ~adjacent):
        return "a self-intersecting polygon"
    return None


def _has_z(shape: list) -> bool:
    return bool(shape) and len(shape[0]) == 3


def _open(ring: np.ndarray) -> np.ndarray:
    return ring[:-1] if len(ring) > 1 and np.allclose(ring[0], ring[-1]) else ring


def _add_edge(lane_map: LaneMap, index: MapIndex, edge: object, internal: bool) -> None:
    road = [lane for lane in edge.getLanes() if is_road_lane(lane)]
    lanes = [lane for lane in road if is_vehicle_lane(lane)]
    for lane in road:
        if not is_vehicle_lane(lane):
            index.restricted_lanes[lane.getID()] = sorted(ROAD_CLASSES & set(lane.getPermissions()))
            if not internal and len(lane.getShape()) >= 2:
                centerline = np.asarray(lane.getShape(), dtype=float)[:, :2]
                for side in (-1.0, 1.0):
                    lane_map.boundaries.append(Polyline(len(lane_map.boundaries),
                                                        offset_polyline(centerline, side * lane.getWidth() / 2)))
    for lane in lanes:
        centerline = np.asarray(lane.getShape(), dtype=float)[:, :2]
        if len(centerline) < 2:
            index.warnings.append(f"lane without a centerline: {lane.getID()} has {len(centerline)} points")
            continue
        lane_id = len(lane_map.lanes)
        lane_map.lanes.append(Lane(lane_id, centerline, float(lane.getWidth()), float(lane.getSpeed()),
                                   lane.getID()))
        index.lane_id_by_sumo[lane.getID()] = lane_id
        if internal:
            continue
        for side in (-1.0, 1.0):
            lane_map.boundaries.append(Polyline(len(lane_map.boundaries),
                                                offset_polyline(centerline, side * lane.getWidth() / 2)))
        _add_stop_line(lane_map, index, lane, lane_id, centerline)
    road = [lane for lane in road if len(lane.getShape()) >= 2]
    if not internal and road:
        road.sort(key=lambda lane: lane.getIndex())  # index 0 is the rightmost lane
        right = offset_polyline(np.asarray(road[0].getShape(), float)[:, :2], -road[0].getWidth() / 2)
        left = offset_polyline(np.asarray(road[-1].getShape(), float)[:, :2], road[-1].getWidth() / 2)
        quads = [np.vstack([right[i:i + 2], left[i:i + 2][::-1]]) for i in range(min(len(right), len(left)) - 1)]
        _add_area(lane_map, index, np.vstack([right, left[::-1]]), f"edge {edge.getID()}",
                  quads if len(right) == len(left) else None)


def _add_stop_line(lane_map: LaneMap, index: MapIndex, lane: object, lane_id: int, centerline: np.ndarray) -> None:
    connections = lane.getOutgoing()
    signalised = any(c.getTLSID() for c in connections)
    stop_node = lane.getEdge().getToNode().getType() in ("priority_stop", "allway_stop")
    if not (signalised or stop_node):
        return
    end, before = centerline[-1], centerline[-2]
    tangent = (end - before) / max(np.linalg.norm(end - before), 1e-9)
    normal = np.array([-tangent[1], tangent[0]])
    half = lane.getWidth() / 2
    stop_id = len(lane_map.stop_lines)
    lane_map.stop_lines.append(StopLine(stop_id, np.vstack([end - half * normal, end + half * normal]), lane_id,
                                        signalised))
    if signalised:
        index.stop_line_by_lane[lane.getID()] = stop_id


def offset_polyline(points: np.ndarray, offset_m: float) -> np.ndarray:
    """Shift a polyline [N, 2] sideways by ``offset_m`` (positive = left of travel direction), per-vertex normals."""
    points = np.asarray(points, dtype=float)
    seg = np.diff(points, axis=0)
    seg_len = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-9)
    seg_normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1) / seg_len[:, None]
    normals = np.vstack([seg_normal[:1], seg_normal[:-1] + seg_normal[1:], seg_normal[-1:]])
    normals /= np.maximum(np.hypot(normals[:, 0], normals[:, 1]), 1e-9)[:, None]
    return points + offset_m * normals


def _ring_from_lane(centerline: np.ndarray, width_m: float) -> np.ndarray:
    right = offset_polyline(centerline, -width_m / 2)
    left = offset_polyline(centerline, width_m / 2)
    return np.vstack([right, left[::-1]])


def spec_dict(spec: NetSpec) -> dict:
    """The spec as a JSON-ready dict (``irregular`` only when set: older specs stay byte-identical)."""
    data = asdict(spec)
    if not spec.irregular:
        data.pop("irregular")
    return data
