"""Merging closed-loop runs (vtt_ros.metrics.merge): the merged table equals one scoring of all the routes."""

from __future__ import annotations

import json

import pytest

from vtt_ros.metrics.episode import CollisionEvent, EpisodeMetrics, RedLightEvent
from vtt_ros.metrics.merge import episode_from_dict, join_planners, main, merge_runs
from vtt_ros.metrics.score import ScoreConfig, score


def _episode(name, types, rc, veh=0, red=0, free_road=None) -> EpisodeMetrics:
    events = [CollisionEvent(time_s=3.0 + k, track_id=7 + k, collision_class="vehicle", object_class="car")
              for k in range(veh)]
    reds = [RedLightEvent(time_s=5.0, stop_line_id=2)] * red
    return EpisodeMetrics(
        name=name, scenario_types=tuple(types), status="completed" if rc == 1.0 else "log_ended",
        end_time_s=20.0, route_length_m=100.0, progress_m=100.0 * rc, route_completion=rc, distance_m=100.0 * rc,
        collisions={"pedestrian": 0, "vehicle": veh, "static": 0}, collision_events=events,
        red_light_violations=red, red_light_events=reds, offroad_time_s=0.5, max_route_deviation_m=0.3,
        blocked_max_s=0.0, speed_excess_mean_mps=0.1, speed_excess_max_mps=0.4, speeding_time_s=1.0,
        max_abs_lon_accel_mps2=1.5, max_abs_lon_jerk_mps3=2.0, max_abs_lat_accel_mps2=1.0,
        max_abs_yaw_rate_radps=0.2, comfortable=rc > 0.5, progress_at_expert_time=rc, free_road_speed_ratio=free_road)


def _run(episodes_by_planner, stops=None):
    """A vtt-replay-like metrics.json content: score() per planner, plus safe-stop counts and timings."""
    out = {}
    for planner, episodes in episodes_by_planner.items():
        out[planner] = json.loads(json.dumps(score(episodes)))  # through JSON, as read from disk
        frames, stopped, reasons = (stops or {}).get(planner, (100, 0, {}))
        out[planner]["overall"].update({"safe_stop_frames_pct": 100.0 * stopped / frames, "safe_stop_frames": stopped,
                                        "reported_frames": frames, "safe_stop_reasons": reasons})
        out[planner]["replay"] = {"wall_s": 10.0, "sim_s": 20.0, "x_real_time": 2.0}
        out[planner]["open_loop"] = {}
    out["failed_episodes"] = []
    return out


A = {"hybrid": [_episode("log_0", ["cruise"], 1.0, free_road=0.98), _episode("log_1", ["left_turn"], 0.6, veh=1)],
     "vtt": [_episode("log_0", ["cruise"], 0.9, red=1), _episode("log_1", ["left_turn"], 0.3, veh=2)]}
B = {"hybrid": [_episode("log_0", ["car_following", "cruise"], 0.8, free_road=0.9)],
     "vtt": [_episode("log_0", ["car_following", "cruise"], 0.5, free_road=0.7)]}


def test_an_episode_row_reads_back_to_the_same_measures():
    original = A["vtt"][1]
    row = json.loads(json.dumps(score([original])))["episodes"][0]
    assert episode_from_dict(row) == original


def test_merged_runs_score_like_one_run_over_all_routes():
    merged = merge_runs([("map_a", _run(A, {"vtt": (100, 10, {"collision": 10})})),
                         ("map_b", _run(B, {"vtt": (50, 5, {"collision": 3, "off-road": 2})}))])
    for planner in ("hybrid", "vtt"):
        together = score(A[planner] + B[planner])
        assert merged[planner]["overall"]["driving_score_pct"] == pytest.approx(
            together["overall"]["driving_score_pct"])
        assert merged[planner]["per_scenario"].keys() == together["per_scenario"].keys()
        for name, summary in together["per_scenario"].items():
            assert merged[planner]["per_scenario"][name]["driving_score_pct"] == pytest.approx(
                summary["driving_score_pct"])
        assert merged[planner]["overall"]["episodes"] == 3
        assert merged[planner]["replay"]["wall_s"] == 20.0
    # the names that both folders use stay apart
    assert [e["name"] for e in merged["vtt"]["episodes"]] == ["map_a/log_0", "map_a/log_1", "map_b/log_0"]
    # safe stops add up over frames, not over runs
    vtt = merged["vtt"]["overall"]
    assert vtt["safe_stop_frames"] == 15 and vtt["reported_frames"] == 150
    assert vtt["safe_stop_frames_pct"] == pytest.approx(10.0)
    assert vtt["safe_stop_reasons"] == {"collision": 13, "off-road": 2}
    assert [k for k in merged if k != "failed_episodes"] == ["hybrid", "vtt"]  # the runs' order, not sorted
    reordered = merge_runs([("map_b", dict(reversed(list(_run(B).items())))), ("map_a", _run(A))])
    assert [k for k in reordered if k != "failed_episodes"] == ["vtt", "hybrid"]
    assert merged["vtt"]["overall"]["collisions_vehicle"] == 2


def test_runs_that_do_not_match_are_refused():
    with pytest.raises(ValueError, match="different planners"):
        merge_runs([("a", _run(A)), ("b", _run({"hybrid": B["hybrid"]}))])
    other = _run(B)
    other["vtt"]["config"] = json.loads(json.dumps(score(B["vtt"], ScoreConfig(vehicle_penalty=0.5))))["config"]
    with pytest.raises(ValueError, match="different configurations"):
        merge_runs([("a", _run(A)), ("b", other)])
    with pytest.raises(ValueError, match="not a vtt-replay"):
        episode_from_dict({"name": "x", "route_completion": 1.0})


def test_cli_writes_the_merged_file_and_names_runs_by_folder(tmp_path, capsys):
    for name, run in (("map_a", A), ("map_b", B)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(json.dumps(_run(run)))
    out = tmp_path / "merged" / "metrics.json"
    assert main([str(tmp_path / "map_a"), f"dense_b={tmp_path / 'map_b' / 'metrics.json'}", "--out", str(out)]) == 0
    merged = json.loads(out.read_text())
    assert merged["hybrid"]["episodes"][-1]["name"] == "dense_b/log_0"
    assert "routes per planner" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([str(tmp_path / "map_a"), str(tmp_path / "map_a"), "--out", str(out)])  # same label twice
    assert "share a label" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(tmp_path / "nope"), "--out", str(out)])
    assert "no such metrics.json" in capsys.readouterr().err


def test_runs_of_other_planners_on_the_same_routes_join_into_one_table(tmp_path):
    first = _run({"hybrid": A["hybrid"]})
    later = _run({"rules": [_episode("log_1", ["left_turn"], 0.8), _episode("log_0", ["cruise"], 1.0)],
                  "expert": [_episode("log_0", ["cruise"], 1.0), _episode("log_1", ["left_turn"], 1.0)]})
    later["failed_episodes"] = [{"planner": "rules", "log": "x", "reason": "r"}]
    joined = join_planners([("s13", first), ("s14", later)])
    assert [k for k in joined if k != "failed_episodes"] == ["hybrid", "rules", "expert"]
    assert joined["hybrid"] == first["hybrid"] and joined["rules"] == later["rules"]  # as their runs scored them
    assert joined["failed_episodes"] == [{"planner": "rules", "log": "x", "reason": "r", "label": "s14"}]
    with pytest.raises(ValueError, match="hybrid is in two runs"):
        join_planners([("a", first), ("b", _run({"hybrid": A["hybrid"]}))])
    with pytest.raises(ValueError, match="not scored on the same routes"):
        join_planners([("a", first), ("b", _run({"rules": B["hybrid"]}))])
    other = _run({"rules": A["vtt"]})
    other["rules"]["config"] = json.loads(json.dumps(score(A["vtt"], ScoreConfig(vehicle_penalty=0.5))))["config"]
    with pytest.raises(ValueError, match="different configurations"):
        join_planners([("a", first), ("b", other)])
    for name, run in (("s13", first), ("s14", later)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(json.dumps(run))
    out = tmp_path / "joined.json"
    assert main(["--join", str(tmp_path / "s13"), str(tmp_path / "s14"), "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == joined


def test_a_rerun_of_a_planner_replaces_it_only_when_asked(tmp_path, capsys):
    first = _run({"hybrid": A["hybrid"], "vtt": A["vtt"]})
    rerun = _run({"vtt": [_episode("log_0", ["cruise"], 0.3), _episode("log_1", ["left_turn"], 0.2)]})
    with pytest.raises(ValueError, match="vtt is in two runs"):
        join_planners([("s13", first), ("s16", rerun)])
    said: list[str] = []
    joined = join_planners([("s13", first), ("s16", rerun)], replaced=said)
    assert joined["vtt"] == rerun["vtt"] and joined["hybrid"] == first["hybrid"]
    assert said == ["vtt: s16 replaces s13"]
    for name, run in (("s13", first), ("s16", rerun)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.json").write_text(json.dumps(run))
    out = tmp_path / "joined.json"
    assert main(["--join", "--replace", str(tmp_path / "s13"), str(tmp_path / "s16"), "--out", str(out)]) == 0
    assert "replaced vtt: s16 replaces s13" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--replace", str(tmp_path / "s13"), "--out", str(out)])  # --replace without --join
