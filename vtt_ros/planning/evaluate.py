"""Open-loop accuracy of a backend (torch / onnx / int8) on cached frames: the paper's Table-I columns.

    python -m vtt_ros.planning.evaluate --checkpoint C --cache data/cache_fast --frames 300 [--int8-mode static]

prints one JSON object: metrics per runtime and the change of each metric vs torch fp32.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros.bev import BevConfig
from vtt_ros.metrics.open_loop import open_loop_metrics
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.targets import build_targets
from vtt_ros.planning.backends import PlannerBackend
from vtt_ros.planning.onnx_backend import OnnxBackend
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.train.cache import cache_input_names, load_samples, read_index
from vtt_ros.train.dataset import pick_by_name, unpack_occupancy


def cached_eval_frames(cache_dir: Path, cfg: ModelConfig, count: int, split: str = "val") -> dict[str, np.ndarray]:
    """``count`` frames spread over the ``split`` logs: bev ``[N, C, H, W]``, states ``[N, S]`` (the model's
    channels and states, picked by name from the cache's), expert ``[N, T, 4]``, future_occ ``[N, T, H, W]`` (0/1),
    cost_targets ``[N, T, hc, wc]``."""
    index = read_index(Path(cache_dir))
    if index is None:
        raise FileNotFoundError(f"no sample cache in {cache_dir}")
    channels, state_names = cache_input_names(index)
    logs = [e for e in index["logs"] if e["split"] == split and e["samples"] > 0]
    stride = max(1, sum(e["samples"] for e in logs) // max(1, count))
    rows: dict[str, list[np.ndarray]] = {"bev": [], "states": [], "expert": [], "future_occ": [], "cost_targets": []}
    for entry in logs:
        samples = load_samples(Path(cache_dir) / entry["file"])
        if channels and len(channels) == samples["bev"].shape[1]:
            samples["bev"] = pick_by_name(samples["bev"], channels, cfg.bev.channel_names, "BEV channel(s)", cache_dir)
        samples["states"] = pick_by_name(samples["states"], state_names, list(cfg.state_names), "state(s)", cache_dir)
        for i in range(0, len(samples["bev"]), stride):
            targets = build_targets(samples["future"][i], float(samples["states"][i][0]), cfg)
            rows["bev"].append(samples["bev"][i])
            rows["states"].append(samples["states"][i].astype(np.float32))
            rows["expert"].append(targets["expert_waypoints"])
            rows["future_occ"].append(unpack_occupancy(samples["future_occ"][i], cfg.bev_width_px))
            rows["cost_targets"].append(targets["cost_targets"])
    return {k: np.stack(v[:count]) for k, v in rows.items()}


def backend_metrics(backend: PlannerBackend, frames: dict[str, np.ndarray], bev_cfg: BevConfig,
                    dt_s: float) -> dict[str, float]:
    """Run ``backend.infer`` on every frame; Table-I metrics of its plans and cost maps."""
    plans, costs = [], []
    for bev, states in zip(frames["bev"], frames["states"], strict=True):
        out = backend.infer(bev, states)
        plans.append(out.trajectory_ego)
        costs.append(out.cost_maps)
    have_costs = all(c is not None for c in costs)
    return open_loop_metrics(np.stack(plans), frames["expert"], frames["bev"], frames["future_occ"], bev_cfg, dt_s,
                             np.stack(costs) if have_costs else None,
                             frames["cost_targets"] if have_costs else None)


def compare_runtimes(checkpoint: Path, cache_dir: Path, count: int, int8_path: Path | None = None,
                     num_threads: int = 1) -> dict[str, Any]:
    """Metrics of torch fp32, onnx fp32 and int8 (``int8_path`` or the checkpoint's default int8) + deltas."""
    torch_backend = TorchBackend(checkpoint, num_threads)
    backends = {"torch": torch_backend, "onnx": OnnxBackend(checkpoint, "fp32", num_threads),
                "int8": OnnxBackend(int8_path or checkpoint, "int8", num_threads)}
    frames = cached_eval_frames(cache_dir, torch_backend.model_cfg, count)
    metrics = {name: backend_metrics(b, frames, torch_backend.bev_cfg, torch_backend.model_cfg.dt_s)
               for name, b in backends.items()}
    deltas = {name: {k: metrics[name][k] - metrics["torch"][k] for k in metrics["torch"] if k != "samples"}
              for name in ("onnx", "int8")}
    return {"frames": int(len(frames["bev"])), "int8_model": str(backends["int8"].onnx_path),
            "int8_precision": backends["int8"].planner.precision, "metrics": metrics, "delta_vs_torch": deltas}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--cache", type=Path, required=True, help="sample cache; its 'val' split is scored")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--int8", type=Path, default=None, help="int8 .onnx (default: the checkpoint's)")
    args = parser.parse_args(argv)
    json.dump(compare_runtimes(args.checkpoint, args.cache, args.frames, args.int8), sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
