"""MODEL_CARD closed_loop rows and section from a vtt-replay metrics.json."""

from __future__ import annotations

import json

import pytest

from vtt_ros.model_card import CLOSED_LOOP_HEADING, closed_loop_rows, main


def _episode(name: str, collisions: int) -> dict:
    return {"name": name, "collisions": {"vehicle": collisions, "pedestrian": 0, "static": 0}}


METRICS = {
    "hybrid": {"overall": {"driving_score_pct": 80.0, "route_completion_pct": 82.0, "progress_pct": 81.0,
                           "safe_stop_frames_pct": 0.0},
               "per_scenario": {"cruise": {"driving_score_pct": 75.0}},
               "episodes": [_episode("a", 0), _episode("b", 2), _episode("c", 0), _episode("d", 0)]},
    "expert": {"overall": {"driving_score_pct": 100.0, "route_completion_pct": 100.0, "progress_pct": 100.0},
               "per_scenario": {"cruise": {"driving_score_pct": 100.0}}, "episodes": [_episode("a", 0)]},
}


def test_rows_count_routes_with_a_collision_and_keep_per_scenario_scores():
    rows = {r["planner"]: r for r in closed_loop_rows(METRICS)}
    assert rows["hybrid"]["collision_rate_pct"] == pytest.approx(25.0)  # 1 route of 4, however many contacts
    assert rows["hybrid"]["per_scenario"] == {"cruise": 75.0}
    assert rows["expert"]["safe_stop_frames_pct"] is None and rows["expert"]["collision_rate_pct"] == 0.0


def test_vtt_replays_failed_episodes_list_is_not_read_as_a_planner():
    rows = closed_loop_rows({**METRICS, "failed_episodes": []})  # as every vtt-replay metrics.json has it
    assert [r["planner"] for r in rows] == ["hybrid", "expert"]


def test_the_card_section_is_replaced_not_appended_twice(tmp_path):
    card, metrics = tmp_path / "MODEL_CARD.md", tmp_path / "metrics.json"
    card.write_text("# card\n\n## Other\n\ntext\n")
    metrics.write_text(json.dumps(METRICS))
    for _ in range(2):
        assert main(["--out", str(card), "--closed-loop", str(metrics)]) == 0
    text = card.read_text()
    assert text.count(CLOSED_LOOP_HEADING) == 1 and "## Other" in text and "| hybrid | 80.0 |" in text
    assert json.loads(card.with_suffix(".json").read_text())["closed_loop"][0]["planner"] == "hybrid"


def test_a_dense_traffic_run_adds_a_second_table_and_its_own_rows(tmp_path):
    card, metrics, dense = tmp_path / "MODEL_CARD.md", tmp_path / "metrics.json", tmp_path / "dense.json"
    card.write_text("# card\n")
    metrics.write_text(json.dumps(METRICS))
    dense_metrics = json.loads(json.dumps(METRICS))
    dense_metrics["hybrid"]["overall"]["driving_score_pct"] = 61.5
    dense.write_text(json.dumps(dense_metrics))
    assert main(["--out", str(card), "--closed-loop", str(metrics), "--closed-loop-dense", str(dense)]) == 0
    text = card.read_text()
    assert text.index("Test maps:") < text.index("| hybrid | 80.0 |") < text.index("Dense traffic:") \
        < text.index("| hybrid | 61.5 |")
    payload = json.loads(card.with_suffix(".json").read_text())
    assert payload["closed_loop_dense"][0]["ds_pct"] == 61.5 and payload["closed_loop"][0]["ds_pct"] == 80.0
    assert main(["--out", str(card), "--closed-loop", str(metrics)]) == 0  # a later run without a dense set
    assert "Dense traffic:" not in card.read_text()
    assert "closed_loop_dense" not in json.loads(card.with_suffix(".json").read_text())
    unseen_metrics = json.loads(json.dumps(METRICS))
    unseen_metrics["hybrid"]["overall"]["driving_score_pct"] = 70.5
    unseen = tmp_path / "unseen.json"
    unseen.write_text(json.dumps(unseen_metrics))
    assert main(["--out", str(card), "--closed-loop", str(metrics), "--closed-loop-dense", str(dense),
                 "--closed-loop-unseen", str(unseen)]) == 0
    text = card.read_text()
    assert text.index("Dense traffic:") < text.index("Unseen maps") < text.index("| hybrid | 70.5 |")
    assert json.loads(card.with_suffix(".json").read_text())["closed_loop_unseen"][0]["ds_pct"] == 70.5
    assert main(["--out", str(card), "--closed-loop", str(metrics)]) == 0
    assert "closed_loop_unseen" not in json.loads(card.with_suffix(".json").read_text())


def _model_run(ds_all: float, ds_turn: float, collided_turn: bool) -> dict:
    """A vtt-replay metrics.json of one learned planner: routes a (cruise) and b (cruise + left turn)."""
    a = {**_episode("a", 0), "scenario_types": ["cruise"]}
    b = {**_episode("b", 1 if collided_turn else 0), "scenario_types": ["cruise", "left_turn"]}
    return {"vtt": {"overall": {"driving_score_pct": ds_all, "route_completion_pct": 90.0,
                                "free_road_speed_pct": 93.0},
                    "per_scenario": {"cruise": {"driving_score_pct": ds_all, "route_completion_pct": 90.0},
                                     "left_turn": {"driving_score_pct": ds_turn, "route_completion_pct": 70.0}},
                    "episodes": [a, b]},
            "failed_episodes": []}


def test_per_model_rows_count_collisions_within_each_scenario_type(tmp_path):
    from vtt_ros.model_card import CLOSED_LOOP_MODELS_HEADING, closed_loop_model_rows

    rows = {(r["model"], r["scenario"]): r for r in closed_loop_model_rows(
        {"vtt": _model_run(80.0, 60.0, True), "p2t": _model_run(70.0, 65.0, False)})}
    assert rows[("vtt", "left_turn")]["collision_rate_pct"] == 100.0  # its one left-turn route collided
    assert rows[("vtt", "cruise")]["collision_rate_pct"] == 50.0 and rows[("vtt", "all")]["episodes"] == 2
    assert rows[("p2t", "left_turn")]["collision_rate_pct"] == 0.0 and rows[("p2t", "left_turn")]["ds_pct"] == 65.0
    assert rows[("vtt", "left_turn")]["rc_pct"] == 70.0
    card, vtt, p2t = tmp_path / "MODEL_CARD.md", tmp_path / "vtt.json", tmp_path / "p2t.json"
    card.write_text("# card\n")
    vtt.write_text(json.dumps(_model_run(80.0, 60.0, True)))
    p2t.write_text(json.dumps(_model_run(70.0, 65.0, False)))
    for _ in range(2):
        assert main(["--out", str(card), "--closed-loop-models", f"vtt={vtt}", f"p2t={p2t}"]) == 0
    text = card.read_text()
    assert text.count(CLOSED_LOOP_MODELS_HEADING) == 1 and "| vtt | 80.0 | 80.0 | 60.0 |" in text
    saved = json.loads(card.with_suffix(".json").read_text())["closed_loop_models"]
    assert {(r["model"], r["scenario"]) for r in saved} == set(rows)


def test_a_per_model_run_with_several_planners_or_a_missing_file_is_refused(tmp_path, capsys):
    two = tmp_path / "two.json"
    two.write_text(json.dumps(METRICS))
    card = tmp_path / "MODEL_CARD.md"
    card.write_text("# card\n")
    with pytest.raises(SystemExit):
        main(["--out", str(card), "--closed-loop-models", f"vtt={two}"])
    assert "one learned planner per model" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--out", str(card), "--closed-loop-models", f"vtt={tmp_path / 'nope.json'}"])
    assert "MODEL=METRICS_JSON" in capsys.readouterr().err
