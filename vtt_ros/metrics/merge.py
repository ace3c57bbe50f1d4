"""Merge the ``metrics.json`` of several closed-loop runs into one, re-scored from their episodes (ROS-free).

Why: an evaluation set made of several folders (e.g. the dense-traffic maps, one ``vtt-replay`` run each) needs one
table. Averaging the runs' summaries would weigh the runs, not the routes; this rebuilds every episode's measures
(:class:`~vtt_ros.metrics.episode.EpisodeMetrics`) and scores them together with :func:`~vtt_ros.metrics.score.score`,
exactly as one run over all the routes would. Episode names get their run's label as a prefix (``map_003/...``),
since runs in different folders may reuse names.

``python -m vtt_ros.metrics.merge --out OUT.json LABEL=RUN/metrics.json ...``

``--join``: the other way round, runs of *different planners on the same routes* (e.g. a planner added in a
later session) become one file with every planner, each planner's results as its run scored them; refused when
a planner is in two runs, the routes differ, or the score configurations differ. ``--join --replace``: a planner
in several runs is taken from the last of them (a re-run after a change replaces the earlier one), and said so.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from vtt_ros.metrics.episode import CollisionEvent, EpisodeMetrics, RedLightEvent
from vtt_ros.metrics.score import ScoreConfig, safe_stop_totals, score

_EPISODE_FIELDS = {f.name for f in fields(EpisodeMetrics)}
_RUN_KEYS = {"failed_episodes"}  # top-level keys that are not planners


def episode_from_dict(row: dict[str, Any]) -> EpisodeMetrics:
    """An episode row of ``metrics.json`` (``EpisodeMetrics.to_dict`` + its score) back to its measures."""
    missing = _EPISODE_FIELDS - set(row) - {"progress_at_expert_time", "free_road_speed_ratio"}
    if missing:
        raise ValueError(f"episode {row.get('name', '?')} lacks {sorted(missing)}: not a vtt-replay metrics.json row")
    values = {k: v for k, v in row.items() if k in _EPISODE_FIELDS}
    values["scenario_types"] = tuple(values["scenario_types"])
    values["collision_events"] = [CollisionEvent(**e) for e in values["collision_events"]]
    values["red_light_events"] = [RedLightEvent(**e) for e in values["red_light_events"]]
    return EpisodeMetrics(**values)


def merge_runs(runs: Sequence[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """``[(label, metrics.json content)]`` -> one ``metrics.json`` content over all their episodes.

    Every run must hold the same planners and score configuration (else ``ValueError``: a merged table would mix
    what it compares). Safe-stop counts add up; replay timings add up; ``open_loop`` (per-run plan statistics,
    empty in closed loop) is dropped.
    """
    if not runs:
        raise ValueError("nothing to merge")
    planner_lists = {label: [k for k in m if k not in _RUN_KEYS] for label, m in runs}
    first_label, first = next(iter(planner_lists.items()))  # the merged file keeps the first run's order
    for label, planners in planner_lists.items():
        if set(planners) != set(first):
            raise ValueError(f"runs hold different planners: {first_label} {sorted(first)}, {label} {sorted(planners)}")
    merged: dict[str, Any] = {}
    for planner in first:
        merged[planner] = _merge_planner(planner, runs)
    merged["failed_episodes"] = [{**f, "label": label} for label, m in runs for f in m.get("failed_episodes", [])]
    return merged


def join_planners(runs: Sequence[tuple[str, dict[str, Any]]], replaced: list[str] | None = None) -> dict[str, Any]:
    """``[(label, metrics.json content)]`` of different planners on the same routes -> one ``metrics.json``
    content with every planner (in run order), unchanged. ``ValueError`` when a planner is in two runs (unless a
    ``replaced`` list is given: then the later run's is kept and the list gets a line saying so), a planner's
    routes (episode names) differ from the first planner's, or the score configurations differ."""
    if not runs:
        raise ValueError("nothing to join")
    joined: dict[str, Any] = {}
    where: dict[str, str] = {}
    for label, metrics in runs:
        for planner, result in metrics.items():
            if planner in _RUN_KEYS:
                continue
            if planner in joined:
                if replaced is None:
                    raise ValueError(f"{planner} is in two runs ({where[planner]}, {label}): join different "
                                     "planners (or --replace to take the later run's)")
                replaced.append(f"{planner}: {label} replaces {where[planner]}")
            joined[planner], where[planner] = result, label
    if not joined:
        raise ValueError("no planner in any run")
    routes = {p: sorted(e["name"] for e in r.get("episodes", [])) for p, r in joined.items()}
    first = next(iter(routes))
    for planner, names in routes.items():
        if names != routes[first]:
            differ = sorted(set(names) ^ set(routes[first]))
            raise ValueError(f"{planner} ({where[planner]}) and {first} ({where[first]}) were not scored on the same "
                             f"routes ({len(differ)} differ, e.g. {differ[:3]}): a joined table would compare "
                             "different routes")
    configs = {json.dumps(r.get("config", {}), sort_keys=True) for r in joined.values()}
    if len(configs) > 1:
        raise ValueError(f"the runs were scored with different configurations: {sorted(configs)}")
    joined["failed_episodes"] = [{**f, "label": label} for label, m in runs for f in m.get("failed_episodes", [])]
    return joined


def _merge_planner(planner: str, runs: Sequence[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    configs = {json.dumps(m[planner].get("config", {}), sort_keys=True) for _label, m in runs}
    if len(configs) > 1:
        raise ValueError(f"{planner}: the runs were scored with different configurations: {sorted(configs)}")
    episodes = []
    for label, m in runs:
        for row in m[planner].get("episodes", []):
            episodes.append(episode_from_dict({**row, "name": f"{label}/{row['name']}"}))
    if not episodes:
        raise ValueError(f"{planner}: no episodes in any run")
    out = score(episodes, ScoreConfig(**json.loads(configs.pop())))
    overalls = [m[planner].get("overall", {}) for _label, m in runs]
    if any("reported_frames" in o for o in overalls):
        out["overall"].update(_merged_safe_stops(overalls))
    timings = [m[planner]["replay"] for _label, m in runs if "replay" in m[planner]]
    if timings:
        wall_s, sim_s = sum(t["wall_s"] for t in timings), sum(t["sim_s"] for t in timings)
        out["replay"] = {"wall_s": wall_s, "sim_s": sim_s, "x_real_time": sim_s / max(wall_s, 1e-9)}
    return out


def _merged_safe_stops(overalls: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The safe-stop summary of runs taken together: their frames and reasons add up."""
    reasons: Counter[str] = Counter()
    for o in overalls:
        reasons.update(o.get("safe_stop_reasons", {}))
    return safe_stop_totals(reasons, sum(o.get("reported_frames", 0) for o in overalls))


def parse_runs(specs: Sequence[str]) -> list[tuple[str, dict[str, Any]]]:
    """``LABEL=PATH`` (or a bare PATH: its folder's name is the label) -> ``[(label, content)]``."""
    runs = []
    for spec in specs:
        # a path may hold '=' itself: an existing path is a bare path, else the label ends at the first '='
        label, _, path_text = ("", "", spec) if Path(spec).exists() or "=" not in spec else spec.partition("=")
        path = Path(path_text)
        if path.is_dir():
            path = path / "metrics.json"
        if not path.is_file():
            raise ValueError(f"{spec}: no such metrics.json")
        try:
            content = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not JSON ({err})") from err
        runs.append((label or path.parent.name, content))
    labels = [label for label, _m in runs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"two runs share a label: {labels}; name them LABEL=PATH")
    return runs


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vtt_ros.metrics.merge", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="[LABEL=]METRICS_JSON",
                        help="a vtt-replay metrics.json (or its folder); LABEL prefixes its episode names")
    parser.add_argument("--out", type=Path, required=True, help="where to write the merged metrics.json")
    parser.add_argument("--join", action="store_true",
                        help="the runs hold different planners on the same routes: one file with all of them")
    parser.add_argument("--replace", action="store_true",
                        help="with --join: a planner in several runs is taken from the last one (a re-run)")
    args = parser.parse_args(argv)
    if args.replace and not args.join:
        parser.error("--replace only goes with --join")
    replaced: list[str] | None = [] if args.replace else None
    try:
        runs = parse_runs(args.runs)
        merged = join_planners(runs, replaced) if args.join else merge_runs(runs)
    except ValueError as err:
        parser.error(str(err))
    for line in replaced or []:
        print(f"replaced {line}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(merged, indent=2))
    routes = {p: r["overall"]["episodes"] for p, r in merged.items() if p not in _RUN_KEYS}
    print(f"wrote {args.out}: {len(args.runs)} runs, routes per planner {routes}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
