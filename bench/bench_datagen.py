"""Data-generation throughput: simulated log seconds per wall second per worker, bag writing included.

Runs ``vtt-data generate`` end to end (net generation, demand, warm-up, SUMO, feasible re-solve, bag writing)
for 1 and 2 workers, prints a table and writes ``bench/datagen.json``. Besides wall-clock rates it reports
simulated seconds per CPU second of the workers (``x_real_time_per_cpu_s``): the rate one worker reaches on a
core of its own, which stays meaningful when other jobs share the machine (the load average is recorded).

    .venv/bin/python bench/bench_datagen.py [--minutes 5] [--maps-per-worker 1]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import tempfile
import time
from pathlib import Path

from vtt_ros.logs.cli import main as vtt_data

HERE = Path(__file__).resolve().parent


def cpu_s() -> float:
    """User + system CPU seconds of this process and of its finished children (the workers, netgenerate)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run(workers: int, maps: int, minutes: float, seed: int) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_datagen_"))
    try:
        start, cpu_start = time.perf_counter(), cpu_s()
        code = vtt_data(["generate", "--out", str(out), "--maps", str(maps), "--minutes", str(minutes),
                         "--seed", str(seed), "--workers", str(workers), "--no-progress"])
        wall_s, used_cpu_s = time.perf_counter() - start, cpu_s() - cpu_start
        assert code == 0
        manifest = json.loads((out / "manifest.json").read_text())
        sim_s = sum(e["duration_s"] for e in manifest["logs"])
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return {"workers": workers, "maps": maps, "logs": len(manifest["logs"]), "sim_s": round(sim_s, 1),
            "wall_s": round(wall_s, 2), "x_real_time_total": round(sim_s / wall_s, 1),
            "x_real_time_per_worker": round(sim_s / wall_s / workers, 1),
            # simulated seconds per CPU second: what one worker reaches on a core of its own (robust to load)
            "x_real_time_per_cpu_s": round(sim_s / used_cpu_s, 1), "load_avg_1min": round(os.getloadavg()[0], 2),
            "mb_per_sim_hour": round(size / 1e6 / (sim_s / 3600.0), 1),
            "hours_for_50h_logs": round(50 * 3600 / (sim_s / wall_s) / 3600, 2)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", type=float, default=5.0, help="simulated minutes per map")
    parser.add_argument("--maps-per-worker", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = [run(w, w * args.maps_per_worker, args.minutes, args.seed) for w in (1, 2)]
    header = ("workers", "maps", "logs", "sim_s", "wall_s", "x_real_time_total", "x_real_time_per_worker",
              "x_real_time_per_cpu_s", "load_avg_1min", "mb_per_sim_hour", "hours_for_50h_logs")
    print(" | ".join(f"{h:>12}" for h in header))
    for row in rows:
        print(" | ".join(f"{row[h]!s:>12}" for h in header))
    result = {"rows": rows, "minutes_per_map": args.minutes, "cpu_count": os.cpu_count(),
              "machine": platform.machine(), "python": platform.python_version()}
    (HERE / "datagen.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
