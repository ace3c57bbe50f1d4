"""The same vtt-replay command twice gives identical plans, commands and metrics (open loop and closed loop)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from msg_adapters import jazzy_typestore
from vtt_ros import topics
from vtt_ros.harness.cli import main

BAGS = Path(__file__).resolve().parents[1] / "bags"
COMPARED = (topics.TRAJECTORY.name, topics.ACTUATION.name, topics.BEV_STATES.name)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("determinism")
    shutil.copytree(BAGS / "signalised_left_turn", root / "logs" / "signalised_left_turn")
    shutil.copytree(BAGS / "maps", root / "logs" / "maps")
    return root


def _outputs(bag: Path) -> dict[str, dict[int, np.ndarray]]:
    """topic -> stamp -> the message's numbers (poses of a path, positions of a JointState); for /diagnostics:
    plan stamp -> planner_node's per-frame report without its timings."""
    out: dict[str, dict[int, np.ndarray]] = {t: {} for t in (*COMPARED, topics.DIAGNOSTICS_TOPIC.name)}
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        for connection, _t, raw in reader.messages([c for c in reader.connections if c.topic in out]):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == topics.DIAGNOSTICS_TOPIC.name:
                for status in msg.status:
                    values = {kv.key: kv.value for kv in status.values if not kv.key.endswith("_ms")}
                    if status.name == "vtt_ros/planner_node" and "plan_stamp_ns" in values:
                        out[connection.topic][int(values["plan_stamp_ns"])] = values
                continue
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if connection.topic == topics.TRAJECTORY.name:
                values = np.array([[p.pose.position.x, p.pose.position.y, p.pose.orientation.z,
                                    p.pose.orientation.w] for p in msg.poses])
            else:
                values = np.asarray(msg.position, dtype=np.float64)
            out[connection.topic][stamp] = values
    return out


def _scores(metrics_file: Path) -> dict:
    """metrics.json without the wall-clock figures (those differ run to run by nature)."""
    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in ("timing", "wall_s", "x_real_time")}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value
    return strip(json.loads(metrics_file.read_text()))


@pytest.mark.parametrize("mode", ["log-sim", "open-loop"])
def test_two_runs_of_the_same_replay_are_identical(logs, mode):
    runs = []
    for k in range(2):
        out = logs / f"{mode}_{k}"
        assert main([str(logs / "logs"), "--mode", mode, "--out", str(out), "--planners", "vtt",
                     "--max-seconds", "4", "--no-figures"]) == 0
        runs.append((_outputs(out / "bags" / "vtt" / "signalised_left_turn"), _scores(out / "metrics.json")))
    (first, first_scores), (second, second_scores) = runs
    assert first_scores == second_scores
    for topic in COMPARED:
        if mode == "open-loop" and topic == topics.ACTUATION.name:
            continue  # open loop: the controller's commands are not part of the replay's result
        assert len(first[topic]) >= 30, topic
        assert first[topic].keys() == second[topic].keys(), topic
        differing = [s for s in first[topic] if not np.array_equal(first[topic][s], second[topic][s])]
        assert differing == [], f"{topic}: {len(differing)} messages differ, first at stamp {differing[:1]}"
    reports = topics.DIAGNOSTICS_TOPIC.name  # the planner's report of every frame is in the bag, and the same
    assert first[reports].keys() == first[topics.TRAJECTORY.name].keys() and first[reports] == second[reports]
