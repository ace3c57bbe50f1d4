"""World-sim evaluation throughput with 1 and 2 workers on the same episodes, side by side in one run.

Runs ``vtt-replay LOGS --mode world-sim`` end to end (each episode in its own process with its own stack and
SUMO world, see vtt_ros.harness.fanout) with ``--workers 1`` and ``--workers 2`` into fresh output folders,
alternating the two settings ``--rounds`` times so that both see the same machine noise, and reports episodes
and simulated seconds per wall minute, the speed-up of 2 workers over 1, whether the per-episode metrics are
identical, and the 1-minute load average around each run (the machine may be shared: read the numbers with it).
Prints a table and writes ``bench/fanout.json``.

    .venv/bin/python -m bench.bench_fanout [--logs bags/] [--planner constant_velocity] [--max-seconds 10]
    .venv/bin/python -m bench.bench_fanout --logs data/expert --split test --limit 8 --max-seconds 8 --rounds 2

Use an even number of similar episodes (the second form): with the 3 sample logs on 2 workers the third episode
runs alone, so 2 workers can be at most 1.5x as fast as 1, whatever the machine.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from vtt_ros.harness.cli import main as vtt_replay

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _episode_rows(metrics: dict, planner: str) -> list[dict]:
    return metrics[planner]["episodes"]


def run(logs: Path, planner: str, workers: int, max_seconds: float, select: list[str] | None = None) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_fanout_"))
    try:
        load_before = os.getloadavg()[0]
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            code = vtt_replay([str(logs), "--mode", "world-sim", "--out", str(out), "--planners", planner,
                               "--max-seconds", str(max_seconds), "--no-figures", "--workers", str(workers),
                               *(select or [])])
        wall_s = time.perf_counter() - start
        assert code == 0, f"vtt-replay --workers {workers} failed"
        metrics = json.loads((out / "metrics.json").read_text())
    finally:
        shutil.rmtree(out, ignore_errors=True)
    episodes = _episode_rows(metrics, planner)
    sim_s = metrics[planner]["replay"]["sim_s"]
    return {"workers": workers, "episodes": len(episodes), "sim_s": round(sim_s, 1), "wall_s": round(wall_s, 1),
            "episodes_per_min": round(60.0 * len(episodes) / wall_s, 2),
            "sim_s_per_wall_s": round(sim_s / wall_s, 2),
            "load_avg_1min": round(0.5 * (load_before + os.getloadavg()[0]), 2), "metrics": episodes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--logs", type=Path, default=ROOT / "bags", help="logs with world.json (bags/: 3)")
    parser.add_argument("--planner", default="constant_velocity")
    parser.add_argument("--max-seconds", type=float, default=10.0, help="replayed span of each log, s")
    parser.add_argument("--rounds", type=int, default=1, help="1-then-2-worker runs, alternated")
    parser.add_argument("--split", help="with a manifest: only this split (vtt-replay --split)")
    parser.add_argument("--limit", type=int, help="at most this many logs (vtt-replay --limit); an even number: "
                        "3 episodes on 2 workers leave the third alone, which caps the speed-up at 1.5x")
    parser.add_argument("--out", type=Path, default=HERE / "fanout.json")
    args = parser.parse_args()
    select = [*(["--split", args.split] if args.split else []), *(["--limit", str(args.limit)] if args.limit else [])]
    runs: dict[int, list[dict]] = {1: [], 2: []}
    for _ in range(args.rounds):
        for workers in (1, 2):
            runs[workers].append(run(args.logs, args.planner, workers, args.max_seconds, select))
    rows = []
    for results in runs.values():
        rate = statistics.median(r["sim_s_per_wall_s"] for r in results)
        rows.append({**{k: v for k, v in results[0].items() if k != "metrics"}, "sim_s_per_wall_s": rate,
                     "wall_s": statistics.median(r["wall_s"] for r in results),
                     "load_avg_1min": round(statistics.mean(r["load_avg_1min"] for r in results), 2)})
    speedup = rows[1]["sim_s_per_wall_s"] / rows[0]["sim_s_per_wall_s"]
    identical = all(r["metrics"] == runs[1][0]["metrics"] for rs in runs.values() for r in rs)
    header = ("workers", "episodes", "sim_s", "wall_s", "episodes_per_min", "sim_s_per_wall_s", "load_avg_1min")
    print("| " + " | ".join(header) + " |")
    print("|" + "---:|" * len(header))
    for row in rows:
        print("| " + " | ".join(str(row[h]) for h in header) + " |")
    print(f"2 workers / 1 worker: x{speedup:.2f} throughput; per-episode metrics identical: {identical}")
    result = {"rows": rows, "speedup_2_over_1": round(speedup, 2), "per_episode_metrics_identical": identical,
              "planner": args.planner, "max_seconds": args.max_seconds, "rounds": args.rounds,
              "logs": str(args.logs), "split": args.split, "limit": args.limit, "cpu_count": os.cpu_count(),
              "machine": platform.machine(),
              "python": platform.python_version()}
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
