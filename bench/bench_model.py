"""Benchmark: forward + backward (with all losses) per model kind at the default preset, and the paper preset.

Prints a table and writes bench/model.json (with machine info). Target: default preset, batch 16, well under
0.5 s per training step on 2 CPU cores. Timings are the median of ``--repeats`` steps after warm-up;
CPU time (all threads of this process) is also given: with 1 thread it is the step's cost on one uncontended core
even when other jobs share the machine, while wall time then is not.

``paper frame stages`` (1 thread, torch inference, batch 1): where a 512 x 512 frame's time goes, stage by stage,
interleaved, with the encoder's transformer both ways (fused SDPA attention as the model runs it in eval mode,
and torch's ``nn.TransformerEncoder`` path it replaced).

``--suite-rows``: instead, re-run bench_suite's model-stage (torch / ONNX / int8), in-process full-stack,
training samples/s and soft-VI-bound rows at both configs and replace exactly those rows of bench/results.json
(replay, MPC and accuracy rows are left as they are), timed by the thread's CPU clock (the machine is shared).
Run: .venv/bin/python -m bench.bench_model [--repeats N] [--threads 1 2] [--suite-rows]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import torch

from bench import bench_suite as suite
from vtt_ros.model import MODEL_KINDS, build_model, compute_losses, count_parameters, preset
from vtt_ros.model.encoder import encoder_layer_inference, normalize_bev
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


def paper_frame_stages(repeats: int) -> dict[str, float]:
    """Median ms per stage of one paper-size frame (torch inference, batch 1, random init)."""
    cfg = preset("paper")
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    batch = synthetic_batch(cfg, 1, seed=0)
    bev, states = normalize_bev(batch["bev"]), batch["states"]
    encoder, planner = model.encoder, model.planner
    with torch.inference_mode():
        tokens_in = (encoder.stem(bev) + encoder.pos_embed).flatten(2).transpose(1, 2)
        tokens = encoder(bev)
        goal, obstacles = planner.pooled_inputs(bev)
        reward = -torch.nn.functional.softplus(planner.reward_head(tokens)) - planner.obstacle_penalty * obstacles
        start = planner.ego_cell.expand(1, 2)
        svf = planner.vi(reward, goal, start)[1]
        cost_logits = model.decoder(svf)

    def transformer_eval() -> torch.Tensor:
        x = tokens_in
        for layer in encoder.body.layers:
            x = encoder_layer_inference(layer, x)
        return encoder.body.norm(x)

    fns = {
        "uint8 -> float": lambda: normalize_bev(batch["bev"]),
        "stem (4 stride-2 convs) + position": lambda: encoder.stem(bev) + encoder.pos_embed,
        "transformer, fused SDPA attention (now)": transformer_eval,
        "transformer, nn.TransformerEncoder (before)": lambda: encoder.body(tokens_in),
        "reward head + goal / obstacle pooling": lambda: (planner.reward_head(tokens), planner.pooled_inputs(bev)),
        "soft VI + SVF": lambda: planner.vi(reward, goal, start),
        "cost-map decoder": lambda: model.decoder(svf),
        "low level (tokens, cross-attention, LSTM, bicycle)": lambda: model.head(
            model.tokenizer(cost_logits), tokens, model.state_embed(states), states[:, 0]),
        "whole frame (model forward)": lambda: model(batch["bev"], batch["states"]),
    }
    with torch.inference_mode():
        return suite.interleaved_ms(fns, repeats, warmup=1, clock=time.thread_time)


class _ThreadClock:
    """``time`` for bench_suite with ``perf_counter`` = ``thread_time``: torch and onnxruntime run one intra-op
    thread, in the calling thread, so its CPU time is the work's cost on one core even while other jobs share
    the two cores (wall time then also counts the time the thread waits for a core)."""

    perf_counter = staticmethod(time.thread_time)

    def __getattr__(self, name: str) -> object:
        return getattr(time, name)


def suite_rows(repeats: int, results_path: Path, configs: tuple[str, ...] = tuple(suite.CONFIGS)) -> None:
    """Re-run bench_suite's model-stage, in-process full-stack, training and soft-VI-bound rows (of ``configs``,
    default both) and replace those rows / entries of ``results_path``; all other rows are kept."""
    suite.THREADS = 1
    suite.time = _ThreadClock()  # the suite's timers read this thread's CPU time (see _ThreadClock)
    torch.set_num_threads(1)
    result = json.loads(results_path.read_text())
    load_start = list(os.getloadavg())
    rows: list[dict] = []
    extra: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for cfg_name in configs:  # as bench_suite.run_config, without the replay rows
            checkpoint = suite.random_checkpoint(Path(tmp), cfg_name)
            t0 = time.perf_counter()
            suite.onnx_for_checkpoint(checkpoint, "int8")
            extra[f"export_and_quantise_s_{cfg_name}"] = time.perf_counter() - t0
            stages = suite.bench_model_stages(cfg_name, checkpoint, repeats)
            stack = suite.bench_full_stack(cfg_name, checkpoint, max(5, repeats // 2))
            suite.add(rows, "BEV rasterization", cfg_name, "ms", {"torch": stack["raster_ms"]}, "runtime-independent")
            for stage, values in stages.items():
                suite.add(rows, stage, cfg_name, "ms", *suite.stage_columns(values))
            suite.add_stack_rows(rows, cfg_name, stack)
            cfg = suite.ModelConfig.from_bev_config(suite.bev_presets.bev_preset(suite.CONFIGS[cfg_name]), cfg_name)
            extra[f"soft_vi_bound_{cfg_name}"] = suite.vi_bound_row(cfg, suite.vi_measured_ms(stages))
        for cfg_name in configs:  # the soft VI's backward is in every training step too
            batch = 8 if cfg_name == "default" else 2
            suite.add(rows, "training samples/s", cfg_name, "1/s", {"torch": suite.bench_training(cfg_name, batch, 3)},
                      f"batch {batch}, forward+losses+backward")
    suite.print_table(rows)
    for cfg_name in configs:
        print(suite.vi_bound_line(cfg_name, extra[f"soft_vi_bound_{cfg_name}"]))
    new = {(r["row"], r["config"], r["unit"]): r for r in rows}
    merged = [new.pop((r["row"], r["config"], r["unit"]), r) for r in result["rows"]]
    result["rows"] = merged + list(new.values())
    result.update(extra)
    result["model_rows_rerun"] = {"by": "bench/bench_model.py --suite-rows", "repeats": repeats,
                                  "clock": "thread CPU time (time.thread_time), 1 intra-op thread; ONNX per-stage "
                                           "rows: onnxruntime node profiler",
                                  "machine": {**suite.machine_info(), "load_avg_start": load_start,
                                              "load_avg_end": list(os.getloadavg())},
                                  "rows": sorted({f"{r['row']} [{r['config']}]" for r in rows})}
    results_path.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"updated {results_path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--suite-rows", action="store_true",
                        help="re-run bench_suite's model / full-stack / soft-VI rows into bench/results.json")
    parser.add_argument("--stage-repeats", type=int, default=7, help="repeats of the paper frame stage table")
    parser.add_argument("--configs", nargs="+", choices=list(suite.CONFIGS), default=list(suite.CONFIGS),
                        help="with --suite-rows: the configs to re-run (default: all)")
    args = parser.parse_args()
    if args.suite_rows:
        suite_rows(args.repeats, Path(__file__).with_name("results.json"), tuple(args.configs))
        return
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
    torch.set_num_threads(1)
    stages = paper_frame_stages(args.stage_repeats)
    print("paper frame stages (torch inference, batch 1, 1 thread, median CPU ms):")
    for name, ms in stages.items():
        print(f"  {name:52s} {ms:8.2f}")
    info = {"machine": platform.machine(), "python": platform.python_version(), "torch": torch.__version__,
            "cpus": os.cpu_count(), "load_avg": os.getloadavg(), "target_train_step_s": TARGET_STEP_S}
    out = Path(__file__).with_name("model.json")
    out.write_text(json.dumps({"info": info, "results": rows, "paper_frame_stages_ms": stages}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
