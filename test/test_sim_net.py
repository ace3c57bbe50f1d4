"""SUMO network generation and conversion into LaneMap, checked against sumolib ground truth."""

from pathlib import Path

import numpy as np
import pytest

from vtt_ros.scene import LaneMap
from vtt_ros.sim.net import NetSpec, generate_net, lane_map_from_net, offset_polyline, read_net, sample_net_spec
from vtt_ros.sim.sumo_env import SimError


@pytest.fixture(scope="module")
def grid_net(tmp_path_factory):
    path = tmp_path_factory.mktemp("net") / "grid.net.xml"
    spec = NetSpec(layout="grid", seed=5, junctions_per_side=3, lanes_per_direction=2, block_x_m=100.0,
                   block_y_m=140.0, signalised_fraction=0.5, turnarounds="unsignalised")
    generate_net(spec, path)
    return read_net(path)


def _passenger_lanes(net, internal: bool):
    return [lane for edge in net.getEdges() for lane in edge.getLanes()
            if (edge.getFunction() == "internal") == internal and edge.getFunction() in ("", "normal", "internal")
            and lane.allows("passenger")]


def test_lane_count_matches_sumolib(grid_net):
    lane_map, index = lane_map_from_net(grid_net)
    expected = len(_passenger_lanes(grid_net, False)) + len(_passenger_lanes(grid_net, True))
    assert len(lane_map.lanes) == expected
    assert len(index.lane_id_by_sumo) == expected
    # 3x3 grid: 12 two-way streets, 2 lanes each way -> 48 normal lanes
    assert len(_passenger_lanes(grid_net, False)) == 48


def test_centerlines_and_widths_match_sumolib(grid_net):
    lane_map, index = lane_map_from_net(grid_net)
    by_name = {lane.name: lane for lane in lane_map.lanes}
    for sumo_lane in _passenger_lanes(grid_net, False) + _passenger_lanes(grid_net, True):
        lane = by_name[sumo_lane.getID()]
        truth = np.asarray(sumo_lane.getShape())[:, :2]
        np.testing.assert_allclose(lane.centerline, truth)
        assert lane.width_m == pytest.approx(sumo_lane.getWidth())
        assert lane.speed_limit_mps == pytest.approx(sumo_lane.getSpeed())
        assert index.lane_id_by_sumo[sumo_lane.getID()] == lane.lane_id


def test_block_lengths_follow_spec(grid_net):
    east = np.asarray(grid_net.getEdge("A0B0").getLanes()[0].getShape())
    north = np.asarray(grid_net.getEdge("A0A1").getLanes()[0].getShape())
    assert east[-1, 0] - east[0, 0] == pytest.approx(100.0, abs=30.0)  # minus junction radii
    assert north[-1, 1] - north[0, 1] > east[-1, 0] - east[0, 0] + 20.0


def test_boundaries_are_half_a_lane_width_off(grid_net):
    lane_map, _ = lane_map_from_net(grid_net)
    lane = next(lane for lane in lane_map.lanes if lane.name == "A0B0_0")
    right = offset_polyline(lane.centerline, -lane.width_m / 2)
    distances = [np.min(np.hypot(*(b.points - right[0]).T)) for b in lane_map.boundaries]
    assert min(distances) < 1e-9
    assert np.allclose(np.hypot(*(right - lane.centerline).T), lane.width_m / 2)


def test_stop_lines_only_at_signalised_lane_ends(grid_net):
    lane_map, index = lane_map_from_net(grid_net)
    signalised = {lane.getID() for lane in _passenger_lanes(grid_net, False)
                  if any(c.getTLSID() for c in lane.getOutgoing())}
    assert signalised, "spec asks for half the junctions signalised"
    assert set(index.stop_line_by_lane) == signalised
    by_id = {lane.lane_id: lane for lane in lane_map.lanes}
    for stop in lane_map.stop_lines:
        lane = by_id[stop.lane_id]
        assert np.linalg.norm(stop.center - lane.centerline[-1]) < 1e-6
        assert np.linalg.norm(stop.points[1] - stop.points[0]) == pytest.approx(lane.width_m)


def test_drivable_areas_include_junction_shapes(grid_net):
    lane_map, _ = lane_map_from_net(grid_net)
    normal_edges = [e for e in grid_net.getEdges() if e.getFunction() in ("", "normal")]
    junctions = [n for n in grid_net.getNodes() if len(n.getShape()) >= 3]
    assert len(lane_map.drivable_areas) == len(normal_edges) + len(junctions)


def test_crosswalks_from_sumo_crossings(tmp_path):
    path = generate_net(NetSpec(junctions_per_side=3, lanes_per_direction=1, sidewalks_and_crossings=True),
                        tmp_path / "walk.net.xml")
    net = read_net(path)
    lane_map, _ = lane_map_from_net(net)
    crossings = [e for e in net.getEdges() if e.getFunction() == "crossing"]
    assert crossings and len(lane_map.crosswalks) == len(crossings)
    assert all(len(c.ring) >= 4 for c in lane_map.crosswalks)
    sidewalks = [lane for lane in lane_map.lanes if not net.getLane(lane.name).allows("passenger")]
    assert not sidewalks, "sidewalks are not vehicle lanes"


@pytest.mark.parametrize("layout", ["grid", "spider", "rand"])
def test_every_layout_converts_to_a_map(tmp_path, layout):
    spec = sample_net_spec(np.random.default_rng(11), layout)
    net = read_net(generate_net(spec, tmp_path / f"{layout}.net.xml"))
    lane_map, _ = lane_map_from_net(net)
    assert not lane_map.is_empty()
    assert len(lane_map.lanes) > 20
    assert all(1 <= len({lane.getIndex() for lane in e.getLanes()}) <= 3
               for e in net.getEdges() if e.getFunction() == "")


def test_generation_is_deterministic(tmp_path):
    spec = sample_net_spec(np.random.default_rng(2), "grid")
    a = generate_net(spec, tmp_path / "a.net.xml").read_text()
    b = generate_net(spec, tmp_path / "b.net.xml").read_text()
    strip = [line for line in a.splitlines() if "-file value=" not in line and "-files value=" not in line]
    assert strip == [line for line in b.splitlines() if "-file value=" not in line and "-files value=" not in line]


def test_missing_net_file_is_a_clear_error(tmp_path):
    with pytest.raises(SimError, match="network file not found"):
        read_net(tmp_path / "nope.net.xml")


def test_invalid_net_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id=")
    with pytest.raises(SimError, match="cannot read network"):
        read_net(bad)


def test_unknown_layout_is_rejected(tmp_path):
    with pytest.raises(SimError, match="unknown net layout"):
        generate_net(NetSpec(layout="hexagon"), Path(tmp_path) / "x.net.xml")


def test_mixed_speed_limits_per_street(tmp_path):
    spec = NetSpec(junctions_per_side=4, lanes_per_direction=2, speed_limit_mps=13.89, mixed_speed_limits=True)
    net = read_net(generate_net(spec, tmp_path / "speeds.net.xml"))
    edges = [e for e in net.getEdges() if e.getFunction() == ""]
    speeds = {round(e.getSpeed(), 2) for e in edges}
    assert len(speeds) >= 3 and min(speeds) >= 8.33 and max(speeds) <= 19.44
    for edge in edges:  # both directions of a street share the limit
        back = edge.getToNode().getOutgoing()
        twin = [b for b in back if b.getToNode() == edge.getFromNode()]
        assert all(abs(t.getSpeed() - edge.getSpeed()) < 1e-6 for t in twin)
    lane_map, _ = lane_map_from_net(net)
    assert {round(lane.speed_limit_mps, 2) for lane in lane_map.lanes if not lane.name.startswith(":")} == speeds


def _bus_lane_net(tmp_path: Path) -> object:
    """Two junctions, one two-way street: eastbound has a bus lane (index 0, allow="bus"), a car lane and a
    lane closed to cars (disallow="passenger"); a sidewalk on the westbound edge."""
    from vtt_ros.sim.net import _run_tool
    from vtt_ros.sim.sumo_env import sumo_binary

    (tmp_path / "n.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="200" y="0"/>'
                                        '<node id="c" x="400" y="0"/></nodes>')
    (tmp_path / "e.edg.xml").write_text(
        '<edges>'
        '<edge id="ab" from="a" to="b" numLanes="3" speed="13.89">'
        '<lane index="0" allow="bus"/><lane index="2" disallow="passenger"/></edge>'
        '<edge id="bc" from="b" to="c" numLanes="1" speed="13.89"/>'
        '<edge id="ba" from="b" to="a" numLanes="2" speed="13.89"><lane index="0" allow="pedestrian"/></edge>'
        '</edges>')
    out = tmp_path / "bus.net.xml"
    _run_tool([sumo_binary("netconvert"), "-n", str(tmp_path / "n.nod.xml"), "-e", str(tmp_path / "e.edg.xml"),
               "--no-warnings", "-o", str(out)], "netconvert")
    return read_net(out)


def test_bus_and_restricted_lanes_are_drivable_area_but_not_lanes(tmp_path):
    from vtt_ros.geometry import on_road

    net = _bus_lane_net(tmp_path)
    lane_map, index = lane_map_from_net(net)
    names = {lane.name for lane in lane_map.lanes}
    assert "ab_1" in names and "ab_0" not in names and "ab_2" not in names  # planners route on car lanes only
    assert index.restricted_lanes["ab_0"] == ["bus"]
    assert "passenger" not in index.restricted_lanes["ab_2"] and "bus" in index.restricted_lanes["ab_2"]
    assert "ba_0" not in index.restricted_lanes  # a sidewalk is not road surface
    bus = np.asarray(net.getLane("ab_0").getShape())[:, :2]
    middle = bus[0] + 0.5 * (bus[-1] - bus[0])
    width = net.getLane("ab_0").getWidth()
    points = np.array([middle, middle + [0.0, -0.4 * width], np.asarray(net.getLane("ab_2").getShape())[0, :2]
                       + [5.0, 0.0]])
    assert on_road(lane_map, points).all(), "bus lane and restricted lane are road surface"
    sidewalk = np.asarray(net.getLane("ba_0").getShape())[:, :2].mean(axis=0)
    assert not on_road(lane_map, sidewalk[None])[0]
    # the outer road edge (right of the bus lane) is a boundary
    outer = offset_polyline(bus, -width / 2)
    assert min(np.min(np.hypot(*(b.points - outer[0]).T)) for b in lane_map.boundaries) < 1e-9


def test_conversion_warnings_are_collected_and_logged(tmp_path, caplog):
    from vtt_ros.sim.net import MapIndex, _add_area

    lane_map, index = LaneMap(), MapIndex()
    bow_tie = np.array([[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 1.0]])
    quads = [np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])]
    _add_area(lane_map, index, bow_tie, "edge x", quads)
    _add_area(lane_map, index, np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), "junction j")
    assert len(lane_map.drivable_areas) == 1 and np.allclose(lane_map.drivable_areas[0].ring, quads[0])
    assert index.warnings == ["invalid drivable area: edge x is a self-intersecting polygon, replaced by 1 quads",
                              "invalid drivable area: junction j is a polygon with zero area (0 m^2), skipped"]
    assert index.warning_summary() == "2 x invalid drivable area"
    net = _bus_lane_net(tmp_path)
    net.getLane("bc_0").setShape([(*net.getLane("bc_0").getShape()[0], 0.0)])  # a lane without a centerline
    with caplog.at_level("WARNING", logger="vtt_ros.sim.net"):
        lane_map, index = lane_map_from_net(net)
    assert "lane without a centerline: bc_0 has 1 points" in index.warnings
    assert "bc_0" not in {lane.name for lane in lane_map.lanes}
    assert [r.message for r in caplog.records if "SUMO net conversion" in r.message] == [
        f"SUMO net conversion: {len(index.warnings)} warnings ({index.warning_summary()})"]


def test_generate_reports_the_conversion_of_a_user_net(tmp_path):
    from vtt_ros.logs.cli import report_map_conversion

    _, index = lane_map_from_net(_bus_lane_net(tmp_path))
    assert {"ab_0", "ab_2"} <= set(index.restricted_lanes)  # and their junction-internal continuations
    lines = report_map_conversion(tmp_path / "bus.net.xml")
    assert lines[0] == (f"map bus.net.xml: {len(index.restricted_lanes)} road lanes closed to cars (bus, bicycle, "
                        "...) are drivable area, not routed on")
