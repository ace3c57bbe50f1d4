"""Benchmark: hybrid planner cost per frame: scoring of 50 proposals (target <= 5 ms) and the whole frame.

Scene: a straight three-lane road (ego in the middle lane at 10 m/s), 20 cars around the ego (some standing, some
moving along their lanes, some in the opposite direction on a fourth lane), a red light 60 m ahead, VTT-sized
cost maps (the 'fast' BEV preset, stride 4) and a route SVF. The 50 proposals are the planner's own (about 49 on
this road) padded by repeating. Rows: scoring (``scorer.score``) with and without the learned cost, and the whole
``HybridPlanner.plan`` (forecast + proposals + bicycle rollout + scoring + selection), hybrid and rules.
Prints a table and writes bench/hybrid.json (with machine info).
Run: .venv/bin/python bench/bench_hybrid.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from vtt_ros.bev import bev_preset
from vtt_ros.geometry import LaneSurface
from vtt_ros.planning.backends import BackendOutput
from vtt_ros.planning.hybrid import HybridConfig, HybridPlanner
from vtt_ros.planning.hybrid.forecast import forecast
from vtt_ros.planning.hybrid.lanes import LaneGraph
from vtt_ros.planning.hybrid.scorer import LocalLanes, ScoreWeights, ScoringContext, score
from vtt_ros.scene import (
    EgoState,
    Lane,
    LaneMap,
    LightState,
    ObjectsFrame,
    ObjectState,
    Route,
    StopLine,
    TrafficLight,
    TrafficLightsFrame,
    VehicleGeometry,
)

TARGET_SCORING_MS = 5.0
PROPOSALS = 50


def scene() -> tuple:
    """(ego, lane map, route, objects, lights, backend output, BEV config) of the benchmark frame."""
    lanes = [Lane(k + 1, [[-100.0, 3.5 * k], [400.0, 3.5 * k]], 3.5, 13.89) for k in range(3)]
    lanes.append(Lane(4, [[400.0, 10.5], [-100.0, 10.5]], 3.5, 13.89))
    stops = [StopLine(10 + k, [[60.0, 3.5 * k - 1.75], [60.0, 3.5 * k + 1.75]], lane_id=k + 1) for k in range(3)]
    lane_map = LaneMap(lanes=lanes, stop_lines=stops)
    rng = np.random.default_rng(0)
    objs = []
    for i in range(20):
        lane = int(rng.integers(0, 4))
        yaw = np.pi if lane == 3 else 0.0
        objs.append(ObjectState(i, "car", float(rng.uniform(-40.0, 90.0)), 3.5 * lane + float(rng.normal(0, 0.2)),
                                yaw, 4.5, 1.9, 1.5, float(rng.choice([0.0, 6.0, 10.0]))))
    lights = TrafficLightsFrame(0, [TrafficLight(10 + k, LightState.RED) for k in range(3)])
    bev_cfg = bev_preset("fast")
    t = 0.5 * np.arange(1, 13)
    vtt = np.stack([10 * t, 0 * t, 0 * t, 10 + 0 * t], axis=1)
    cost = rng.uniform(0.0, 1.0, (12, bev_cfg.height_px // 4, bev_cfg.width_px // 4))
    svf = rng.uniform(0.0, 1.0, (bev_cfg.height_px // 2, bev_cfg.width_px // 2))
    out = BackendOutput(vtt, cost, svf, 4, 2)
    ego = EgoState(0, 0.0, 3.5, 0.0, 10.0)
    return ego, lane_map, Route(0, [[-100.0, 3.5], [400.0, 3.5]]), ObjectsFrame(0, objs), lights, out, bev_cfg


def timed(fns: dict, repeats: int) -> dict:
    """Median / p90 wall ms and median thread-CPU ms of each callable of ``fns``, **interleaved**: every repeat runs
    all of them in a rotating order, so that the machine's drift (a shared VM: the same call took 5.4 and 7.2 ms in
    two back-to-back runs) hits every row alike. The CPU time is what the call costs its own thread (the planner
    runs single-threaded): on a shared machine it does not count the waits for a core, which the wall time does."""
    names = list(fns)
    for name in names:
        fns[name]()  # warm-up
    ms: dict = {name: [] for name in names}
    cpu_ms: dict = {name: [] for name in names}
    for r in range(repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            t0, c0 = time.perf_counter(), time.thread_time()
            fns[name]()
            ms[name].append((time.perf_counter() - t0) * 1e3)
            cpu_ms[name].append((time.thread_time() - c0) * 1e3)
    return {name: {"median_ms": float(np.median(ms[name])), "p90_ms": float(np.percentile(ms[name], 90)),
                   "cpu_median_ms": float(np.median(cpu_ms[name])), "repeats": repeats} for name in names}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--out", default=str(Path(__file__).with_name("hybrid.json")))
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    ego, lane_map, route, objs, lights, out, bev_cfg = scene()
    planner = HybridPlanner(raster=bev_cfg)
    first = planner.plan(ego, lane_map, route, objs, lights, out)
    trajs = np.resize(first.candidates, (PROPOSALS,) + first.candidates.shape[1:])
    graph = LaneGraph(lane_map)
    fc = forecast(objs, graph, ego.stamp_ns, 0.5 * np.arange(1, 13))
    lanes = LocalLanes.around(graph, np.array([ego.x_m, ego.y_m]), 150.0)
    ctx = ScoringContext(ego, VehicleGeometry(), fc, lanes, LaneSurface.from_lane_map(lane_map),
                         planner_route(route), planner._red_lines(ego, lane_map, lights), out, bev_cfg)
    rules_ctx = ScoringContext(**{**ctx.__dict__, "backend": None, "use_learned_cost": False})
    weights = ScoreWeights()
    coarse = ScoreWeights(collision_substeps=1)
    scoring_row = f"scoring {PROPOSALS} proposals (hybrid, learned cost)"
    rows = timed({
        scoring_row: lambda: score(trajs, ctx, weights),
        f"scoring {PROPOSALS} proposals (rules)": lambda: score(trajs, rules_ctx, weights),
        # the same, collisions only at the waypoints (the scorer before sub-step contacts): what they cost
        f"scoring {PROPOSALS} proposals (hybrid, collisions at waypoints only)": lambda: score(trajs, ctx, coarse),
    }, args.repeats)
    rules = HybridPlanner(HybridConfig(mode="rules"))
    n_rules = len(rules.plan(ego, lane_map, route, objs, lights).labels)
    rows.update(timed({
        f"whole frame hybrid ({len(first.labels)} proposals)": lambda: planner.plan(ego, lane_map, route, objs,
                                                                                     lights, out),
        f"whole frame rules ({n_rules} proposals)": lambda: rules.plan(ego, lane_map, route, objs, lights),
    }, max(20, args.repeats // 4)))
    print(f"{'stage':<68} {'median ms':>10} {'p90 ms':>8} {'CPU ms':>8}")
    for name, row in rows.items():
        print(f"{name:<68} {row['median_ms']:>10.2f} {row['p90_ms']:>8.2f} {row['cpu_median_ms']:>8.2f}")
    scoring, scoring_cpu = rows[scoring_row]["median_ms"], rows[scoring_row]["cpu_median_ms"]
    verdict = "met" if scoring <= TARGET_SCORING_MS else "MISSED"
    load = os.getloadavg()[0]
    print(f"target: scoring {PROPOSALS} proposals <= {TARGET_SCORING_MS} ms median (wall): {verdict} ({scoring:.2f} ms;"
          f" thread CPU {scoring_cpu:.2f} ms; load average {load:.1f} on {os.cpu_count()} CPUs)")
    result = {"rows": rows, "target_scoring_ms": TARGET_SCORING_MS, "scoring_target_met": verdict == "met",
              "scoring_cpu_target_met": scoring_cpu <= TARGET_SCORING_MS,
              "load_average_1min": [load_start, load],
              "objects": len(objs.objects), "winner": first.label,
              "machine": {"platform": platform.platform(), "python": platform.python_version(),
                          "cpus": os.cpu_count(), "processor": platform.processor()}}
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


def planner_route(route: Route) -> np.ndarray:
    """The route as the planner scores it (extended at both ends)."""
    from vtt_ros.planning.hybrid.planner import _route_line

    return _route_line(route)


if __name__ == "__main__":
    main()
