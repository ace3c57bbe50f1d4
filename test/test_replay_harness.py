"""vtt-replay end to end on a sample bag: the real stack in log-sim and open-loop, output bags, metrics, loss check."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from msg_adapters import jazzy_typestore
from vtt_ros import topics
from vtt_ros.bev import bev_preset
from vtt_ros.harness.cli import main
from vtt_ros.harness.evaluation import find_logs
from vtt_ros.harness.runner import ReplayLossError, ReplayResult, _route_done, check_no_loss
from vtt_ros.logs.reader import LogError
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.scene import EgoState, Route
from vtt_ros.train.checkpoint import save_checkpoint

BAGS = Path(__file__).resolve().parents[1] / "bags"


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    shutil.copytree(BAGS / "lane_change", tmp / "logs" / "lane_change")
    shutil.copytree(BAGS / "maps", tmp / "logs" / "maps")  # world.json points at ../maps/<map>
    cfg = ModelConfig.from_bev_config(bev_preset("fast"), "tiny")
    save_checkpoint(tmp / "tiny.pt", build_model(cfg), cfg, bev_preset("fast"), {"data_hash": "test"})
    return tmp


def test_log_sim_scores_the_expert_above_a_constant_velocity_planner(setup):
    out = setup / "log_sim"
    code = main([str(setup / "logs"), "--mode", "log-sim", "--out", str(out), "--checkpoint",
                 str(setup / "tiny.pt"), "--planners", "expert", "constant_velocity", "vtt"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    expert = metrics["expert"]["overall"]["driving_score_pct"]
    assert expert == pytest.approx(100.0)
    assert metrics["constant_velocity"]["overall"]["driving_score_pct"] < expert
    assert (out / "summary.md").read_text().count("| constant_velocity |") >= 1
    assert (out / "figures" / "driving_score_per_scenario.png").stat().st_size > 1000
    assert (out / "figures" / "frame_lane_change.png").is_file()
    with AnyReader([out / "bags" / "vtt" / "lane_change"], default_typestore=jazzy_typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    frames = counts[topics.ODOMETRY.name]
    assert frames > 100 and counts[topics.TRAJECTORY.name] == frames and counts[topics.COST_MAPS[0].name] >= frames - 1
    assert counts[topics.ACTUATION.name] >= frames


def test_open_loop_reports_table_one_columns(setup):
    out = setup / "open_loop"
    assert main([str(setup / "logs"), "--mode", "open-loop", "--out", str(out), "--checkpoint",
                 str(setup / "tiny.pt"), "--planners", "constant_velocity", "vtt", "--no-figures",
                 "--max-seconds", "8"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    table = metrics["constant_velocity"]["open_loop"]
    for key in ("ade_3s_m", "fde_6s_m", "crash_rate_3s_pct", "offroad_rate_6s_pct"):
        assert key in table
    assert table["samples"] > 20 and table["fde_6s_m"] > 0
    vtt = metrics["vtt"]["open_loop"]
    assert vtt["samples"] == table["samples"] and 0.0 < vtt["svf_diff_pct"] < 100.0  # from the published cost maps
    assert "SVF diff" in (out / "summary.md").read_text()


def test_pipelined_open_loop_gives_the_lock_step_plans_on_an_isolated_stack(setup):
    from vtt_ros.harness.runner import Harness, StackOptions, StackProcess, run_open_loop

    plans = {}
    for in_flight, isolated in ((1, False), (3, True)):
        options = StackOptions(checkpoint=str(setup / "tiny.pt"), isolated=isolated)
        stack = StackProcess(options, setup / f"stack_{in_flight}.log")
        harness = Harness(setup / f"pipelined_{in_flight}", options.domain_id)
        try:
            harness.wait_ready(stack)
            plans[in_flight] = run_open_loop(harness, stack, setup / "logs" / "lane_change", 4.0, in_flight).plans
        finally:
            harness.close()
            stack.stop()
    assert len(plans[1]) >= 35 and plans[3].keys() == plans[1].keys()
    for stamp, lock_step in plans[1].items():  # same inputs per frame: the same plan, up to float rounding of
        # the model's kernels between two processes (seen: 5e-5 m)
        assert np.abs(plans[3][stamp].xy_m - lock_step.xy_m).max() < 1e-2


def test_a_rerun_into_the_same_out_replaces_its_bags_and_refuses_foreign_folders(setup, capsys):
    out = setup / "rerun"
    args = [str(setup / "logs"), "--mode", "open-loop", "--out", str(out), "--planners", "constant_velocity",
            "--no-figures", "--max-seconds", "2"]
    assert main(args) == 0
    assert main(args) == 0  # (rosbags refuses to write into an existing bag: the earlier one is replaced)
    foreign = setup / "foreign"
    (foreign / "bags" / "constant_velocity" / "lane_change").mkdir(parents=True)
    assert main([*args[:3], "--out", str(foreign), *args[5:]]) == 1
    assert "not an output bag" in capsys.readouterr().err


def test_a_dropped_message_fails_loudly():
    counts = {topics.TRAJECTORY.name: 99, topics.BEV_STATES.name: 100}
    harness = SimpleNamespace(recorder=SimpleNamespace(counts=counts), spin_until=lambda *a: False)
    with pytest.raises(ReplayLossError, match="trajectory"):
        check_no_loss(harness, ReplayResult(), 100)
    counts[topics.TRAJECTORY.name] = 100
    check_no_loss(harness, ReplayResult(), 100)


def test_bad_inputs_are_clear_errors(tmp_path, capsys):
    assert main([str(tmp_path), "--out", str(tmp_path / "o")]) == 1
    assert "no rosbag2 logs" in capsys.readouterr().err
    assert main([str(tmp_path), "--mode", "world-sim", "--out", str(tmp_path / "o")]) == 1


def test_per_map_takes_the_first_logs_of_every_map(tmp_path, capsys):
    logs = [("m1", "test"), ("m1", "test"), ("m1", "test"), ("m2", "train"), ("m2", "test"), ("m3", "test")]
    entries = [{"log": f"logs/{m}_{k}", "map_id": m, "split": split} for k, (m, split) in enumerate(logs)]
    (tmp_path / "manifest.json").write_text(json.dumps({"logs": entries}))
    names = [p.name for p in find_logs(tmp_path, "test", per_map=2)]
    assert names == ["m1_0", "m1_1", "m2_4", "m3_5"]  # the train log of m2 is not one of its test logs
    assert [p.name for p in find_logs(tmp_path, None, per_map=1)] == ["m1_0", "m2_3", "m3_5"]
    assert len(find_logs(tmp_path, None)) == 6
    with pytest.raises(LogError, match="at least 1"):
        find_logs(tmp_path, None, per_map=0)
    bags = tmp_path / "bags"
    (bags / "one").mkdir(parents=True)
    (bags / "one" / "metadata.yaml").write_text("")
    assert main([str(bags), "--per-map", "1", "--out", str(tmp_path / "o")]) == 1
    assert "--per-map needs a folder with manifest.json" in capsys.readouterr().err


def test_world_sim_runs_the_stack_in_the_logs_sumo_world(setup):
    out = setup / "world_sim"
    assert main([str(setup / "logs"), "--mode", "world-sim", "--out", str(out), "--checkpoint",
                 str(setup / "tiny.pt"), "--planners", "constant_velocity", "--no-figures", "--max-seconds", "8",
                 "--timeout-factor", "1.5"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())["constant_velocity"]
    episode = metrics["episodes"][0]
    assert episode["name"] == "lane_change" and 0.0 <= episode["route_completion"] <= 1.0
    assert 0.0 <= episode["progress_at_expert_time"] <= episode["route_completion"]
    assert metrics["overall"]["progress_pct"] is not None
    with AnyReader([out / "bags" / "constant_velocity" / "lane_change"], default_typestore=jazzy_typestore()) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts[topics.OBJECTS.name] == counts[topics.ODOMETRY.name] > 50  # SUMO agents every step
    # the episode may outlast the expert's 8 s (81 steps) by the timeout, unless the route was done first
    assert counts[topics.ODOMETRY.name] == 122 or episode["status"] == "completed"


def test_a_world_sim_episode_ends_when_the_route_is_done():
    done = _route_done(Route(0, np.array([[0.0, 0.0], [100.0, 0.0]])))
    assert not done(EgoState(0, 50.0, 0.0, 0.0)) and not done(EgoState(0, 96.0, 0.0, 0.0))
    assert done(EgoState(0, 97.5, 1.0, 0.0)) and done(EgoState(0, 104.0, 0.0, 0.0))
    assert not done(EgoState(0, 99.0, 9.0, 0.0))  # beside the end, off the route's road (> route_lateral_m)


def test_a_replay_can_run_in_a_chosen_domain_to_be_watched(tmp_path, capsys):
    from vtt_ros.harness.cli import build_parser
    from vtt_ros.harness.evaluation import Evaluation

    args = build_parser().parse_args([str(tmp_path), "--out", str(tmp_path / "o"), "--domain", "42"])
    assert Evaluation(args).stack_options("vtt").domain_id == 42
    default = build_parser().parse_args([str(tmp_path), "--out", str(tmp_path / "o")])
    assert Evaluation(default).stack_options("vtt").domain_id is None  # a private, reserved domain
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--out", str(tmp_path / "o"), "--domain", "300"])
    assert "--domain must be a ROS domain id" in capsys.readouterr().err
