"""``/planning/candidates`` (visualization_msgs/MarkerArray): the hybrid planner's proposals, for RViz / Foxglove.

One LINE_STRIP per proposal in ``map`` (ns ``candidates``, id = proposal index): coloured from red (total score 0)
to green (the best score of the frame), inadmissible ones grey and thin, the winner wider and opaque. Each
marker's ``text`` holds ``label;term=score;...;total=...`` so a viewer (or a test) can read why it won or lost.
A DELETEALL marker first clears the previous frame's proposals (their number changes from frame to frame).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from msg_adapters.common import color, make_header, make_pose, parse_key_values, xy_to_points
from msg_adapters.factory import MessageFactory

NS_CANDIDATES = "candidates"
LINE_STRIP, ADD, DELETEALL = 4, 0, 3
WINNER_WIDTH_M, CANDIDATE_WIDTH_M = 0.4, 0.1


def candidates_to_markers(paths_xy_m: np.ndarray, labels: Sequence[str], term_scores: Sequence[Mapping[str, float]],
                          admissible: np.ndarray, winner: int, stamp_ns: int, factory: MessageFactory,
                          frame_id: str = "map") -> Any:
    """Proposals ``paths_xy_m [P, T, 2]`` (map) with per-proposal ``term_scores`` (incl. ``total``) -> MarkerArray."""
    header = make_header(factory, stamp_ns, frame_id)
    markers = [factory.new("visualization_msgs/msg/Marker", header=header, ns=NS_CANDIDATES, id=0, action=DELETEALL)]
    totals = np.array([s["total"] for s in term_scores], dtype=np.float64)
    best = float(totals[np.asarray(admissible, bool)].max()) if np.any(admissible) else 1.0
    for k, path in enumerate(paths_xy_m):
        share = float(np.clip(totals[k] / best, 0.0, 1.0)) if best > 0 else 0.0
        rgba = (1.0 - share, share, 0.1, 0.9) if admissible[k] else (0.5, 0.5, 0.5, 0.4)
        width = WINNER_WIDTH_M if k == winner else CANDIDATE_WIDTH_M
        if k == winner:
            rgba = (*rgba[:3], 1.0)
        scores = [f"{name}={value:.3f}" for name, value in term_scores[k].items()]
        label = labels[k].replace(";", ",").replace("=", ":")  # the text's separators
        text = ";".join([label, *scores, f"admissible={int(bool(admissible[k]))}", f"winner={int(k == winner)}"])
        markers.append(factory.new(
            "visualization_msgs/msg/Marker", header=header, ns=NS_CANDIDATES, id=k, type=LINE_STRIP, action=ADD,
            pose=make_pose(factory, 0.0, 0.0, 0.0),
            scale=factory.new("geometry_msgs/msg/Vector3", x=width, y=0.0, z=0.0),
            color=color(factory, *rgba), points=xy_to_points(factory, np.asarray(path, dtype=np.float64)), text=text))
    return factory.new("visualization_msgs/msg/MarkerArray", markers=markers)


def candidates_from_markers(msg: Any) -> list[dict[str, Any]]:
    """The proposals of a candidates MarkerArray: [{label, scores {term: float}, admissible, winner, xy [T, 2]}]."""
    out = []
    for marker in msg.markers:
        if marker.ns != NS_CANDIDATES or int(marker.action) != ADD:
            continue
        label, _sep, rest = marker.text.partition(";")
        values = parse_key_values(rest)
        flags = {k: values.pop(k) == "1" for k in ("admissible", "winner")}
        out.append({"label": label, "scores": {k: float(v) for k, v in values.items()}, **flags,
                    "xy": np.array([[p.x, p.y] for p in marker.points])})
    return out
