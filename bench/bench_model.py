"""Benchmark: forward + backward (with all losses) per model kind at the default preset, and the paper preset.

Prints a table and writes bench/model.json (with machine info). Target: default preset, batch 16, well under
0.5 s per training step on 2 CPU cores. Timings are the median of ``--repeats`` steps after warm-up;
CPU time (all threads of this process) is also given: with 1 thread it is the step's cost on one uncontended core
even when other jobs share the machine, while wall time then is not.
Run: .venv/bin/python bench/bench_model.py [--repeats N] [--threads 1 2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import torch

from vtt_ros.model import MODEL_KINDS, build_model, compute_losses, count_parameters, preset
from vtt_ros.model.synthetic import synthetic_batch

TARGET_STEP_S = 0.5


def time_train_step(kind: str, batch_size: int, repeats: int) -> tuple[float, float]:
    """Median (wall s, process CPU s) of one forward + losses + backward."""
    cfg = preset("default", kind=kind)
    model = build_model(cfg)
    batch = synthetic_batch(cfg, batch_size, seed=0)
    wall, cpu = [], []
    for i in range(repeats + 2):
        start, start_cpu = time.perf_counter(), time.process_time()
        losses = compute_losses(model(batch["bev"], batch["states"]), batch, cfg)
        model.zero_grad(set_to_none=True)
        losses["total"].backward()
        if i >= 2:
            wall.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def time_paper_forward(repeats: int) -> tuple[int, float]:
    cfg = preset("paper")
    model = build_model(cfg).eval()
    batch = synthetic_batch(cfg, 1, seed=0)
    times = []
    with torch.no_grad():
        for i in range(repeats + 1):
            start = time.perf_counter()
            model(batch["bev"], batch["states"])
            if i >= 1:
                times.append(time.perf_counter() - start)
    return count_parameters(model), statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    rows = []
    for threads in args.threads:
        torch.set_num_threads(threads)
        for kind in MODEL_KINDS:
            params = count_parameters(build_model(preset("default", kind=kind)))
            step_s, cpu_s = time_train_step(kind, args.batch, args.repeats)
            rows.append({"preset": "default", "kind": kind, "threads": threads, "params": params,
                         "batch": args.batch, "train_step_s": round(step_s, 4), "train_step_cpu_s": round(cpu_s, 4)})
            print(f"default {kind:4s} threads={threads} params={params:>9,d} fwd+bwd+losses b{args.batch}: "
                  f"{step_s * 1000:7.1f} ms wall, {cpu_s * 1000:7.1f} ms CPU (all threads)")
        params, fwd_s = time_paper_forward(max(2, args.repeats // 2))
        rows.append({"preset": "paper", "kind": "vtt", "threads": threads, "params": params, "batch": 1,
                     "forward_s": round(fwd_s, 4)})
        print(f"paper   vtt  threads={threads} params={params:>9,d} forward b1: {fwd_s * 1000:7.1f} ms")
    info = {"machine": platform.machine(), "python": platform.python_version(), "torch": torch.__version__,
            "cpus": os.cpu_count(), "load_avg": os.getloadavg(), "target_train_step_s": TARGET_STEP_S}
    out = Path(__file__).with_name("model.json")
    out.write_text(json.dumps({"info": info, "results": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
