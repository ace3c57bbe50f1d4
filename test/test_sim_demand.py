"""Traffic and expert variety: the drawn vehicle types, demand density and expert style reach SUMO (read back
from the running simulation), deterministically by seed."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from vtt_ros.sim.demand import TrafficMix, generate_trips, vehicle_types_xml, write_vehicle_types
from vtt_ros.sim.net import NetSpec, generate_net
from vtt_ros.sim.scenario import RecordingOptions, demand_record, map_options
from vtt_ros.sim.world import EGO_ID, SumoWorld, WorldSpec, sample_ego_type


def _types(xml: str) -> dict[str, dict]:
    return {t.get("id"): dict(t.attrib) for t in ET.fromstring(xml).iter("vType")}


def test_traffic_mix_is_varied_and_deterministic():
    types = _types(vehicle_types_xml(TrafficMix(seed=5)))
    assert vehicle_types_xml(TrafficMix(seed=5)) == vehicle_types_xml(TrafficMix(seed=5))
    assert vehicle_types_xml(TrafficMix(seed=6)) != vehicle_types_xml(TrafficMix(seed=5))
    classes = {t["vClass"] for t in types.values()}
    assert classes == {"passenger", "truck", "bus", "bicycle"}
    cars = [t for t in types.values() if t["vClass"] == "passenger"]
    assert len(cars) == 10 and len({t["tau"] for t in cars}) == 10 and len({t["minGap"] for t in cars}) == 10
    assert {t["carFollowModel"] for t in cars} == {"IDM", "Krauss"}
    assert all("sigma" in t for t in cars if t["carFollowModel"] == "Krauss")
    assert all(t["speedFactor"].startswith("normc(") and "lcAssertive" in t for t in cars)
    assert sum(float(t["probability"]) for t in types.values()) == pytest.approx(1.0, abs=0.01)


def test_map_options_draw_demand_per_map_and_record_it():
    base = RecordingOptions()
    assert map_options(base, 3, None) is base and demand_record(base)["period_s"] == 2.0
    dense = map_options(base, 3, "dense")
    assert dense.demand_density_vphpkm == 350.0 and dense.ego_variety and dense.traffic_mix is not None
    mixed = [map_options(base, seed, "mixed").demand_density_vphpkm for seed in range(30)]
    assert mixed == [map_options(base, seed, "mixed").demand_density_vphpkm for seed in range(30)]
    assert 40.0 <= min(mixed) < 100.0 and 200.0 < max(mixed) <= 400.0
    assert map_options(base, 3, 123.0).demand_density_vphpkm == 123.0
    walkers = [map_options(base, seed, "mixed", generated_net=True).pedestrian_period_s for seed in range(100)]
    assert 0.15 < np.mean([w is not None for w in walkers]) < 0.45
    assert all(2.0 <= w <= 8.0 for w in walkers if w is not None)
    assert all(map_options(base, seed, "mixed").pedestrian_period_s is None for seed in range(40)), "user nets: none"
    record = demand_record(dense)
    assert record["density_vphpkm"] == 350.0 and record["traffic_mix"]["seed"] == dense.traffic_mix.seed


def test_expert_styles_cover_at_and_below_the_limit():
    rng = np.random.default_rng(0)
    styles = [sample_ego_type(rng) for _ in range(200)]
    factors = np.array([s.speed_factor for s in styles])
    assert factors.max() <= 1.05 and factors.min() >= 0.8
    assert 0.2 < np.mean(factors >= 1.0) < 0.5, "about a third drive at the limit"
    assert np.mean(factors < 0.95) > 0.2, "many drive below it"
    assert len({s.tau_s for s in styles}) > 100 and all(s.per_vehicle for s in styles)


@pytest.fixture(scope="module")
def varied_world(tmp_path_factory):
    root = tmp_path_factory.mktemp("demand")
    generate_net(NetSpec(junctions_per_side=3, lanes_per_direction=2, block_x_m=100.0, block_y_m=100.0,
                         seed=2), root / "net.net.xml")
    mix = TrafficMix(seed=9, truck_share=0.15, bus_share=0.1, bicycle_share=0.15)
    write_vehicle_types(root / "vtypes.add.xml", mix)
    generate_trips(root / "net.net.xml", root / "bg.rou.xml", root / "vtypes.add.xml", seed=2, end_s=300,
                   period_s=2.0, density_vphpkm=400.0)
    spec = WorldSpec(net_file="net.net.xml", route_files=["vtypes.add.xml", "bg.rou.xml"], seed=2,
                     ego_type=sample_ego_type(np.random.default_rng(4)))
    with SumoWorld(spec, base_dir=root) as running:
        running.advance(60.0)
        yield running, _types((root / "vtypes.add.xml").read_text())


def test_vehicle_types_reach_the_simulation(varied_world):
    running, types = varied_world
    vehicle = running.sumo.vehicle
    ids = vehicle.getIDList()
    assert len(ids) > 10, "dense demand fills the net"
    seen_classes, factors = set(), []
    for vid in ids:
        attrs = types[vehicle.getTypeID(vid)]
        seen_classes.add(vehicle.getVehicleClass(vid))
        assert vehicle.getTau(vid) == pytest.approx(float(attrs["tau"]), rel=1e-3)
        assert vehicle.getMinGap(vid) == pytest.approx(float(attrs["minGap"]), rel=1e-3)
        assert vehicle.getAccel(vid) == pytest.approx(float(attrs["accel"]), rel=1e-3)
        assert vehicle.getImperfection(vid) == pytest.approx(float(attrs.get("sigma", 0.0)), abs=1e-3) or \
            attrs["carFollowModel"] == "IDM"
        if "lcAssertive" in attrs:
            # SUMO reports parameters with two decimals
            assert float(vehicle.getParameter(vid, "laneChangeModel.lcAssertive")) == pytest.approx(
                float(attrs["lcAssertive"]), abs=0.006)
        low, high = (float(v) for v in attrs["speedFactor"].rstrip(")").split(",")[2:])
        factors.append(vehicle.getSpeedFactor(vid))
        assert low - 1e-6 <= factors[-1] <= high + 1e-6
    assert {"passenger", "bicycle"} <= seen_classes and seen_classes & {"truck", "bus"}
    assert np.std(factors) > 0.03, "every vehicle draws its own speed factor"


def test_expert_style_reaches_the_ego(varied_world):
    running, _ = varied_world
    style = running.spec.ego_type
    running.add_ego(["A0B0", "B0C0"])
    try:
        vehicle = running.sumo.vehicle
        assert vehicle.getSpeedFactor(EGO_ID) == pytest.approx(style.speed_factor)
        assert vehicle.getTau(EGO_ID) == pytest.approx(style.tau_s)
        assert vehicle.getAccel(EGO_ID) == pytest.approx(style.accel_mps2)
        assert vehicle.getDecel(EGO_ID) == pytest.approx(style.decel_mps2)
        assert vehicle.getMinGap(EGO_ID) == pytest.approx(style.min_gap_m)
        assert float(vehicle.getParameter(EGO_ID, "laneChangeModel.lcAssertive")) == pytest.approx(
            style.lc_assertive, abs=0.006)  # two decimals
    finally:
        running.remove_ego()
