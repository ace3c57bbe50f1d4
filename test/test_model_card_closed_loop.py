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
