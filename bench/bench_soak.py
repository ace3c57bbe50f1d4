"""Soak: run the live stack for ``--minutes`` on real-time input and watch memory, losses, latency and commands.

A sample log is played in a loop (restamped to "now") at ``--rate-hz`` into ``vtt-stack`` (``--stack isolated``
by default: one process per node, as a vehicle would run it) in its live configuration: wall clock, bev_node with
its default trigger (one frame per odometry stamp; ``--trigger timer``: its ``raster_rate_hz`` timer),
controller_node on its 20 Hz timer (not lock-step). Every ``--sample-s`` the resident memory (VmRSS) of each
process and the machine's load average are read from /proc.

Reported (table on stdout, everything in ``--out`` JSON):
- RSS per process over time and its growth in MB/min (a least-squares slope; the first sample is skipped: the
  model and the DDS buffers are still settling); target < 1 MB/min per node;
- frames lost at each stage: sent -> drawn (bev_node's /planning/bev_states) -> planned (/planning/trajectory)
  -> tracked (a /control/actuation command stamped between the plan's arrival and the next plan's, as the soak
  sees them: the controller used it); each stage's loss is of what reached it; target <= 0.1 % lost at 10 Hz
  (bev_node: the issue's target; planner and controller: their CPU share on a loaded machine decides);
- input -> plan latency percentiles (p50 / p95 / p99, ms), commands per second (target: the controller's 20 Hz);
- crashes: node restarts by the supervisor (``exited with code`` in the stack's log) and whether it still runs.

Run: .venv/bin/python bench/bench_soak.py [--minutes 10] [--rate-hz 10] [--stack isolated|one-process]
     [--trigger odometry|timer] [--out bench/soak.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from rclpy.qos import QoSProfile

import msg_adapters as ma
from bench.bench_stack_latency import VEHICLE_OUTPUTS, publish_frame, stack_options
from vtt_ros import topics
from vtt_ros.harness.runner import Harness, StackProcess
from vtt_ros.logs.reader import read_log
from vtt_ros.nodes import bev_node, controller_node, planner_node
from vtt_ros.nodes.common import throttle_key
from vtt_ros.units import NS_PER_MS, NS_PER_S

ROOT = Path(__file__).resolve().parents[1]
LOST_TARGET = 0.001
RSS_TARGET_MB_PER_MIN = 1.0


def rss_by_process(pid: int) -> dict[str, float]:
    """VmRSS in MB of ``pid`` (``stack``) and of its children (by node module name)."""
    out: dict[str, float] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            this = int(stat.parent.name)
            if this != pid and parent != pid:
                continue
            cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
            status = (stat.parent / "status").read_text()
        except (OSError, ValueError, IndexError):
            continue
        name = "stack" if this == pid else next((a.decode().rsplit(".", 1)[-1] for a in cmdline
                                                 if a.startswith(b"vtt_ros.nodes.")), str(this))
        kb = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0)
        out[name] = kb / 1024.0
    return out


def slope_mb_per_min(samples: list[tuple[float, float]]) -> float | None:
    """Least-squares slope of (seconds, MB), first sample skipped; None with fewer than 3 samples."""
    points = samples[1:]
    if len(points) < 2:
        return None
    t = np.array([p[0] for p in points]) / 60.0
    return float(np.polyfit(t, np.array([p[1] for p in points]), 1)[0])


def percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50_ms": None, "p95_ms": None, "p99_ms": None, "max_ms": None, "n": 0}
    arr = np.array(values)
    return {"p50_ms": float(np.percentile(arr, 50)), "p95_ms": float(np.percentile(arr, 95)),
            "p99_ms": float(np.percentile(arr, 99)), "max_ms": float(arr.max()), "n": len(values)}


def soak(minutes: float, rate_hz: float, stack_kind: str, trigger: str, bag: Path, sample_s: float,
         folder: Path, backend: str) -> dict:
    log = read_log(bag)
    options = stack_options("default", "torch", stack_kind, folder)
    options.backend = backend  # StackOptions' own default is the replays' 'vtt'; live runs planner_node's default
    # the live controller: its timer and the params file's solver time limit (the replay runner sets lockstep)
    time_limit_s = controller_node.PARAMETERS["solver.time_limit_s"].default
    options.extra_params.update({"trigger": trigger, "lockstep": "false", "solver.time_limit_s": str(time_limit_s)})
    stack = StackProcess(options, folder / "stack.log")
    harness = Harness(folder / "soak_outputs", answer_timeout_s=30.0, outputs=VEHICLE_OUTPUTS)
    factory = ma.RclpyFactory()
    command_ns: list[int] = []  # receive wall time of each command
    command_stamps: list[int] = []  # its stamp: the controller's wall clock when it computed it
    # bev_node's frames, on a deep queue of its own: the harness's stream subscription (depth 10) drops some when
    # the soak process itself waits for the CPU, and a frame the soak missed is not a frame bev_node lost
    harness.node.create_subscription(ma.factory.rclpy_class(topics.BEV_STATES.msg_type), topics.BEV_STATES.name,
                                     lambda m: harness.drawn_stamps.add(ma.stamp_to_ns(m.header.stamp)),
                                     QoSProfile(depth=1000))
    harness.node.create_subscription(ma.factory.rclpy_class(topics.ACTUATION.msg_type), topics.ACTUATION.name,
                                     lambda m: (command_ns.append(time.time_ns()),
                                                command_stamps.append(ma.stamp_to_ns(m.header.stamp))), 50)
    sent: list[int] = []
    rss: dict[str, list[tuple[float, float]]] = {}
    load: list[tuple[float, float]] = []  # (s, 1-min load average)
    try:
        harness.wait_ready(stack)
        now = time.time_ns()
        harness.publish_msg(topics.MAP.name, now, ma.lane_map_to_markers(log.lane_map, now, factory))
        harness.publish_msg(topics.ROUTE.name, now, ma.route_to_path(log.route, factory))
        harness.spin_until(lambda: False, 1.0)
        start_ns = time.time_ns() + NS_PER_S // 10
        frames = int(minutes * 60.0 * rate_hz)
        next_sample_s = 0.0
        for k in range(frames):
            due = start_ns + int(k * NS_PER_S / rate_hz)
            harness.spin_until(lambda d=due: time.time_ns() >= d, 1.0)
            stamp = time.time_ns()
            sent.append(stamp)
            publish_frame(harness, log, k % len(log.ego), stamp, factory)  # the log in a loop
            elapsed_s = (stamp - start_ns) / NS_PER_S
            if elapsed_s >= next_sample_s:
                for name, mb in rss_by_process(stack.proc.pid).items():
                    rss.setdefault(name, []).append((elapsed_s, mb))
                load.append((elapsed_s, os.getloadavg()[0]))
                next_sample_s += sample_s
            if not stack.alive():
                break
        harness.spin_until(lambda: False, 1.0)  # the last answers
        end_elapsed_s = (time.time_ns() - start_ns) / NS_PER_S
        for name, mb in rss_by_process(stack.proc.pid).items():
            rss.setdefault(name, []).append((end_elapsed_s, mb))
        alive = stack.alive()
    finally:
        harness.close()
        stack.stop()
    result = summarise(sent, harness, command_ns, rss, alive, folder / "stack.log", rate_hz, stack_kind, trigger)
    result["backend"] = backend
    result["warnings"] = warning_kinds(folder / "stack.log")
    result["stages"]["controller"] = controller_stage(sent, harness.plan_received_ns, command_stamps)
    loads = [v for _, v in load]
    result["load_average_1min"] = {"mean": float(np.mean(loads)) if loads else None,
                                   "max": max(loads) if loads else None, "samples": load}
    return result


def warning_kinds(stack_log: Path) -> dict[str, dict[str, int]]:
    """Per node, how often each kind of warning (numbers as ``#``) was logged. The nodes throttle each kind to one
    line per 2 s, so these are not counts of frames, but a kind that is missing here did not happen: it tells
    why a stage lost frames."""
    kinds: dict[str, Counter] = {}
    if not stack_log.exists():
        return {}
    for line in stack_log.read_text(errors="replace").splitlines():
        match = re.match(r"\[(WARN|ERROR)\] \[[0-9.]+\] \[(\w+)\]: (.*)", line)
        if match:
            kinds.setdefault(match[2], Counter())[throttle_key(match[3])] += 1
    return {node: dict(counter.most_common()) for node, counter in kinds.items()}


def stage(name: str, reached: list[int], passed: list[int]) -> dict:
    """Frames (input indices) that reached a stage, passed it, the fraction lost there and which were lost."""
    gone = sorted(set(reached) - set(passed))
    return {"stage": name, "in": len(reached), "out": len(passed), "lost": len(gone),
            "lost_fraction": len(gone) / len(reached) if reached else 0.0, "lost_frames": gone}


def controller_stage(sent: list[int], plan_received_ns: dict[int, int], command_stamps: list[int]) -> dict:
    """Plans the controller used: a command stamped at or after the plan's arrival and before the next plan's (the
    last plan: within 0.5 s). Arrival is when the soak's harness received the plan, a few ms after the controller
    did: a plan replaced within that gap counts as lost (it was tracked for a few ms at most)."""
    planned = sorted((plan_received_ns[s], k) for k, s in enumerate(sent) if s in plan_received_ns)
    stamps = np.sort(np.array(command_stamps, dtype=np.int64))
    ends = [t for t, _ in planned[1:]] + ([planned[-1][0] + NS_PER_S // 2] if planned else [])
    tracked = [k for (start, k), end in zip(planned, ends, strict=True)
               if np.searchsorted(stamps, end) > np.searchsorted(stamps, start)]
    return stage("controller_node", [k for _, k in planned], tracked)


def summarise(sent: list[int], harness: Harness, command_ns: list[int], rss: dict[str, list[tuple[float, float]]],
              alive: bool, stack_log: Path, rate_hz: float, stack_kind: str, trigger: str) -> dict:
    drawn_frames = [k for k, stamp in enumerate(sent) if stamp in harness.drawn_stamps]
    drawn = len(drawn_frames)
    latency_ms = [(harness.plan_received_ns[s] - s) / NS_PER_MS for s in sent if s in harness.plan_received_ns]
    planned_frames = [k for k in drawn_frames if sent[k] in harness.plan_received_ns]
    duration_s = (sent[-1] - sent[0]) / NS_PER_S if len(sent) > 1 else 0.0
    commands = [t for t in command_ns if sent and sent[0] <= t <= sent[-1]]
    restarts = stack_log.read_text().count("exited with code") if stack_log.exists() else 0
    rss_rows = {name: {"first_mb": samples[0][1], "last_mb": samples[-1][1], "max_mb": max(m for _, m in samples),
                       "growth_mb_per_min": slope_mb_per_min(samples), "samples": samples}
                for name, samples in rss.items()}
    # counts first, one division: 1 - 5994 / 6000 is 0.0010000000000000009 in floating point, above 0.1 %
    lost_drawn = (len(sent) - drawn) / max(1, len(sent))
    lost_planned = (len(sent) - len(latency_ms)) / max(1, len(sent))
    growth_ok = all(r["growth_mb_per_min"] is None or r["growth_mb_per_min"] < RSS_TARGET_MB_PER_MIN
                    for name, r in rss_rows.items() if name != "stack")
    return {"stack": stack_kind, "trigger": trigger, "input_rate_hz": rate_hz, "duration_s": duration_s,
            "frames_sent": len(sent), "frames_drawn": drawn, "frames_planned": len(latency_ms),
            "lost_drawn_fraction": lost_drawn, "lost_planned_fraction": lost_planned,
            "stages": {"bev": stage("bev_node", list(range(len(sent))), drawn_frames),
                       "planner": stage("planner_node", drawn_frames, planned_frames)},
            "input_to_plan": percentiles(latency_ms),
            "commands_per_s": len(commands) / duration_s if duration_s > 0 else 0.0,
            "restarts": restarts, "alive_at_end": alive, "rss": rss_rows,
            "targets_met": {"no_crash": restarts == 0 and alive, "rss_growth": growth_ok,
                            "lost_frames_bev": lost_drawn <= LOST_TARGET,
                            "lost_frames_planned": lost_planned <= LOST_TARGET},
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}


def print_table(result: dict) -> None:
    def fmt(v: float | None, spec: str = ".1f") -> str:
        return "-" if v is None else format(v, spec)

    print(f"soak: {result['stack']} stack, backend={result.get('backend', 'vtt')}, "
          f"trigger={result['trigger']}, {result['input_rate_hz']:g} Hz input, "
          f"{result['duration_s'] / 60.0:.1f} min")
    print(f"{'process':>16} | {'RSS first MB':>12} | {'RSS last MB':>11} | {'RSS max MB':>10} | {'MB/min':>7}")
    for name, r in sorted(result["rss"].items()):
        print(f"{name:>16} | {r['first_mb']:>12.1f} | {r['last_mb']:>11.1f} | {r['max_mb']:>10.1f} | "
              f"{fmt(r['growth_mb_per_min'], '.2f'):>7}")
    lat = result["input_to_plan"]
    print(f"{'stage':>16} | {'frames in':>9} | {'out':>6} | {'lost':>5} | {'lost %':>6}")
    for row in result["stages"].values():
        print(f"{row['stage']:>16} | {row['in']:>9} | {row['out']:>6} | {row['lost']:>5} | "
              f"{100 * row['lost_fraction']:>6.2f}")
    print(f"end to end: sent {result['frames_sent']}, drawn {result['frames_drawn']} "
          f"({100 * result['lost_drawn_fraction']:.2f} % lost), planned {result['frames_planned']} "
          f"({100 * result['lost_planned_fraction']:.2f} % lost)")
    load = result.get("load_average_1min", {})
    if load.get("mean") is not None:
        print(f"machine load (1-min average): mean {load['mean']:.2f}, max {load['max']:.2f} on "
              f"{result['machine']['cpus']} CPUs")
    print(f"input -> plan: p50 {fmt(lat['p50_ms'])} ms, p95 {fmt(lat['p95_ms'])} ms, p99 {fmt(lat['p99_ms'])} ms, "
          f"max {fmt(lat['max_ms'])} ms; commands {result['commands_per_s']:.1f}/s")
    for node, kinds in sorted(result.get("warnings", {}).items()):
        print(f"{node} warnings (log lines, throttled to one per kind per 2 s): "
              + "; ".join(f"{n} x {kind}" for kind, n in list(kinds.items())[:4]))
    print(f"restarts {result['restarts']}, alive at the end: {result['alive_at_end']}; targets: "
          + ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in result["targets_met"].items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="input duration, minutes (default 10)")
    parser.add_argument("--rate-hz", type=float, default=10.0, help="input frames per second (default 10)")
    parser.add_argument("--stack", choices=["isolated", "one-process"], default="isolated")
    parser.add_argument("--trigger", choices=bev_node.PARAMETERS["trigger"].choices,
                        default=bev_node.PARAMETERS["trigger"].default,
                        help="bev_node's trigger (default: bev_node's default, the live configuration)")
    parser.add_argument("--backend", choices=planner_node.PARAMETERS["backend"].choices,
                        default=planner_node.PARAMETERS["backend"].default,
                        help="planner_node's backend (default: planner_node's default, the live configuration)")
    parser.add_argument("--sample-s", type=float, default=10.0, help="RSS sampling period, s")
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "lane_change")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "soak.json")
    parser.add_argument("--keep-logs", type=Path, default=None,
                        help="folder for the stack's log and outputs (default: a temporary folder, removed)")
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.rate_hz <= 0 or args.sample_s <= 0:
        parser.error("--minutes, --rate-hz and --sample-s must be > 0")
    with tempfile.TemporaryDirectory(prefix="vtt_soak_") as tmp:
        folder = Path(tmp) if args.keep_logs is None else args.keep_logs
        folder.mkdir(parents=True, exist_ok=True)
        result = soak(args.minutes, args.rate_hz, args.stack, args.trigger, args.bag, args.sample_s, folder,
                      args.backend)
    print_table(result)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return 0 if all(result["targets_met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
