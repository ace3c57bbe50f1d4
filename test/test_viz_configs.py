"""The shipped RViz2 config and Foxglove layout name only topics the stack has, with a matching QoS."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from vtt_ros import topics

VIZ = Path(topics.__file__).resolve().parent / "resources" / "viz"
KNOWN = {t.name: t for t in vars(topics).values() if isinstance(t, topics.Topic)}
KNOWN.update({t.name: t for t in topics.GRIDS})


def _rviz_displays() -> list[dict]:
    config = yaml.safe_load((VIZ / "vtt_ros.rviz").read_text())
    return config["Visualization Manager"]["Displays"]


def test_every_rviz_topic_exists_and_latched_ones_are_subscribed_transient_local():
    displays = _rviz_displays()
    assert len(displays) >= 8
    for display in displays:
        name = display["Topic"]["Value"]
        assert name in KNOWN, f"RViz display {display['Name']!r} names unknown topic {name}"
        durability = display["Topic"]["Durability Policy"]
        if KNOWN[name].qos == topics.LATCHED:
            assert durability == "Transient Local", f"{name} is latched: a late RViz would miss it"


def test_rviz_shows_what_the_user_guide_promises():
    shown = {d["Topic"]["Value"] for d in _rviz_displays()}
    for topic in (topics.BEV_RGB, topics.COST_MAP_AGGREGATED, topics.ROUTE_SVF, topics.TRAJECTORY, topics.MAP,
                  topics.PREDICTED_PATH, topics.OBJECTS):
        assert topic.name in shown


def _foxglove_topics(layout: dict) -> set[str]:
    names = set()
    for panel in layout["configById"].values():
        names |= set(panel.get("topics", {}))
        names |= {panel[k] for k in ("topicToRender", "topicPath") if k in panel}
        names |= {panel["imageMode"]["imageTopic"]} if "imageMode" in panel else set()
        names |= {p["value"].split(".", 1)[0] for p in panel.get("paths", [])}
    return names


def _panel_ids(node: object) -> set[str]:
    if isinstance(node, str):
        return {node}
    return _panel_ids(node["first"]) | _panel_ids(node["second"])


def test_every_foxglove_topic_exists_and_every_panel_is_placed():
    layout = json.loads((VIZ / "vtt_ros.foxglove.json").read_text())
    names = _foxglove_topics(layout)
    assert names - set(KNOWN) == set(), f"unknown topics in the Foxglove layout: {names - set(KNOWN)}"
    assert {topics.CMD_TWIST.name, topics.ACTUATION.name, topics.DIAGNOSTICS_TOPIC.name} <= names
    assert _panel_ids(layout["layout"]) == set(layout["configById"])
