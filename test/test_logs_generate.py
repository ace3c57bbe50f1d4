"""vtt-data generate: bags read back through msg_adapters, manifest, splits, determinism, drivability, errors."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from msg_adapters import jazzy_typestore
from vtt_ros.geometry import on_road
from vtt_ros.logs.cli import main
from vtt_ros.logs.reader import LogError, read_log
from vtt_ros.logs.writer import TOPIC_TYPES
from vtt_ros.sim.net import file_sha256, lane_map_from_net, read_net
from vtt_ros.sim.routes import SCENARIO_TYPES
from vtt_ros.sim.world import SumoWorld, WorldSpec
from vtt_ros.topics import MAP
from vtt_ros.traj.feasible import FeasibilityLimits, measure_motion

ARGS = ["--maps", "2", "--minutes", "0.5", "--log-seconds", "20", "--no-progress"]
LIMITS = FeasibilityLimits()
SAMPLE_BAGS = Path(__file__).resolve().parents[1] / "bags"


def _generate(out: Path, seed: int, workers: int = 1) -> dict:
    assert main(["generate", "--out", str(out), "--seed", str(seed), "--workers", str(workers), *ARGS]) == 0
    return json.loads((out / "manifest.json").read_text())


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    return out, _generate(out, seed=3)


def _raw_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def assert_drivable(log):
    x = np.array([e.x_m for e in log.ego])
    y = np.array([e.y_m for e in log.ego])
    yaw = np.array([e.yaw_rad for e in log.ego])
    dt = np.diff([e.stamp_ns for e in log.ego]) / 1e9
    assert np.allclose(dt, 0.1)
    peaks = measure_motion(x, y, yaw, 0.1).max_abs()
    assert peaks["curvature_1pm"] <= LIMITS.max_curvature_1pm, log.path
    assert peaks["accel_mps2"] <= LIMITS.max_accel_mps2, log.path
    assert peaks["lat_accel_mps2"] <= LIMITS.max_lat_accel_mps2, log.path
    assert peaks["step_m"] < 0.1 * 20.0  # no jump: at most 20 m/s between samples


def test_manifest_and_splits_by_map(dataset):
    out, manifest = dataset
    assert manifest["logs"], "no logs recorded"
    assert set(manifest["maps"]) == {"map_000", "map_001"}
    assert {m["split"] for m in manifest["maps"].values()} == {"train", "test"}
    for entry in manifest["logs"]:
        assert entry["split"] == manifest["maps"][entry["map_id"]]["split"]
        assert entry["duration_s"] > 0 and set(entry["scenario_types"]) <= set(SCENARIO_TYPES)
    total = sum(e["duration_s"] for e in manifest["logs"])
    assert total >= 2 * 0.5 * 60 - 1.0


def test_logs_read_back_into_node_dataclasses(dataset):
    out, manifest = dataset
    for entry in manifest["logs"]:
        log = read_log(out / entry["log"])
        assert not log.warnings
        n = len(log.ego)
        assert n == len(log.objects) == len(log.lights) == len(log.clock_ns) > 10
        assert log.duration_s == pytest.approx(entry["duration_s"], abs=0.11)
        assert log.scenario_types == entry["scenario_types"]
        assert log.metadata["map_id"] == entry["map_id"] and log.metadata["split"] == entry["split"]
        for ego, objects, lights, clock in zip(log.ego, log.objects, log.lights, log.clock_ns, strict=True):
            assert ego.stamp_ns == objects.stamp_ns == lights.stamp_ns == clock  # inputs only of time t
        assert log.route is not None and len(log.route.points) > 10
        assert np.max(np.hypot(*np.diff(log.route.points, axis=0).T)) <= 2.5  # continuous through junctions
        ego_xy = np.array([(e.x_m, e.y_m) for e in log.ego])
        start_gap = np.min(np.hypot(*(log.route.points - ego_xy[0]).T))
        assert start_gap < 8.0  # the route starts where the ego is (within a lane width + a car length)
        for frame in log.objects:
            for obj in frame.objects:
                assert np.hypot(obj.x_m - ego_xy[0, 0], obj.y_m - ego_xy[0, 1]) < 1e4


def test_map_message_is_first_and_matches_the_net(dataset):
    out, manifest = dataset
    entry = manifest["logs"][0]
    messages = _raw_messages(out / entry["log"])
    assert messages[0][0] == MAP.name
    assert sum(1 for m in messages if m[0] == MAP.name) == 1
    assert {m[0] for m in messages} == set(TOPIC_TYPES)
    log = read_log(out / entry["log"])
    net_path = out / "maps" / entry["map_id"] / "net.net.xml"
    truth, _ = lane_map_from_net(read_net(net_path))
    assert len(log.lane_map.lanes) == len(truth.lanes)
    for got, want in zip(log.lane_map.lanes, truth.lanes, strict=True):
        assert got.name == want.name
        np.testing.assert_allclose(got.centerline, want.centerline)
        assert got.width_m == pytest.approx(want.width_m, abs=1e-3)
    assert len(log.lane_map.stop_lines) == len(truth.stop_lines)
    assert len(log.lane_map.drivable_areas) == len(truth.drivable_areas)


def test_expert_motion_is_drivable_in_generated_logs(dataset):
    out, manifest = dataset
    for entry in manifest["logs"]:
        log = read_log(out / entry["log"])
        assert_drivable(log)
        center = np.array([(e.x_m + 1.4 * np.cos(e.yaw_rad), e.y_m + 1.4 * np.sin(e.yaw_rad)) for e in log.ego])
        assert on_road(log.lane_map, center).all()  # the expert's box centre stays on the road
        for ego, frame, c in zip(log.ego, log.objects, center, strict=True):
            box = _corners(c[0], c[1], ego.yaw_rad, 4.8, 1.9)
            assert not any(_overlap(box, _corners(o.x_m, o.y_m, o.yaw_rad, o.length_m, o.width_m))
                           for o in frame.objects if np.hypot(o.x_m - c[0], o.y_m - c[1]) < 15.0)


def _corners(x, y, yaw, length, width):
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    rot = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
    return np.array([x, y]) + half @ rot


def _overlap(a, b):
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            normal = np.array([-edge[1], edge[0]])
            if (a @ normal).max() < (b @ normal).min() or (b @ normal).max() < (a @ normal).min():
                return False
    return True


def test_same_seed_gives_identical_logs(dataset, tmp_path):
    out, manifest = dataset
    again = _generate(tmp_path / "b", seed=3, workers=2)  # also: parallel workers do not change the result
    assert again == manifest
    for entry in manifest["logs"]:
        assert _raw_messages(out / entry["log"]) == _raw_messages(tmp_path / "b" / entry["log"])
    other = _generate(tmp_path / "c", seed=4)
    first = other["logs"][0]["log"]
    assert _raw_messages(out / manifest["logs"][0]["log"]) != _raw_messages(tmp_path / "c" / first)


def test_a_local_ray_cluster_gives_the_sequential_dataset(dataset, tmp_path):
    import ray  # the dev install (make test) has the extra

    out, manifest = dataset
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert main(["generate", "--out", str(tmp_path / "ray"), "--seed", "3", "--ray-address", "auto", *ARGS]) == 0
    finally:
        ray.shutdown()
    assert json.loads((tmp_path / "ray" / "manifest.json").read_text()) == manifest
    for entry in manifest["logs"]:
        assert _raw_messages(out / entry["log"]) == _raw_messages(tmp_path / "ray" / entry["log"])


def test_a_crashing_map_is_retried_then_reported_the_others_kept_and_a_rerun_resumes(dataset, tmp_path,
                                                                                     monkeypatch, capsys):
    out, manifest = dataset
    crash = tmp_path / "crash"
    argv = ["generate", "--out", str(crash), "--seed", "3", "--workers", "2", *ARGS]
    with monkeypatch.context() as patch:
        patch.setenv("VTT_TEST_CRASH_MAP", "map_001")  # test-only hook of vtt_ros.logs.map_job: SIGSEGV
        assert main(argv) == 1
    err = capsys.readouterr().err
    assert "map_001 failed (killed by SIGSEGV" in err and "retrying once" in err
    assert "1 map(s) failed" in err and "map_jobs/map_001.log" in err
    got = json.loads((crash / "manifest.json").read_text())
    [failed] = got.pop("failed_maps")
    assert failed["map_id"] == "map_001" and failed["attempts"] == 2 and "SIGSEGV" in failed["reason"]
    assert "Segmentation fault" in (crash / failed["job_log"]).read_text()  # faulthandler's trace in its log
    kept = [e for e in manifest["logs"] if e["map_id"] == "map_000"]
    assert kept and got["logs"] == kept and got["maps"] == manifest["maps"]
    assert sorted(p.name for p in (crash / "logs").iterdir()) == [Path(e["log"]).name for e in kept]
    for entry in kept:
        assert _raw_messages(out / entry["log"]) == _raw_messages(crash / entry["log"])
    first_bag = crash / kept[0]["log"] / "metadata.yaml"
    saved_at = first_bag.stat().st_mtime_ns

    assert main(argv) == 0  # resumes: only the failed map is recorded again
    assert first_bag.stat().st_mtime_ns == saved_at
    assert json.loads((crash / "manifest.json").read_text()) == manifest


def _map_job_pids(out: Path) -> list[int]:
    """Processes of map jobs writing into ``out`` (their command line names a task file under it)."""
    pids = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().split(b"\0")
        except OSError:
            continue
        if b"vtt_ros.logs.map_job" in args and any(str(out).encode() in a for a in args):
            pids.append(int(cmdline.parts[2]))
    return pids


def test_ctrl_c_stops_the_map_processes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "vtt_ros.logs.cli", "generate", "--out", str(out), "--seed", "3",
                             "--workers", "2", "--maps", "2", "--minutes", "5", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # Ctrl-C works even where pytest runs in the background (SIGINT ignored, inherited)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_map_job_pids(out)) < 2:
        time.sleep(0.2)
    jobs = _map_job_pids(out)
    assert len(jobs) == 2, "the map processes did not start"
    time.sleep(2.0)  # into SUMO
    proc.send_signal(signal.SIGINT)
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "the same command resumes" in stderr
    assert not _map_job_pids(out) and not any(Path(f"/proc/{pid}").exists() for pid in jobs)
    for group in jobs:  # each map process led its own process group: nothing of it (a SUMO tool) is left
        with pytest.raises(ProcessLookupError):
            os.killpg(group, 0)


def test_without_ray_the_ray_address_says_how_to_install_the_extra(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails, as without the extra
    assert main(["generate", "--out", str(tmp_path / "x"), "--ray-address", "auto", *ARGS]) == 2
    assert "pip install 'vtt_ros[ray]'" in capsys.readouterr().err


def test_world_can_be_restarted_from_a_log(dataset):
    out, manifest = dataset
    entry = manifest["logs"][0]
    log = read_log(out / entry["log"])
    world = log.world
    map_dir = (out / entry["log"] / world["map_dir"]).resolve()
    info = json.loads((map_dir / "world.json").read_text())
    assert info["net_sha256"] == file_sha256(map_dir / "net.net.xml")
    spec = WorldSpec.from_dict(world["world"])
    state = out / entry["log"] / world["state_file"]
    with SumoWorld(spec, base_dir=map_dir, load_state=state) as running:
        assert running.time_s == pytest.approx(world["ego_depart_time_s"])
        running.add_ego(world["ego_plan"]["route_edges"], world["ego_plan"]["depart_lane"])
        records = [r for r in (running.step() for _ in range(len(log.ego) + 5)) if r is not None]
    assert len(records) >= len(log.ego) - 1
    others, ego0 = records[0].others, log.ego[0]
    in_range = np.hypot(others[:, 0] - ego0.x_m, others[:, 1] - ego0.y_m) <= 60.0
    restarted = sorted(map(tuple, np.round(others[in_range, :2], 1)))
    recorded = sorted((round(o.x_m, 1), round(o.y_m, 1)) for o in log.objects[0].objects)
    assert len(restarted) == len(recorded)
    assert np.max(np.abs(np.array(restarted) - np.array(recorded)), initial=0.0) <= 0.25
    # SUMO's saved state is not bit-exact for vehicles mid lane change (cm offsets), so only the first
    # seconds replay closely; later traffic may diverge by metres (documented limitation)
    first = min(30, len(log.ego))
    raw = np.array([(r.ego_x_m, r.ego_y_m) for r in records[:first]])
    logged = np.array([(e.x_m, e.y_m) for e in log.ego[:first]])
    assert np.max(np.hypot(*(raw - logged).T)) <= world["max_deviation_from_sumo_m"] + 0.5


def test_sumocfg_scenario_is_recorded(dataset, tmp_path):
    out, manifest = dataset
    map_dir = out / "maps" / "map_000"
    cfg = tmp_path / "scenario.sumocfg"
    cfg.write_text(f"""<configuration><input>
        <net-file value="{map_dir / 'net.net.xml'}"/>
        <route-files value="{map_dir / 'vtypes.add.xml'},{map_dir / 'background.rou.xml'}"/>
        </input></configuration>""")
    result = tmp_path / "cfg_out"
    assert main(["generate", "--out", str(result), "--sumocfg", str(cfg), "--minutes", "0.2", "--seed", "1",
                 "--no-progress"]) == 0
    logs = json.loads((result / "manifest.json").read_text())["logs"]
    assert logs
    assert_drivable(read_log(result / logs[0]["log"]))


def test_bad_inputs_exit_with_a_clear_error(tmp_path, capsys):
    assert main(["generate", "--out", str(tmp_path / "x"), "--net", str(tmp_path / "missing.net.xml")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert main(["generate", "--out", str(tmp_path / "x"), "--maps", "0"]) == 2
    assert "--maps" in capsys.readouterr().err
    bad_cfg = tmp_path / "bad.sumocfg"
    bad_cfg.write_text('<configuration><input><net-file value="gone.net.xml"/></input></configuration>')
    assert main(["generate", "--out", str(tmp_path / "x"), "--sumocfg", str(bad_cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "network file" in err and "Traceback" not in err
    bad_net = tmp_path / "bad.net.xml"
    bad_net.write_text("<net>")
    assert main(["generate", "--out", str(tmp_path / "y"), "--net", str(bad_net), "--no-progress"]) == 2
    assert "cannot read network" in capsys.readouterr().err


def test_reader_rejects_a_non_bag(tmp_path):
    with pytest.raises(LogError, match="metadata.yaml"):
        read_log(tmp_path)


def test_sample_bags_cover_the_required_scenarios():
    manifest = json.loads((SAMPLE_BAGS / "manifest.json").read_text())
    names = {Path(e["log"]).name: e for e in manifest["logs"]}
    assert {"signalised_left_turn", "lane_change", "car_following"} <= set(names)
    assert "left_turn" in names["signalised_left_turn"]["scenario_types"]
    assert "lane_change" in names["lane_change"]["scenario_types"]
    assert "car_following" in names["car_following"]["scenario_types"]
    size = sum(p.stat().st_size for p in SAMPLE_BAGS.rglob("*") if p.is_file())
    assert size < 8e6


@pytest.mark.parametrize("name", ["signalised_left_turn", "lane_change", "car_following"])
def test_sample_bags_read_back_and_are_drivable(name):
    log = read_log(SAMPLE_BAGS / name)
    assert log.lane_map.lanes and log.ego and log.route is not None
    assert_drivable(log)
    map_dir = (SAMPLE_BAGS / name / log.world["map_dir"]).resolve()
    assert (map_dir / "net.net.xml").is_file() and (SAMPLE_BAGS / name / "state.xml.gz").is_file()


def test_sample_left_turn_is_at_a_signal():
    log = read_log(SAMPLE_BAGS / "signalised_left_turn")
    map_dir = (SAMPLE_BAGS / "signalised_left_turn" / log.world["map_dir"]).resolve()
    net = read_net(map_dir / "net.net.xml")
    edges = log.world["ego_plan"]["route_edges"]
    turns = [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)
             if net.getEdge(a).getOutgoing()[net.getEdge(b)][0].getDirection() in "lL"]
    assert turns and all(net.getEdge(a).getOutgoing()[net.getEdge(b)][0].getTLSID() for a, b in turns)
    assert any(light.state.name != "UNKNOWN" for frame in log.lights for light in frame.lights)


def test_user_net_and_pedestrians(dataset, tmp_path):
    out, _ = dataset
    user_net = out / "maps" / "map_000" / "net.net.xml"
    result = tmp_path / "net_out"
    assert main(["generate", "--out", str(result), "--net", str(user_net), "--minutes", "0.2", "--seed", "2",
                 "--no-progress"]) == 0
    logs = json.loads((result / "manifest.json").read_text())["logs"]
    assert logs and (result / "maps" / "map_000" / "net.net.xml").read_bytes() == user_net.read_bytes()
    walkers = tmp_path / "ped_out"
    assert main(["generate", "--out", str(walkers), "--maps", "1", "--minutes", "0.3", "--seed", "2",
                 "--pedestrians", "--no-progress"]) == 0
    manifest = json.loads((walkers / "manifest.json").read_text())
    logs = [read_log(walkers / e["log"]) for e in manifest["logs"]]
    assert logs[0].lane_map.crosswalks
    assert any(o.object_class == "pedestrian" for log in logs for frame in log.objects for o in frame.objects)


def test_sensor_range_noise_and_dropout(tmp_path):
    from vtt_ros.sim.episode import SensorModel, _objects_frame
    from vtt_ros.sim.world import StepRecord

    others = np.array([[10.0, 0, 0, 4.6, 1.8, 5.0, 1], [100.0, 0, 0, 4.6, 1.8, 5.0, 2]] * 50)
    record = StepRecord(0.0, 0, 0, 0, 0, "", np.inf, others, ["car"] * 100, {})
    exact = _objects_frame(1, record, np.zeros(2), SensorModel(range_m=60.0), np.random.default_rng(0))
    assert len(exact.objects) == 50 and all(o.x_m == 10.0 for o in exact.objects)
    noisy = _objects_frame(1, record, np.zeros(2), SensorModel(range_m=60.0, position_noise_m=0.5, dropout_prob=0.5),
                           np.random.default_rng(0))
    assert 10 < len(noisy.objects) < 40
    assert 0.1 < np.std([o.x_m for o in noisy.objects]) < 1.5


def test_given_ego_route_and_undrivable_route(tmp_path, capsys):
    from vtt_ros.sim.net import NetSpec, generate_net

    net = generate_net(NetSpec(lanes_per_direction=2, seed=3), tmp_path / "grid.net.xml")
    base = ["generate", "--net", str(net), "--minutes", "0.3", "--seed", "1", "--no-progress"]
    assert main([*base, "--out", str(tmp_path / "bad"), "--ego-route", "A0B0,C2C1"]) == 2
    err = capsys.readouterr().err
    assert "route cannot be driven" in err and "Traceback" not in err
    assert main([*base, "--out", str(tmp_path / "bad2"), "--ego-route", "A0B0,nowhere"]) == 2
    assert "not in the network" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "ok"), "--ego-route", "A0B0,B0B1,B1B2"]) == 0
    logs = json.loads((tmp_path / "ok" / "manifest.json").read_text())["logs"]
    assert logs and all("left_turn" in e["scenario_types"] for e in logs)
    assert all(read_log(tmp_path / "ok" / e["log"]).world["ego_plan"]["route_edges"] == ["A0B0", "B0B1", "B1B2"]
               for e in logs)


def test_box_overlap_helper():
    box = _corners(0.0, 0.0, 0.3, 4.8, 1.9)
    assert _overlap(box, _corners(1.0, 0.5, -0.2, 4.6, 1.8))
    assert not _overlap(box, _corners(0.0, 3.0, 0.3, 4.8, 1.9))


def test_demand_and_expert_style_are_recorded(dataset):
    out, manifest = dataset
    densities = [m["demand"]["density_vphpkm"] for m in manifest["maps"].values()]
    assert all(40.0 <= d <= 400.0 for d in densities) and len(set(densities)) == 2, "each map its own density"
    assert all(m["demand"]["traffic_mix"]["seed"] for m in manifest["maps"].values())
    for entry in manifest["logs"]:
        log = read_log(out / entry["log"])
        assert log.world["world"]["ego_type"] == entry["ego_type"] and entry["ego_type"]["per_vehicle"]
        assert float(log.metadata["ego_speed_factor"]) == entry["ego_type"]["speed_factor"]
        vtypes = (out / "maps" / entry["map_id"] / "vtypes.add.xml").read_text()
        assert "bg_bicycle_0" in vtypes and "Krauss" in vtypes


def test_the_manifest_names_its_generator_and_a_resume_records_maps_of_another_generator_again(dataset, tmp_path,
                                                                                                capsys):
    from vtt_ros.logs.provenance import generator_version

    out, manifest = dataset
    assert manifest["generator"] == generator_version()
    again = tmp_path / "again"
    argv = ["generate", "--out", str(again), "--seed", "3", "--workers", "1", *ARGS]
    assert main(argv) == 0
    assert "generator: vtt_ros" in capsys.readouterr().out
    done = again / "map_jobs" / "map_000.json"
    saved = json.loads(done.read_text())
    saved["generator"]["code"] = "0" * 16  # as an earlier generator would have left it
    done.write_text(json.dumps(saved))
    kept_bag = next(again / e["log"] / "metadata.yaml" for e in manifest["logs"] if e["map_id"] == "map_001")
    redone_bag = next(again / e["log"] / "metadata.yaml" for e in manifest["logs"] if e["map_id"] == "map_000")
    kept_at, redone_at = kept_bag.stat().st_mtime_ns, redone_bag.stat().st_mtime_ns

    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "1 finished map(s) were made by another generator" in err and "code 0000000000000000" in err
    assert kept_bag.stat().st_mtime_ns == kept_at and redone_bag.stat().st_mtime_ns > redone_at
    assert json.loads(done.read_text())["generator"] == generator_version()
    assert json.loads((again / "manifest.json").read_text()) == manifest  # same generator, same seed: same data


def test_a_held_out_set_puts_every_map_in_test_and_keeps_its_maps_and_traffic(tmp_path):
    from dataclasses import replace

    from vtt_ros.logs.generate import plan_jobs
    from vtt_ros.sim.scenario import RecordingOptions

    split = plan_jobs(tmp_path, 8, 1.0, 31, RecordingOptions(), demand="mixed")
    held_out = plan_jobs(tmp_path, 8, 1.0, 31, RecordingOptions(), demand="mixed", held_out=True)
    assert {job.split for job in held_out} == {"test"}
    assert {job.split for job in split} == {"train", "val", "test"}
    assert [replace(job, split="test") for job in split] == held_out  # the same maps, traffic and seeds


def test_the_held_out_flag_reaches_the_manifest(tmp_path):
    out = tmp_path / "held_out"
    assert main(["generate", "--out", str(out), "--seed", "5", "--held-out", "--maps", "2", "--minutes", "0.2",
                 "--log-seconds", "10", "--no-progress"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert {m["split"] for m in manifest["maps"].values()} == {"test"}
    assert manifest["logs"] and {e["split"] for e in manifest["logs"]} == {"test"}
