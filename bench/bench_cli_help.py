"""Wall time of ``--help`` for the nodes' console scripts and the command-line tools (target: < 1 s each).

Each command runs ``--repeats`` times in a fresh interpreter, interleaved (the machine is shared: compare rows of
one run, and the load average printed with them). Nodes are timed both ways:

- ``console script``: what ``bev_node --help`` / ``ros2 run vtt_ros bev_node --help`` run (setup.py's entry point,
  vtt_ros.nodes.node_help: the help from the generated copy of the parameter tables, nothing heavy imported);
- ``python -m``: ``python -m vtt_ros.nodes.<node> --help``, which imports the node module (rclpy, the message
  packages, numpy, OSQP, cv2) and builds the same help from the live table; the console scripts did this before.

Run: .venv/bin/python bench/bench_cli_help.py [--repeats 5] [--out bench/cli_help.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 1.0
NODES = ("bev_node", "planner_node", "controller_node")
# console tool -> its entry point (setup.py), called the way the console script calls it
TOOLS = {"vtt-stack": "vtt_ros.nodes.stack", "vtt-replay": "vtt_ros.harness.cli", "vtt-play": "vtt_ros.harness.play",
         "vtt-train": "vtt_ros.train_cli", "vtt-dagger": "vtt_ros.dagger.cli"}


def commands() -> dict[str, list[str]]:
    """Row name -> command line printing a help."""
    py = sys.executable
    rows = {}
    for node in NODES:
        rows[f"{node} (console script)"] = [py, "-c", f"from vtt_ros.nodes.node_help import {node}; {node}()",
                                            "--help"]
        rows[f"{node} (python -m, imports the node)"] = [py, "-m", f"vtt_ros.nodes.{node}", "--help"]
    for tool, module in TOOLS.items():
        rows[tool] = [py, "-c", f"import sys; from {module} import main; sys.exit(main())", "--help"]
    rows["python -c pass (interpreter start-up)"] = [py, "-c", "pass"]
    return rows


def time_once(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, cwd=ROOT)
    return time.perf_counter() - start


def measure(repeats: int) -> dict:
    rows = commands()
    times: dict[str, list[float]] = {name: [] for name in rows}
    load = [os.getloadavg()[0]]
    for _ in range(repeats):  # interleaved: a load spike hits every row alike
        for name, cmd in rows.items():
            times[name].append(time_once(cmd))
        load.append(os.getloadavg()[0])
    # the target is for what a user types (console scripts, tools); the other rows are references
    result = {name: {"median_s": float(np.median(t)), "max_s": max(t), "runs_s": t,
                     "target_met": None if "python -" in name else max(t) < TARGET_S} for name, t in times.items()}
    return {"rows": result, "repeats": repeats, "load_average_1min": {"mean": float(np.mean(load)), "max": max(load)},
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}


def print_table(result: dict) -> None:
    print(f"{'command --help':>46} | {'median s':>8} | {'max s':>6} | target < {TARGET_S:g} s")
    for name, row in result["rows"].items():
        met = "-" if row["target_met"] is None else ("met" if row["target_met"] else "MISSED")
        print(f"{name:>46} | {row['median_s']:>8.2f} | {row['max_s']:>6.2f} | {met}")
    load = result["load_average_1min"]
    print(f"{result['repeats']} runs each, interleaved; load average (1 min) mean {load['mean']:.1f}, max "
          f"{load['max']:.1f} on {result['machine']['cpus']} CPUs")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each command (default 5)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "cli_help.json")
    args = parser.parse_args(argv)
    result = measure(max(1, args.repeats))
    print_table(result)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return 0 if all(r["target_met"] is not False for r in result["rows"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
