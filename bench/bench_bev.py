"""Benchmark: BEV rasterization ms per frame, paper vs fast config, side by side in one run.

Prints a table and writes bench/bev.json (with machine info). Target: paper config <= 10 ms per frame.
Scene: the built-in intersection with 60 extra vehicles in view, 5 history frames, route and lights.
Run: .venv/bin/python bench/bench_bev.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

import msg_adapters as ma
from vtt_ros import examples
from vtt_ros.bev import BevInputs, BevRasterizer, bev_preset, state_vector
from vtt_ros.scene import ObjectState

S = 1_000_000_000
TARGET_PAPER_MS = 10.0


def busy_inputs(cfg_name: str) -> BevInputs:
    inputs = BevInputs(bev_preset(cfg_name))
    inputs.update_map(examples.intersection_map())
    inputs.update_route(examples.left_turn_route())
    rng = np.random.default_rng(0)
    extra = [(rng.uniform(-50, 50), rng.uniform(-30, 70), rng.uniform(-math.pi, math.pi)) for _ in range(60)]
    for k in range(21):
        stamp = 8 * S + k * S // 10
        frame = examples.traffic(stamp, k / 10)
        frame.objects += [ObjectState(100 + i, "car", x, y, yaw, 4.5, 1.9) for i, (x, y, yaw) in enumerate(extra)]
        inputs.update_objects(frame)
    inputs.update_lights(examples.lights(10 * S))
    inputs.update_ego(examples.ego_approaching(10 * S))
    return inputs


def time_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def bench(cfg_name: str, repeats: int) -> dict:
    inputs = busy_inputs(cfg_name)
    cfg = inputs.cfg
    scene, _ = inputs.scene(10 * S)
    rasterizer = BevRasterizer(cfg)
    raster = rasterizer.rasterize(scene)
    factory = ma.RclpyFactory()
    row = {
        "config": cfg_name, "shape": list(raster.shape),
        "rasterize_ms": time_ms(lambda: rasterizer.rasterize(scene), repeats),
        "scene_lookup_ms": time_ms(lambda: inputs.scene(10 * S), repeats),
        "states_ms": time_ms(lambda: state_vector(scene.ego, scene.lane_map, scene.lights, cfg), repeats),
        "to_image_msg_ms": time_ms(lambda: ma.bev_to_image(raster, 0, factory), repeats),
    }
    row["total_ms"] = row["rasterize_ms"] + row["scene_lookup_ms"] + row["states_ms"] + row["to_image_msg_ms"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--out", default=str(Path(__file__).with_name("bev.json")))
    args = parser.parse_args()
    rows = [bench(name, args.repeats) for name in ("paper", "fast")]
    cols = ["config", "shape", "rasterize_ms", "scene_lookup_ms", "states_ms", "to_image_msg_ms", "total_ms"]
    print(" | ".join(f"{c:>15}" for c in cols))
    for row in rows:
        print(" | ".join(f"{row[c]:>15.3f}" if isinstance(row[c], float) else f"{str(row[c]):>15}" for c in cols))
    paper = rows[0]["total_ms"]
    verdict = "met" if paper <= TARGET_PAPER_MS else f"MISSED by {paper - TARGET_PAPER_MS:.2f} ms"
    print(f"target paper config <= {TARGET_PAPER_MS} ms/frame: {verdict}; paper/fast ratio "
          f"{paper / rows[1]['total_ms']:.1f}x")
    result = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                          "cpus": os.cpu_count(), "opencv": cv2.__version__, "numpy": np.__version__},
              "repeats": args.repeats, "target_paper_ms": TARGET_PAPER_MS, "rows": rows}
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
