"""Benchmark: end-to-end latency from input stamp to command through the running vtt-stack over DDS.

A sample bag is replayed in real time into a ``vtt-stack`` process (bev_node trigger=odometry, planner_node,
controller_node at 20 Hz), at ``--rate-hz`` input frames per second (default 20: the 10 Hz bag at double speed,
stamps rewritten to "now"). For each frame: input stamp -> plan received (the plan's header stamp is the input
stamp), and input stamp -> the first /control/actuation received after that plan (so it includes the wait for
the controller's next tick, up to 50 ms). Frames with no plan within one second count as dropped.

Variants, timed one after the other in one run (the machine is noisy; compare rows of the same run):
- stack ``one-process`` (vtt-stack: three nodes, one multi-threaded executor), ``one-process-st`` (the same
  with --executor single-threaded) and ``isolated`` (--isolated: one process per node);
- ``vehicle`` harness (subscribes the plan and the commands only) vs ``visualiser`` (also the 12 cost maps +
  aggregate + route SVF, as RViz would: the planner then builds and sends 14 grids per frame).

Capacity: ``plans/s`` = frames planned per second of input; offered more than 20 Hz (``--rate-hz 30``) it shows
whether the stack can plan at >= 20 Hz at all.
Goal (issue: >= 20 Hz on 2 cores at the default config): every frame of a 20 Hz input planned (<= 2 % dropped)
with a median input -> plan latency below one frame period (50 ms). Prints a table, writes
bench/stack_latency.json.
At ``--config paper`` the stack runs a random-init paper-size model on the 512 x 512 BEV (params/bev_paper.yaml).
Run: .venv/bin/python bench/bench_stack_latency.py [--config default paper] [--runtime torch int8]
     [--stack one-process isolated] [--harness vehicle visualiser] [--seconds 15] [--rate-hz 20]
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
from vtt_ros import topics
from vtt_ros.harness.runner import OUTPUT_TOPICS, Harness, StackOptions, StackProcess
from vtt_ros.logs.reader import LogData, read_log
from vtt_ros.units import NS_PER_MS, NS_PER_S

ROOT = Path(__file__).resolve().parents[1]
VEHICLE_OUTPUTS = {t: OUTPUT_TOPICS[t] for t in (topics.TRAJECTORY.name, topics.ACTUATION.name)}
MAX_DROPPED = 0.02
STACKS = {"one-process": "vtt-stack (multi-threaded executor)", "one-process-st": "vtt-stack --executor "
          "single-threaded", "isolated": "vtt-stack --isolated (one process per node)"}


def process_cpu_s(pid: int) -> dict[str, float]:
    """User + system CPU seconds of ``pid`` and of its live child processes (vtt-stack --isolated's nodes), by
    process (``stack`` or the node module name)."""
    tick = os.sysconf("SC_CLK_TCK")
    cpu: dict[str, float] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        this, parent = int(stat.parent.name), int(fields[1])
        if this == pid or parent == pid:
            name = "stack" if this == pid else next((a.decode().rsplit(".", 1)[-1] for a in cmdline
                                                     if a.startswith(b"vtt_ros.nodes.")), str(this))
            cpu[name] = (int(fields[11]) + int(fields[12])) / tick
    return cpu


HARNESS_NICE = -5


def raise_own_priority() -> bool:
    """Give this process (the sensor stand-in that publishes the input frames) a higher CPU priority than the
    stack it measures (nice HARNESS_NICE; the stack keeps its own), as real sensor drivers would not be starved by
    the planner. True if permitted (root or CAP_SYS_NICE); otherwise the harness shares the cores as is."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, HARNESS_NICE)
        return True
    except (PermissionError, OSError):
        return False


def publish_frame(harness: Harness, log: LogData, k: int, stamp_ns: int, factory: ma.RclpyFactory) -> None:
    """Frame ``k`` of the log (perception, lights, odometry) restamped to ``stamp_ns``."""
    for frames, topic, convert in ((log.objects, topics.OBJECTS.name, ma.objects_to_markers),
                                   (log.lights, topics.LIGHTS.name, ma.lights_to_markers)):
        if k < len(frames):
            msg = convert(replace(frames[k], stamp_ns=stamp_ns), factory)
            harness.publish_raw(topic, stamp_ns, bytes(serialize_message(msg)))
    odom = ma.ego_to_odometry(replace(log.ego[k], stamp_ns=stamp_ns), factory)
    harness.publish_raw(topics.ODOMETRY.name, stamp_ns, bytes(serialize_message(odom)))


def paper_checkpoint(folder: Path) -> Path:
    """A seeded random-init paper-size checkpoint (512 x 512 BEV; latency does not depend on the weights)."""
    # torch and the model code only for the paper config (the default config needs no checkpoint of its own)
    import torch

    from vtt_ros.bev import bev_preset
    from vtt_ros.model.config import ModelConfig
    from vtt_ros.model.factory import build_model
    from vtt_ros.train.checkpoint import save_checkpoint

    bev_cfg = bev_preset("paper")
    cfg = ModelConfig.from_bev_config(bev_cfg, "paper")
    torch.manual_seed(0)
    path = folder / "bench_paper.pt"
    save_checkpoint(path, build_model(cfg), cfg, bev_cfg, {"note": "bench_stack_latency random init"})
    return path


def stack_options(config: str, runtime: str, stack_kind: str, folder: Path,
                  planner_threads: int | None = None) -> StackOptions:
    """The shipped checkpoint on the fast BEV (default) or a paper-size one on the paper BEV; planner_node's
    ``num_threads`` from the params file unless ``planner_threads`` is given."""
    params = [str(ROOT / "params" / "bev.yaml")]
    extra = {"use_sim_time": "false", "runtime": runtime, "max_odometry_age_s": "1.0"}
    if planner_threads is not None:
        extra["num_threads"] = str(planner_threads)
    if config == "default":
        params.append(str(ROOT / "params" / "bev_fast.yaml"))
    else:
        params.append(str(ROOT / "params" / "bev_paper.yaml"))
        extra["checkpoint"] = str(paper_checkpoint(folder))
    params += [str(ROOT / "params" / name) for name in ("planner.yaml", "controller.yaml")]
    return StackOptions(params_files=params, extra_params=extra, isolated=stack_kind == "isolated",
                        input_queue_depth=None,  # real time: the node's default (plan on the newest frame)
                        executor="single-threaded" if stack_kind == "one-process-st" else "multi-threaded")


def run(config: str, runtime: str, stack_kind: str, visualiser: bool, seconds: float, rate_hz: float,
        log: LogData, out_dir: Path, planner_threads: int | None = None, repeat: int = 0) -> dict:
    name = f"{config}_{runtime}_{stack_kind}_{'vis' if visualiser else 'veh'}_r{repeat}"
    options = stack_options(config, runtime, stack_kind, out_dir, planner_threads)
    stack = StackProcess(options, out_dir / f"stack_{name}.log")
    harness = Harness(out_dir / f"latency_{name}", answer_timeout_s=30.0,
                      outputs=OUTPUT_TOPICS if visualiser else VEHICLE_OUTPUTS)
    factory = ma.RclpyFactory()
    commands: list[int] = []  # receive wall ns of /control/actuation
    harness.node.create_subscription(ma.factory.rclpy_class(topics.ACTUATION.msg_type), topics.ACTUATION.name,
                                     lambda _m: commands.append(time.time_ns()), 10)
    sent: list[int] = []
    lateness_ms: list[float] = []  # input sent after its due time (the harness itself stalled)
    try:
        harness.wait_ready(stack)
        raised = raise_own_priority()
        now = time.time_ns()
        harness.publish_raw(topics.MAP.name, now, bytes(serialize_message(ma.lane_map_to_markers(log.lane_map, now,
                                                                                                 factory))))
        harness.publish_raw(topics.ROUTE.name, now, bytes(serialize_message(ma.route_to_path(log.route, factory))))
        harness.spin_until(lambda: False, 1.0)
        cpu_start_s = process_cpu_s(stack.proc.pid)
        frames = min(len(log.ego), int(seconds * rate_hz))
        start = time.time_ns() + NS_PER_S // 10
        for k in range(frames):
            due = start + int(k * NS_PER_S / rate_hz)
            harness.spin_until(lambda d=due: time.time_ns() >= d, 1.0)
            stamp = time.time_ns()
            sent.append(stamp)
            lateness_ms.append((stamp - due) / NS_PER_MS)
            publish_frame(harness, log, k, stamp, factory)
        harness.spin_until(lambda: False, 1.0)  # the last answers
        cpu_end_s = process_cpu_s(stack.proc.pid)
        cpu_ms_per_frame = {k: (v - cpu_start_s.get(k, 0.0)) * 1e3 / max(1, frames) for k, v in cpu_end_s.items()}
    finally:
        harness.close()
        stack.stop()
    row = summarise(name, runtime, stack_kind, visualiser, rate_hz, sent, harness, commands)
    row["config"] = config
    row["repeat"] = repeat
    row["planner_threads"] = planner_threads
    row["harness_priority_raised"] = raised
    row["input_late_frames"] = [k for k, v in enumerate(lateness_ms) if v > 0.5e3 / rate_hz]  # > half a period
    row["input_lateness_max_ms"] = max(lateness_ms, default=0.0)
    row["stack_cpu_ms_per_frame"] = sum(cpu_ms_per_frame.values())
    row["cpu_ms_per_frame_by_process"] = cpu_ms_per_frame
    return row


def summarise(name: str, runtime: str, stack_kind: str, visualiser: bool, rate_hz: float, sent: list[int],
              harness: Harness, commands: list[int]) -> dict:
    plan_ms, command_ms, dropped_frames, by_frame = [], [], [], []
    received = harness.plan_received_ns
    command_ns = np.array(sorted(commands), dtype=np.int64)
    for k, stamp in enumerate(sent):
        got = received.get(stamp)
        by_frame.append(None if got is None else round((got - stamp) / NS_PER_MS, 1))
        if got is None or got - stamp > NS_PER_S:
            dropped_frames.append(k)
            continue
        plan_ms.append((got - stamp) / NS_PER_MS)
        after = np.searchsorted(command_ns, got)
        if after < len(command_ns):
            command_ms.append((command_ns[after] - stamp) / NS_PER_MS)
    dropped = 1.0 - len(plan_ms) / max(1, len(sent))
    duration_s = (sent[-1] - sent[0]) / NS_PER_S + 1.0 / rate_hz if sent else 0.0
    plans_per_s = len(plan_ms) / duration_s if duration_s > 0 else 0.0  # frames planned per second of input
    plan = stats(plan_ms)
    ok = dropped <= MAX_DROPPED and plan["median_ms"] is not None and plan["median_ms"] < 1e3 / rate_hz \
        and rate_hz >= 20.0
    return {"name": name, "runtime": runtime, "stack": stack_kind,
            "harness": "visualiser" if visualiser else "vehicle", "input_rate_hz": rate_hz, "frames": len(sent),
            "dropped_fraction": dropped, "dropped_frames": dropped_frames, "plan_ms_by_frame": by_frame,
            "input_to_plan": plan,
            "input_to_command": stats(command_ms),
            "plans_per_s": plans_per_s, "goal_met": bool(ok)}


def stats(values: list[float]) -> dict:
    if not values:
        return {"median_ms": None, "p90_ms": None, "n": 0}
    return {"median_ms": statistics.median(values), "p90_ms": float(np.percentile(values, 90)), "n": len(values)}


def print_table(rows: list[dict]) -> None:
    def fmt(v: float | None) -> str:
        return f"{v:.1f}" if v is not None else "-"

    print(f"{'config':>7} | {'runtime':>7} | {'stack':>14} | {'harness':>10} | {'in Hz':>5} | {'frames':>6} | "
          f"{'dropped':>7} | {'plans/s':>7} | {'plan med':>8} | {'plan p90':>8} | {'cmd med':>7} | {'cmd p90':>7} | "
          f"{'cpu/frame':>9} | "
          "goal (>= 20 Hz)")
    for r in rows:
        p, c = r["input_to_plan"], r["input_to_command"]
        verdict = "n/a (input below 20 Hz)" if r["input_rate_hz"] < 20.0 else "met" if r["goal_met"] else \
            f"MISSED (median {fmt(p['median_ms'])} ms vs {1e3 / r['input_rate_hz']:.0f}; " \
            f"{100 * r['dropped_fraction']:.0f} % dropped)"
        if r["input_rate_hz"] > 20.0:  # a capacity run: can it plan 20 frames per second at all?
            verdict = (f"capacity {'met' if r['plans_per_s'] >= 20.0 else 'MISSED'} "
                       f"({r['plans_per_s']:.1f} plans/s; every frame: {verdict})")
        print(f"{r['config']:>7} | {r['runtime']:>7} | {r['stack']:>14} | {r['harness']:>10} | "
              f"{r['input_rate_hz']:>5g} | {r['frames']:>6} | {100 * r['dropped_fraction']:>6.1f}% | "
              f"{r['plans_per_s']:>7.1f} | "
              f"{fmt(p['median_ms']):>8} | "
              f"{fmt(p['p90_ms']):>8} | {fmt(c['median_ms']):>7} | {fmt(c['p90_ms']):>7} | "
              f"{r['stack_cpu_ms_per_frame']:>7.1f}ms | {verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", nargs="+", default=["default"], choices=["default", "paper"])
    parser.add_argument("--runtime", nargs="+", default=["torch"], choices=["torch", "onnx", "int8"])
    parser.add_argument("--stack", nargs="+", default=list(STACKS), choices=list(STACKS))
    parser.add_argument("--harness", nargs="+", default=["vehicle", "visualiser"], choices=["vehicle", "visualiser"])
    parser.add_argument("--seconds", type=float, default=15.0, help="input duration per variant, s")
    parser.add_argument("--rate-hz", type=float, default=20.0, help="input frames per second (default config)")
    parser.add_argument("--paper-rate-hz", type=float, default=4.0,
                        help="input frames per second at the paper config (its frame takes ~100-300 ms)")
    parser.add_argument("--repeats", type=int, default=1,
                        help="runs of each variant, interleaved (the machine is noisy: compare the spread)")
    parser.add_argument("--planner-threads", type=int, default=None,
                        help="planner_node num_threads (default: params/planner.yaml's)")
    parser.add_argument("--bag", type=Path, default=ROOT / "bags" / "lane_change")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "stack_latency.json")
    args = parser.parse_args()
    work = Path("/tmp") / f"vtt_bench_latency_{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    log = read_log(args.bag)
    rate = {"default": args.rate_hz, "paper": args.paper_rate_hz}
    rows = [run(config, runtime, stack, harness == "visualiser", args.seconds, rate[config], log, work,
                args.planner_threads, repeat)
            for repeat in range(args.repeats)
            for config in args.config for runtime in args.runtime for stack in args.stack for harness in args.harness]
    print_table(rows)
    result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "load_average_1min": os.getloadavg()[0]},
              "rows": rows,
              "note": "bev_node draws per odometry; controller_node runs at 20 Hz, so input->command includes "
                      "up to 50 ms of waiting for its next tick"}
    args.out.write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
