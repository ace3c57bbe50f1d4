"""Benchmark: end-to-end latency from input stamp to command through the running vtt-stack over DDS.

A sample bag is replayed in real time (10 Hz, wall clock, stamps rewritten to "now") into a ``vtt-stack``
process (bev_node trigger=odometry, planner_node, controller_node at 20 Hz). For each frame: input stamp ->
plan received (the plan's header stamp is the input stamp), and input stamp -> the first /control/actuation
received after that plan (so it includes the wait for the controller's next tick). Prints a table and writes
bench/stack_latency.json. Goal: >= 20 Hz planning at the default config (plan latency < 50 ms).
Run: .venv/bin/python bench/bench_stack_latency.py [--runtime torch|onnx|int8] [--seconds 15]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

import msg_adapters as ma
from vtt_ros.harness.runner import Harness, StackOptions, StackProcess
from vtt_ros.logs.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
NS_PER_S = 1_000_000_000


def run(runtime: str, seconds: float, bag: Path, out_dir: Path) -> dict:
    log = read_log(bag)
    options = StackOptions(extra_params={"use_sim_time": "false", "runtime": runtime, "max_odometry_age_s": "1.0"})
    stack = StackProcess(options, out_dir / f"stack_latency_{runtime}.log")
    harness = Harness(out_dir / f"latency_{runtime}", answer_timeout_s=30.0)
    factory = ma.RclpyFactory()
    commands: list[tuple[int, int]] = []  # (receive wall ns, header stamp ns)
    harness.node.create_subscription(ma.factory.rclpy_class("sensor_msgs/msg/JointState"), "/control/actuation",
                                     lambda m: commands.append((time.time_ns(), ma.stamp_to_ns(m.header.stamp))),
                                     10)
    plan_latency, command_latency = [], []
    try:
        harness.wait_ready(stack)
        now = time.time_ns()
        harness.publish_raw("/map/lanes", now, bytes(serialize_message(ma.lane_map_to_markers(log.lane_map, now,
                                                                                                 factory))))
        harness.publish_raw("/planning/route", now, bytes(serialize_message(ma.route_to_path(log.route, factory))))
        harness.spin_until(lambda: False, 1.0)
        frames = min(len(log.ego), int(seconds * 10))
        offset = time.time_ns() - log.ego[0].stamp_ns
        for k in range(frames):
            due = log.ego[k].stamp_ns + offset
            harness.spin_until(lambda d=due: time.time_ns() >= d, 1.0)
            stamp = time.time_ns()
            shift = stamp - log.ego[k].stamp_ns
            for frame, topic, convert in ((log.objects, "/perception/objects", ma.objects_to_markers),
                                          (log.lights, "/perception/traffic_lights", ma.lights_to_markers)):
                if k < len(frame):
                    msg = convert(replace(frame[k], stamp_ns=stamp), factory)
                    harness.publish_raw(topic, stamp, bytes(serialize_message(msg)))
            odom = ma.ego_to_odometry(replace(log.ego[k], stamp_ns=log.ego[k].stamp_ns + shift), factory)
            harness.publish_raw("/localization/odometry", stamp, bytes(serialize_message(odom)))
            if harness.spin_until(lambda s=stamp: s in harness.plans, 0.5):
                received = time.time_ns()
                plan_latency.append((received - stamp) / 1e6)
                if harness.spin_until(lambda r=received: any(t >= r for t, _ in commands), 0.2):
                    first = min(t for t, _ in commands if t >= received)
                    command_latency.append((first - stamp) / 1e6)
    finally:
        harness.close()
        stack.stop()

    def stats(values: list[float]) -> dict:
        if not values:
            return {"median_ms": None, "p90_ms": None, "n": 0}
        return {"median_ms": statistics.median(values), "p90_ms": float(np.percentile(values, 90)), "n": len(values)}

    return {"runtime": runtime, "frames": frames, "input_to_plan": stats(plan_latency),
            "input_to_command": stats(command_latency)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runtime", nargs="+", default=["torch"], choices=["torch", "onnx", "int8"])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "lane_change")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "stack_latency.json")
    args = parser.parse_args()
    work = Path("/tmp") / f"vtt_bench_latency_{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    rows = [run(r, args.seconds, args.bag, work) for r in args.runtime]
    print(f"{'runtime':>8} | {'frames':>6} | {'plan med ms':>11} | {'plan p90 ms':>11} | {'cmd med ms':>10} | "
          f"{'cmd p90 ms':>10} | {'plans':>5}")
    for r in rows:
        p, c = r["input_to_plan"], r["input_to_command"]
        fmt = lambda v: f"{v:.1f}" if v is not None else "-"  # noqa: E731
        print(f"{r['runtime']:>8} | {r['frames']:>6} | {fmt(p['median_ms']):>11} | {fmt(p['p90_ms']):>11} | "
              f"{fmt(c['median_ms']):>10} | {fmt(c['p90_ms']):>10} | {p['n']:>5}")
        ok = p["median_ms"] is not None and p["median_ms"] < 50.0
        print(f"  planning at >= 20 Hz (input -> plan < 50 ms): {'met' if ok else 'MISSED'}")
    result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()}, "rows": rows,
              "note": "bev_node draws per odometry; controller_node runs at 20 Hz, so input->command includes "
                      "up to 50 ms of waiting for its next tick"}
    args.out.write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
