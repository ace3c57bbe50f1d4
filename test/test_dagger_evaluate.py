"""The DAgger before / after table (vtt_ros.dagger.evaluate) and its model-card section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vtt_ros import topics
from vtt_ros.dagger.evaluate import comparison, held_out_logs, markdown, one_plan_per_frame
from vtt_ros.model_card import DAGGER_HEADING, dagger_section, with_dagger_section


def episode(name: str, types: list[str], ds: float, collisions: int = 0, status: str = "completed") -> dict:
    return {"name": name, "scenario_types": types, "driving_score": ds, "route_completion": ds,
            "collisions": {"pedestrian": 0, "vehicle": collisions, "static": 0}, "status": status,
            "offroad_time_s": 2.0 if status == "off_road" else 0.0, "end_time_s": 30.0}


def write(out: Path, model: str, episodes: list[dict]) -> None:
    for e in episodes:
        (out / model / e["name"]).mkdir(parents=True)
        (out / model / e["name"] / "metrics.json").write_text(json.dumps({"vtt": {"episodes": [e]}}))


def test_the_table_compares_models_on_the_logs_all_of_them_finished(tmp_path):
    write(tmp_path, "before", [episode("a", ["cruise"], 1.0), episode("b", ["cruise", "left_turn"], 0.6, 1),
                               episode("c", ["left_turn"], 0.2, status="off_road")])
    write(tmp_path, "after", [episode("a", ["cruise"], 1.0), episode("b", ["cruise", "left_turn"], 1.0)])
    table = comparison(tmp_path, ["before", "after"])
    assert table["logs"] == ["a", "b"]  # c is missing for "after": left out for both
    before, after = table["models"]["before"], table["models"]["after"]
    assert before["overall"]["ds_pct"] == pytest.approx(80.0) and after["overall"]["ds_pct"] == pytest.approx(100.0)
    assert before["overall"]["collision_rate_pct"] == pytest.approx(50.0)
    assert after["overall"]["collision_rate_pct"] == 0.0 and after["overall"]["offroad_rate_pct"] == 0.0
    assert before["per_scenario"]["left_turn"]["ds_pct"] == pytest.approx(60.0)
    assert before["per_scenario"]["left_turn"]["routes"] == 1 and before["per_scenario"]["u_turn"]["routes"] == 0
    assert table["models"]["before"]["paired"] == {}
    d = table["models"]["after"]["paired"]["before"]
    assert d["ds_diff_pp"] == pytest.approx(20.0) and d["better_routes"] == 1 and d["worse_routes"] == 0
    assert d["ci95_low_pp"] == pytest.approx(0.0) and d["ci95_high_pp"] == pytest.approx(40.0)
    text = markdown(table)
    assert "DS left_turn (1)" in text and "u_turn" not in text
    assert text.count("\n| before |") == 1 and text.count("\n| after |") == 1


def test_the_card_section_is_replaced_not_duplicated(tmp_path):
    write(tmp_path, "m", [episode("a", ["cruise"], 0.5)])
    table = comparison(tmp_path, ["m"])
    card = "# Card\n\n## Data\n\nx\n\n## Later\n\ny\n"
    once = with_dagger_section(card, dagger_section(table, "first notes"))
    assert once.count(DAGGER_HEADING) == 1 and once.startswith(card.rstrip("\n")) and "first notes" in once
    middle = once.replace("## Data", "## Data") + "\n## After\n\nz\n"
    twice = with_dagger_section(middle, dagger_section(table, "second notes"))
    assert twice.count(DAGGER_HEADING) == 1 and "second notes" in twice and "first notes" not in twice
    assert "## After\n\nz" in twice and "## Later\n\ny" in twice


def test_only_held_out_expert_logs_are_evaluated(tmp_path):
    logs = [{"log": "logs/t0", "split": "test"}, {"log": "logs/v0", "split": "val"},
            {"log": "r/t1", "split": "test", "source": "dagger"}, {"log": "logs/tr", "split": "train"}]
    (tmp_path / "manifest.json").write_text(json.dumps({"logs": logs}))
    assert held_out_logs(tmp_path / "manifest.json") == [tmp_path / "logs/t0"]


def test_a_bag_with_plans_of_a_foreign_stack_is_not_accepted(tmp_path):
    def bag(run: str, plans: int) -> Path:
        path = tmp_path / run / "bags" / "vtt" / "log"
        path.mkdir(parents=True)
        entries = [{"topic_metadata": {"name": n}, "message_count": c} for n, c in
                  ((topics.ODOMETRY.name, 301), (topics.TRAJECTORY.name, plans), (topics.BEV_STATES.name, 301))]
        (path / "metadata.yaml").write_text(json.dumps({"rosbag2_bagfile_information":
                                                        {"topics_with_message_count": entries}}))
        return tmp_path / run

    assert one_plan_per_frame(bag("clean", 301))
    assert not one_plan_per_frame(bag("crosstalk", 362))
    assert not one_plan_per_frame(tmp_path / "nothing_recorded")
