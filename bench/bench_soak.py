"""Soak: run the live stack for ``--minutes`` on real-time input and watch memory, losses, latency and commands.

A sample log is played in a loop (restamped to "now") at ``--rate-hz`` into ``vtt-stack`` (``--stack isolated``
by default: one process per node, as a vehicle would run it) in its live configuration: wall clock, bev_node at
its ``raster_rate_hz`` timer (``--trigger``), controller_node on its 20 Hz timer (not lock-step). Every
``--sample-s`` the resident memory (VmRSS) of each process is read from /proc.

Reported (table on stdout, everything in ``--out`` JSON):
- RSS per process over time and its growth in MB/min (a least-squares slope; the first sample is skipped: the
  model and the DDS buffers are still settling); target < 1 MB/min per node;
- frames sent / drawn (bev_node's /planning/bev_states) / planned (/planning/trajectory), the lost fractions;
  target <= 0.1 % lost at 10 Hz;
- input -> plan latency percentiles (p50 / p95 / p99, ms), commands per second (target: the controller's 20 Hz);
- crashes: node restarts by the supervisor (``exited with code`` in the stack's log) and whether it still runs.

Run: .venv/bin/python bench/bench_soak.py [--minutes 10] [--rate-hz 10] [--stack isolated|one-process]
     [--trigger timer|odometry] [--out bench/soak.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import msg_adapters as ma
from bench.bench_stack_latency import VEHICLE_OUTPUTS, publish_frame, stack_options
from vtt_ros import topics
from vtt_ros.harness.runner import Harness, StackProcess
from vtt_ros.logs.reader import read_log
from vtt_ros.nodes import controller_node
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
         folder: Path) -> dict:
    log = read_log(bag)
    options = stack_options("default", "torch", stack_kind, folder)
    # the live controller: its timer and the params file's solver time limit (the replay runner sets lockstep)
    time_limit_s = controller_node.PARAMETERS["solver.time_limit_s"].default
    options.extra_params.update({"trigger": trigger, "lockstep": "false", "solver.time_limit_s": str(time_limit_s)})
    stack = StackProcess(options, folder / "stack.log")
    harness = Harness(folder / "soak_outputs", answer_timeout_s=30.0, outputs=VEHICLE_OUTPUTS)
    factory = ma.RclpyFactory()
    command_ns: list[int] = []
    harness.node.create_subscription(ma.factory.rclpy_class(topics.ACTUATION.msg_type), topics.ACTUATION.name,
                                     lambda _m: command_ns.append(time.time_ns()), 50)
    sent: list[int] = []
    rss: dict[str, list[tuple[float, float]]] = {}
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
    return summarise(sent, harness, command_ns, rss, alive, folder / "stack.log", rate_hz, stack_kind, trigger)


def summarise(sent: list[int], harness: Harness, command_ns: list[int], rss: dict[str, list[tuple[float, float]]],
              alive: bool, stack_log: Path, rate_hz: float, stack_kind: str, trigger: str) -> dict:
    drawn = sum(stamp in harness.drawn_stamps for stamp in sent)
    latency_ms = [(harness.plan_received_ns[s] - s) / NS_PER_MS for s in sent if s in harness.plan_received_ns]
    duration_s = (sent[-1] - sent[0]) / NS_PER_S if len(sent) > 1 else 0.0
    commands = [t for t in command_ns if sent and sent[0] <= t <= sent[-1]]
    restarts = stack_log.read_text().count("exited with code") if stack_log.exists() else 0
    rss_rows = {name: {"first_mb": samples[0][1], "last_mb": samples[-1][1], "max_mb": max(m for _, m in samples),
                       "growth_mb_per_min": slope_mb_per_min(samples), "samples": samples}
                for name, samples in rss.items()}
    lost_drawn = 1.0 - drawn / max(1, len(sent))
    lost_planned = 1.0 - len(latency_ms) / max(1, len(sent))
    growth_ok = all(r["growth_mb_per_min"] is None or r["growth_mb_per_min"] < RSS_TARGET_MB_PER_MIN
                    for name, r in rss_rows.items() if name != "stack")
    return {"stack": stack_kind, "trigger": trigger, "input_rate_hz": rate_hz, "duration_s": duration_s,
            "frames_sent": len(sent), "frames_drawn": drawn, "frames_planned": len(latency_ms),
            "lost_drawn_fraction": lost_drawn, "lost_planned_fraction": lost_planned,
            "input_to_plan": percentiles(latency_ms),
            "commands_per_s": len(commands) / duration_s if duration_s > 0 else 0.0,
            "restarts": restarts, "alive_at_end": alive, "rss": rss_rows,
            "targets_met": {"no_crash": restarts == 0 and alive, "rss_growth": growth_ok,
                            "lost_frames": lost_planned <= LOST_TARGET},
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}


def print_table(result: dict) -> None:
    def fmt(v: float | None, spec: str = ".1f") -> str:
        return "-" if v is None else format(v, spec)

    print(f"soak: {result['stack']} stack, trigger={result['trigger']}, {result['input_rate_hz']:g} Hz input, "
          f"{result['duration_s'] / 60.0:.1f} min")
    print(f"{'process':>16} | {'RSS first MB':>12} | {'RSS last MB':>11} | {'RSS max MB':>10} | {'MB/min':>7}")
    for name, r in sorted(result["rss"].items()):
        print(f"{name:>16} | {r['first_mb']:>12.1f} | {r['last_mb']:>11.1f} | {r['max_mb']:>10.1f} | "
              f"{fmt(r['growth_mb_per_min'], '.2f'):>7}")
    lat = result["input_to_plan"]
    print(f"frames sent {result['frames_sent']}, drawn {result['frames_drawn']} "
          f"({100 * result['lost_drawn_fraction']:.2f} % lost), planned {result['frames_planned']} "
          f"({100 * result['lost_planned_fraction']:.2f} % lost)")
    print(f"input -> plan: p50 {fmt(lat['p50_ms'])} ms, p95 {fmt(lat['p95_ms'])} ms, p99 {fmt(lat['p99_ms'])} ms, "
          f"max {fmt(lat['max_ms'])} ms; commands {result['commands_per_s']:.1f}/s")
    print(f"restarts {result['restarts']}, alive at the end: {result['alive_at_end']}; targets: "
          + ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in result["targets_met"].items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="input duration, minutes (default 10)")
    parser.add_argument("--rate-hz", type=float, default=10.0, help="input frames per second (default 10)")
    parser.add_argument("--stack", choices=["isolated", "one-process"], default="isolated")
    parser.add_argument("--trigger", choices=["timer", "odometry"], default="timer",
                        help="bev_node's trigger (default: its 10 Hz timer, the live configuration)")
    parser.add_argument("--sample-s", type=float, default=10.0, help="RSS sampling period, s")
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "lane_change")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "soak.json")
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.rate_hz <= 0 or args.sample_s <= 0:
        parser.error("--minutes, --rate-hz and --sample-s must be > 0")
    with tempfile.TemporaryDirectory(prefix="vtt_soak_") as tmp:
        result = soak(args.minutes, args.rate_hz, args.stack, args.trigger, args.bag, args.sample_s, Path(tmp))
    print_table(result)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return 0 if all(result["targets_met"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
