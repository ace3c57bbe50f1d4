"""Deployment benchmark suite: where every millisecond of a planning cycle goes, torch vs ONNX vs int8.

One run measures, at the ``default`` (fast 128 x 128 BEV) and the ``paper`` (512 x 512) config:
BEV rasterization, the model stages (encoder, reward head, soft VI + SVF, cost-map decoder, low level incl. the
bicycle rollout), the whole model, the in-process full stack (raster + states + planner + safety gate + MPC),
the MPC QP, training samples/s, and the soft-VI memory-traffic bound. The runtimes are timed interleaved
(round-robin inside every repeat) so the ratios are side by side under the same machine noise; every number is
a median over repeats. ONNX per-stage times come from onnxruntime's node profiler on the full graph (stage =
node-name scope); the ONNX totals from unprofiled runs.

    .venv/bin/python -m bench.bench_suite [--repeats 20] [--quick] [--out bench/results.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

import vtt_ros.bev as bev_presets
from bench.bench_bev import busy_inputs
from bench.bench_mpc import CONFIGS as MPC_CONFIGS
from bench.bench_mpc import bench as bench_mpc
from vtt_ros import topics
from vtt_ros.bev import STATE_NAMES, BevRasterizer, state_vector
from vtt_ros.bev.states import EgoPose
from vtt_ros.control import MpcController
from vtt_ros.deploy.artifacts import DEFAULT_INT8_MODE, onnx_for_checkpoint
from vtt_ros.deploy.graph import ConvSoftValueIteration
from vtt_ros.deploy.runtime import TEMPERATURE_INPUT, session_options
from vtt_ros.model import build_model, compute_losses
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.encoder import normalize_bev
from vtt_ros.model.synthetic import synthetic_batch
from vtt_ros.model.value_iteration import SoftValueIteration, soft_vi_svf_inference
from vtt_ros.planning.evaluate import compare_runtimes
from vtt_ros.planning.onnx_backend import OnnxBackend
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, read_checkpoint, save_checkpoint

S = 1_000_000_000
ROOT = Path(__file__).resolve().parents[1]
THREADS = 1  # intra-op threads of torch and onnxruntime (--threads)
REPLAY_BAG = ROOT / "bags" / "car_following" / "car_following.mcap"
RUNTIMES = ("torch", "onnx", "int8")
# model preset -> BEV preset: the nodes' default channels (with 'speed_limits', as the shipped checkpoint reads)
CONFIGS = {"default": "fast_limits", "paper": "paper_limits"}
GEOMETRY_PARAMS = {"default": "bev_fast.yaml", "paper": "bev_paper.yaml"}  # the params overlay of its geometry
STAGES = ("encoder", "reward_head", "soft_vi_svf", "decoder", "low_level")
TARGETS = {  # (row, config) -> (runtime, bound, unit, "max" | "min")
    ("full stack (in-process)", "default", "torch"): (20.0, "Hz", "min"),
    ("full stack (in-process)", "default", "onnx"): (20.0, "Hz", "min"),
    ("full stack (in-process)", "default", "int8"): (50.0, "Hz", "min"),
    ("full stack hybrid (in-process)", "default", "torch"): (20.0, "Hz", "min"),
    ("full stack hybrid (in-process)", "default", "onnx"): (20.0, "Hz", "min"),
    ("model (whole graph)", "paper", "torch"): (100.0, "ms", "max"),
    ("model (whole graph)", "paper", "onnx"): (100.0, "ms", "max"),
    ("model (whole graph)", "paper", "int8"): (100.0, "ms", "max"),
    ("model (as the planner runs it)", "paper", "torch"): (100.0, "ms", "max"),
    ("model (as the planner runs it)", "paper", "onnx"): (100.0, "ms", "max"),
    ("model (as the planner runs it)", "paper", "int8"): (100.0, "ms", "max"),
    ("MPC QP median", "-", "-"): (2.0, "ms", "max"),
    **{("replay overhead beyond inference", c, rt): (10.0, "%", "max") for c in CONFIGS for rt in RUNTIMES},
}


# --- timing helpers ----------------------------------------------------------------------------------------
def interleaved_ms(fns: dict[str, Callable[[], object]], repeats: int, warmup: int = 2,
                   clock: Callable[[], float] | None = None) -> dict[str, float]:
    """Median ms of each callable; every repeat runs all of them, in a rotating order. ``clock``: seconds
    (default ``time.perf_counter``, looked up per call; ``time.thread_time`` for CPU time)."""
    clock = clock or time.perf_counter
    names = list(fns)
    for _ in range(warmup):
        for name in names:
            fns[name]()
    samples: dict[str, list[float]] = {name: [] for name in names}
    for r in range(repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            t0 = clock()
            fns[name]()
            samples[name].append((clock() - t0) * 1e3)
    return {name: statistics.median(values) for name, values in samples.items()}


def stage_of(node_name: str) -> str:
    """onnxruntime node name (the exporter's module scope) -> stage of ``STAGES`` (or 'other')."""
    scopes = (("/planner/vi/", "soft_vi_svf"), ("/encoder/", "encoder"), ("/planner/", "reward_head"),
              ("/decoder/", "decoder"), ("/tokenizer/", "low_level"), ("/head/", "low_level"),
              ("/state_embed/", "low_level"))
    return next((stage for scope, stage in scopes if scope in node_name), "other")


def optimized_node_stages(optimized_path: Path) -> dict[str, str]:
    """Stage of every node of onnxruntime's optimised graph. Fused nodes (``Gelu_token_7``,
    ``SkipLayerNormalization``, layout reorders) lose the exporter's scope: they take the stage of the first
    scoped node that produces one of their inputs (``input`` when fed by the graph inputs only)."""
    import onnx

    graph = onnx.load(str(optimized_path), load_external_data=False).graph
    producer_stage: dict[str, str] = {}
    stages: dict[str, str] = {}
    for node in graph.node:  # topological order
        stage = stage_of(node.name)
        if stage == "other":
            stage = next((producer_stage[i] for i in node.input if producer_stage.get(i, "other") != "other"),
                         "other")
        stages[node.name] = stage
        for out in node.output:
            producer_stage[out] = stage
    return stages


def profiled_stage_ms(onnx_path: Path, feeds: dict[str, np.ndarray], repeats: int) -> dict[str, float]:
    """Median per-run ms of each stage from onnxruntime's profiler (sum of node kernel times per run)."""
    import onnxruntime as ort

    options = session_options(THREADS)
    options.enable_profiling = True
    folder = Path(tempfile.mkdtemp(prefix="vtt_bench_"))
    options.profile_file_prefix = str(folder / "profile")
    options.optimized_model_filepath = str(folder / "optimized.onnx")
    options.log_severity_level = 3  # no "hardware specific optimizations" warning for the saved graph
    session = ort.InferenceSession(str(onnx_path), options, providers=["CPUExecutionProvider"])
    node_stage = optimized_node_stages(folder / "optimized.onnx")
    for _ in range(repeats + 2):
        session.run(None, feeds)
    profile = Path(session.end_profiling())
    events = json.loads(profile.read_text())
    shutil.rmtree(folder, ignore_errors=True)
    runs = sorted((e["ts"], e["ts"] + e["dur"]) for e in events if e.get("name") == "model_run")[2:]
    per_run = [dict.fromkeys((*STAGES, "other"), 0.0) for _ in runs]
    starts = np.array([r[0] for r in runs])
    for e in events:
        if e.get("cat") != "Node" or not e["name"].endswith("_kernel_time"):
            continue
        k = int(np.searchsorted(starts, e["ts"], side="right")) - 1
        if 0 <= k < len(runs) and e["ts"] <= runs[k][1]:
            node = e["name"][: -len("_kernel_time")]
            per_run[k][node_stage.get(node, stage_of(node))] += e["dur"] / 1e3
    return {stage: statistics.median(r[stage] for r in per_run) for stage in per_run[0]}


# --- model stages ------------------------------------------------------------------------------------------
def torch_stage_fns(model: torch.nn.Module, bev: torch.Tensor, states: torch.Tensor) -> dict[str, Callable]:
    """Callables running one stage each on precomputed inputs (inference mode)."""
    bev_f = normalize_bev(bev)
    planner = model.planner
    with torch.inference_mode():
        tokens = model.encoder(bev_f)
        goal, obstacles = planner.pooled_inputs(bev_f)
        reward = -torch.nn.functional.softplus(planner.reward_head(tokens)) - planner.obstacle_penalty * obstacles
        start = planner.ego_cell.expand(1, 2)
        _, svf, _ = planner.vi(reward, goal, start)
        cost_logits = model.decoder(svf)
    grid = model.cfg.vi_grid
    conv_vi = ConvSoftValueIteration(model.cfg.vi_horizon, model.cfg.goal_miss_value, grid.height, grid.width)

    def inference(fn: Callable) -> Callable:
        def run() -> object:
            with torch.inference_mode():
                return fn()
        return run

    return {
        "encoder": inference(lambda: model.encoder(bev_f)),
        "other": inference(lambda: normalize_bev(bev)),
        "reward_head": inference(lambda: (planner.pooled_inputs(bev_f), planner.reward_head(tokens))),
        "soft_vi_svf": inference(lambda: planner.vi(reward, goal, start)),  # the planner's: fused kernel
        "soft_vi_svf (log-space)": inference(lambda: soft_vi_svf_inference(
            reward, goal, start, planner.vi.horizon, planner.vi.goal_miss_value, 1.0)),
        "soft_vi_svf (conv form)": inference(lambda: conv_vi(reward, goal, start)),
        "decoder": inference(lambda: model.decoder(svf)),
        "low_level": inference(lambda: model.head(model.tokenizer(cost_logits), tokens, model.state_embed(states),
                                                  states[:, 0])),
        "model": inference(lambda: model(bev, states)),
    }


def bench_model_stages(cfg_name: str, checkpoint: Path, repeats: int) -> dict[str, dict[str, float]]:
    """{stage: {runtime: median ms}} for the three runtimes: stages of the one-graph ONNX files (node profiler),
    the whole one-graph model, and the model as planner_node runs it (split graphs around the fused VI)."""
    backends = make_backends(checkpoint, split=False)
    planner_backends = make_backends(checkpoint)
    model = backends["torch"].model
    batch = synthetic_batch(model.cfg, 1, seed=0)
    bev, states = batch["bev"], batch["states"]
    torch_fns = torch_stage_fns(model, bev, states)
    torch_ms = interleaved_ms({k: v for k, v in torch_fns.items() if k != "model"}, repeats)
    feeds = {"bev": bev.numpy(), "states": states.numpy()}
    if backends["onnx"].planner.has_temperature:
        feeds[TEMPERATURE_INPUT] = np.ones(1, np.float32)
    profiles = {rt: profiled_stage_ms(backends[rt].onnx_path, feeds, repeats) for rt in ("onnx", "int8")}
    bev_np, states_np = bev.numpy(), states.numpy()
    whole = interleaved_ms({"torch": torch_fns["model"],
                            "onnx": lambda: backends["onnx"].planner.session.run(None, feeds),
                            "int8": lambda: backends["int8"].planner.session.run(None, feeds),
                            "onnx split": lambda: planner_backends["onnx"].planner.run(bev_np, states_np, 1.0),
                            "int8 split": lambda: planner_backends["int8"].planner.run(bev_np, states_np, 1.0)},
                           repeats)
    rows: dict[str, dict[str, float]] = {}
    for stage in STAGES:
        rows[stage] = {"torch": torch_ms[stage], "onnx": profiles["onnx"][stage], "int8": profiles["int8"][stage]}
    rows["soft_vi_svf"]["torch (conv form)"] = torch_ms["soft_vi_svf (conv form)"]
    rows["soft_vi_svf"]["torch log-space (training code, no autograd)"] = torch_ms["soft_vi_svf (log-space)"]
    rows["input uint8->float + unattributed"] = {"torch": torch_ms["other"], "onnx": profiles["onnx"]["other"],
                                                 "int8": profiles["int8"]["other"]}
    rows["model (whole graph)"] = {rt: whole[rt] for rt in RUNTIMES}
    if planner_backends["onnx"].split_head is not None:  # vtt / vtn with the kernel installed
        rows["model (as the planner runs it)"] = {"torch": whole["torch"], "onnx": whole["onnx split"],
                                                  "int8": whole["int8 split"]}
    return rows


def stage_columns(values: dict[str, float]) -> tuple[dict[str, float], str]:
    """A stage's runtime columns and its note (the torch-only variants of the soft VI go into the note)."""
    extras = {k: v for k, v in values.items() if k not in RUNTIMES}
    note = "; ".join(f"{k} {v:.3f} ms" for k, v in extras.items())
    if "torch log-space (training code, no autograd)" in extras:
        note = ("torch column = the fused kernel (the planner's split onnx / int8 runtimes run it too); onnx / int8 "
                "columns = the one-graph files' log-space VI; " + note)
    return {k: v for k, v in values.items() if k in RUNTIMES}, note


def vi_measured_ms(stages: dict[str, dict[str, float]]) -> dict[str, float]:
    """The soft-VI stage per runtime plus the torch log-space code, for ``vi_bound_row``."""
    values = stages["soft_vi_svf"]
    return {**{rt: values[rt] for rt in RUNTIMES},
            "torch log-space": values["torch log-space (training code, no autograd)"]}


# --- whole stack -------------------------------------------------------------------------------------------
def make_backends(checkpoint: Path, split: bool = True) -> dict[str, object]:
    """The three runtimes as planner_node runs them (``split``: ONNX head / fused VI / tail for vtt and vtn), or
    with the one-graph ONNX files (``split=False``: what the per-node profiler can attribute to stages)."""
    return {"torch": TorchBackend(checkpoint, THREADS), "onnx": OnnxBackend(checkpoint, "fp32", THREADS, split),
            "int8": OnnxBackend(checkpoint, "int8", THREADS, split)}


def bench_full_stack(cfg_name: str, checkpoint: Path, repeats: int) -> dict[str, float]:
    """Median ms of raster + states + planner (+ safety gate) + one MPC solve, per runtime (no DDS): ``stack_ms``
    with the VTT gate (``mode="vtt"``), ``hybrid_stack_ms`` with planner_node's default, the hybrid planner
    (proposals scored with the learned cost maps; same scene, 60+ objects), interleaved in one loop."""
    inputs = busy_inputs(CONFIGS[cfg_name])
    rasterizer = BevRasterizer(inputs.cfg)
    scene, _ = inputs.scene(10 * S)
    backends = make_backends(checkpoint)
    pipelines = {rt: PlanningPipeline(b, inputs.cfg) for rt, b in backends.items()}
    pipelines.update({f"{rt}+hybrid": PlanningPipeline(b, inputs.cfg, mode="hybrid") for rt, b in backends.items()})
    controller = MpcController()
    objects = scene.object_frames[0] if scene.object_frames else None

    def cycle(pipeline: PlanningPipeline) -> Callable[[], object]:
        def run() -> object:
            raster = rasterizer.rasterize(scene)
            states = state_vector(scene.ego, scene.lane_map, scene.lights, inputs.cfg)
            pose = EgoPose(scene.ego.x_m, scene.ego.y_m, scene.ego.yaw_rad)
            result = pipeline.plan(raster, states, pose, scene.ego.stamp_ns, objects, scene.lane_map.lane_map,
                                   scene.route, scene.lights)
            return controller.control(scene.ego, result.trajectory, scene.ego.stamp_ns)
        return run

    both = interleaved_ms({rt: cycle(p) for rt, p in pipelines.items()}, repeats)
    raster_ms = interleaved_ms({"raster": lambda: rasterizer.rasterize(scene)}, repeats)["raster"]
    return {"stack_ms": {rt: both[rt] for rt in backends},
            "hybrid_stack_ms": {rt: both[f"{rt}+hybrid"] for rt in backends}, "raster_ms": raster_ms}


def bench_training(cfg_name: str, batch_size: int, repeats: int) -> float:
    """Training samples/s (forward + losses + backward, torch, synthetic batch)."""
    cfg = ModelConfig.from_bev_config(bev_presets.bev_preset(CONFIGS[cfg_name]), cfg_name)
    model = build_model(cfg)
    batch = synthetic_batch(cfg, batch_size, seed=0)

    def step() -> None:
        losses = compute_losses(model(batch["bev"], batch["states"]), batch, cfg)
        model.zero_grad(set_to_none=True)
        losses["total"].backward()

    return batch_size / (interleaved_ms({"step": step}, repeats, warmup=1)["step"] / 1e3)


def bench_replay(cfg_name: str, checkpoint: Path, runtime: str, bag: Path, folder: Path,
                 backend: str = "vtt") -> dict[str, float]:
    """Open-loop replay of ``bag`` through a ``vtt-stack --isolated`` process (DDS, real nodes), pipelined with two
    frames in flight (vtt-replay's default: BEV drawing and the harness overlap the planner's inference).

    Returns wall / sim seconds, frames, x real time and the median input -> plan latency (ms): from the last
    input message of a stamp to the trajectory of that stamp arriving at the harness.
    """
    from vtt_ros.harness.runner import Harness, StackOptions, StackProcess, run_open_loop  # rclpy: replay rows only

    params = [str(ROOT / "params" / "bev.yaml"), str(ROOT / "params" / GEOMETRY_PARAMS[cfg_name])]
    options = StackOptions(backend=backend, checkpoint=str(checkpoint), params_files=params, num_threads=THREADS,
                           extra_params={"runtime": runtime}, isolated=True)
    name = f"{cfg_name}_{backend}_{runtime}"
    folder.mkdir(parents=True, exist_ok=True)
    stack = StackProcess(options, folder / f"stack_{name}.log")
    harness = Harness(folder / f"replay_{name}", answer_timeout_s=60.0)
    latencies: list[float] = []
    wait_plan = harness.wait_plan

    def timed_wait(stamp_ns: int, proc: StackProcess) -> object:
        t0 = time.perf_counter()
        plan = wait_plan(stamp_ns, proc)
        latencies.append((time.perf_counter() - t0) * 1e3)
        return plan

    harness.wait_plan = timed_wait
    try:
        harness.wait_ready(stack)
        # the planner subscribes after its backend is loaded (int8 sessions take longest): wait for it
        planner_up = harness.spin_until(lambda: all(harness.node.count_subscribers(t) > 0 for t in
                                                    (topics.BEV.name, topics.BEV_STATES.name)), 60.0)
        if not planner_up:
            raise RuntimeError(f"planner_node never subscribed its inputs (log: {stack.log_path})")
        harness.spin_until(lambda: False, 1.5)  # discovery between bev_node and planner_node settles
        result = run_open_loop(harness, stack, bag, frames_in_flight=2)  # pipelined, as vtt-replay runs it
    finally:
        harness.close()
        stack.stop()
    frames = len(result.plans)
    inference_ms = planner_inference_ms(folder / f"replay_{name}")
    return {"wall_s": result.wall_s, "sim_s": result.sim_s, "frames": float(frames),
            "planner_inference_ms_per_frame": sum(inference_ms) / max(1, len(inference_ms)),
            "x_real_time": result.sim_s / max(result.wall_s, 1e-9), "wall_ms_per_frame": 1e3 * result.wall_s / frames,
            "input_to_plan_ms": statistics.median(latencies)}


def planner_inference_ms(bag: Path) -> list[float]:
    """planner_node's own backend time per frame (``backend_ms`` of its /diagnostics) from a replay's output bag:
    wall-clock time in the same run as the replay, so the overhead below compares like with like on a busy box."""
    from rosbags.highlevel import AnyReader

    from msg_adapters import jazzy_typestore
    from msg_adapters.diagnostics import diagnostics_to_health

    values = []
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topics.DIAGNOSTICS_TOPIC.name]
        for connection, _t, raw in reader.messages(connections=connections):
            for health in diagnostics_to_health(reader.deserialize(raw, connection.msgtype)):
                if "backend_ms" in health.values:
                    values.append(float(health.values["backend_ms"]))
    return values


def replay_with_retry(cfg_name: str, checkpoint: Path, runtime: str, backend: str) -> dict[str, float] | None:
    """``bench_replay`` in a kept log folder; one retry when the stack loses a frame (DDS start-up race)."""
    folder = Path(tempfile.mkdtemp(prefix="vtt_bench_replay_"))
    for attempt in range(2):
        try:
            return bench_replay(cfg_name, checkpoint, runtime, REPLAY_BAG, folder / str(attempt), backend)
        except Exception as err:  # noqa: BLE001 - a failed replay is a table row, not a crashed suite
            print(f"replay {cfg_name} {backend} {runtime} attempt {attempt}: {err}", file=sys.stderr)
    return None


# --- soft VI memory-traffic bound ---------------------------------------------------------------------------
VI_KERNELS_PER_STEP = 9  # log-space torch no-grad path per VI + SVF step (soft_vi_svf_inference): 4 + 5


def bandwidth_gbps(n_bytes: int, repeats: int = 20) -> float:
    """Copy bandwidth (read + write bytes / s) of a ``n_bytes`` float32 buffer, GB/s (median)."""
    src = np.ones(n_bytes // 4, np.float32)
    dst = np.empty_like(src)
    ms = interleaved_ms({"copy": lambda: np.copyto(dst, src)}, repeats)["copy"]
    return 2 * n_bytes / (ms / 1e3) / 1e9


def vi_bytes_per_iteration(h: int, w: int) -> int:
    """Float32 traffic of one VI step + one SVF step on an ``h x w`` grid, 9 actions, each map read or written
    once: VI reads V^{k+1} and r, writes V^k and pi^k (9 maps): 12 maps; SVF reads pi^k and P^k, writes P^{k+1}:
    11. pi^k is materialised because the backward pass finishes before the forward one starts (and training
    needs it); a fused kernel that recomputed pi from V^k, V^{k+1} and r would need 8 maps."""
    return (12 + 11) * h * w * 4


def fused_vi_bytes_per_iteration(h: int, w: int) -> tuple[int, int]:
    """Float64 traffic of one step of the fused exponential-space kernel (``vtt_ros.model.fused_vi``):
    (bytes touched, minimal bytes). Touched = every pass over a plane counted once: VI row sums read the padded
    Z^{k+1} and write the (h + 2) x w row sums; the backup reads them and g and writes Z^k. SVF: the same row
    sums of R^k, then read Z^{k+1} and g, write R^{k+1} and P^{k+1} (float32). Minimal = each distinct plane
    once (no row-sum buffer, no padding): 3 planes for the VI, 4.5 for the SVF."""
    padded, rows, plane = (h + 2) * (w + 2), (h + 2) * w, h * w
    vi = padded + 2 * rows + 2 * plane
    svf = padded + 2 * rows + 3 * plane + plane // 2
    return (vi + svf) * 8, int(7.5 * plane * 8)


def vi_working_set_bytes(h: int, w: int, horizon: int) -> int:
    """Bytes live during one VI + SVF call: the K policies (9 maps each) + value, reward, occupancy, scratch."""
    return (horizon * 9 + 2 * 9 + 4) * h * w * 4


def dispatch_floor_ms(h: int, w: int, horizon: int, repeats: int = 300) -> float:
    """``VI_KERNELS_PER_STEP`` x K x the median cost of one trivial torch kernel on a ``[1, 9, h, w]`` tensor
    (``add`` into a preallocated output): the time the step count alone costs in eager torch."""
    a, b, out = torch.ones(1, 9, h, w), torch.ones(1, 9, h, w), torch.empty(1, 9, h, w)
    with torch.inference_mode():
        one = interleaved_ms({"add": lambda: torch.add(a, b, out=out)}, repeats)["add"]
    return VI_KERNELS_PER_STEP * horizon * one


class _ViOnly(torch.nn.Module):
    """The graph's soft VI + SVF alone: (reward, goal, start, temperature) -> (svf, value)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        grid = cfg.vi_grid
        self.vi = ConvSoftValueIteration(cfg.vi_horizon, cfg.goal_miss_value, grid.height, grid.width)

    def forward(self, reward: torch.Tensor, goal: torch.Tensor, start: torch.Tensor,
                temperature: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        _, svf, value = self.vi(reward, goal, start, temperature)
        return svf, value


def onnx_vi_only_ms(cfg: ModelConfig, repeats: int = 200) -> float:
    """Median ms of the exported soft VI + SVF alone in onnxruntime, unprofiled (the per-stage numbers of the
    table come from the node profiler, which adds its own cost to each of the ~300 small VI nodes)."""
    import warnings

    import onnxruntime as ort

    grid = cfg.vi_grid
    torch.manual_seed(0)
    args = (-torch.rand(1, grid.height, grid.width) * 3.0, (torch.rand(1, grid.height, grid.width) > 0.95).float(),
            torch.tensor([list(grid.ego_cell)]), torch.ones(1))
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "vi.onnx")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(_ViOnly(cfg), args, path, dynamo=False, opset_version=17,
                              input_names=["reward", "goal", "start", "vi_temperature"], output_names=["svf", "value"])
        session = ort.InferenceSession(path, session_options(THREADS), providers=["CPUExecutionProvider"])
    feeds = dict(zip(("reward", "goal", "start", "vi_temperature"), (a.numpy() for a in args), strict=True))
    return interleaved_ms({"vi": lambda: session.run(None, feeds)}, repeats)["vi"]


def hot_vi_ms(cfg: ModelConfig, repeats: int = 300) -> dict[str, float]:
    """Soft VI + SVF alone, called back to back (inputs and scratch stay in L2): the fused kernel as the planner
    runs it, and the log-space torch code. The model-stage rows time the VI between the other stages instead
    (``interleaved_ms``), where it starts from colder caches."""
    grid = cfg.vi_grid
    torch.manual_seed(0)
    reward = -torch.rand(1, grid.height, grid.width) * 3.0
    goal = (torch.rand(1, grid.height, grid.width) > 0.95).float()
    start = torch.tensor([list(grid.ego_cell)])
    vi = SoftValueIteration(cfg.vi_horizon, cfg.goal_miss_value)
    vi.need_log_policy = vi.need_value = False  # as TorchBackend sets it
    with torch.inference_mode():
        vi(reward, goal, start)
        assert vi.last_implementation == "fused", "the fused soft-VI kernel is not installed (or fell back)"
        fused = interleaved_ms({"vi": lambda: vi(reward, goal, start)}, repeats)["vi"]
        log_space = interleaved_ms({"vi": lambda: soft_vi_svf_inference(reward, goal, start, cfg.vi_horizon,
                                                                        cfg.goal_miss_value)}, repeats // 3)["vi"]
    return {"torch (fused kernel)": fused, "torch log-space": log_space}


def vi_bound_row(cfg: ModelConfig, measured_ms: dict[str, float]) -> dict[str, object]:
    """Soft VI + SVF against a memory-traffic bound: bytes touched per iteration x K / measured bandwidth.

    Two pairings, because where the data sits decides the bandwidth: the VI alone called back to back
    (``hot_vi_ms``; the < 1 MB working set stays in L2) against the L2 copy bandwidth measured at that size,
    and the VI inside the model (``measured_ms``: the stage rows, timed between the other stages) against the
    DRAM copy bandwidth (64 MB buffers). Bytes: the fused kernel's own (``fused_vi_bytes_per_iteration``,
    touched and minimal) and, for the other implementations, the log-space formulation's
    (``vi_bytes_per_iteration``). The target (<= 2x) is judged for the planner's implementation (torch = the
    fused kernel) on the bytes it touches, in both pairings; the minimal-bytes ratios are printed too.
    """
    grid = cfg.vi_grid
    measured_ms = {**measured_ms, "onnx VI-only graph (unprofiled; int8 runs the same fp32 VI)": onnx_vi_only_ms(cfg)}
    hot_ms = hot_vi_ms(cfg)
    per_iter = vi_bytes_per_iteration(grid.height, grid.width)
    fused_touched, fused_minimal = fused_vi_bytes_per_iteration(grid.height, grid.width)
    working_set = vi_working_set_bytes(grid.height, grid.width, cfg.vi_horizon)
    dram = bandwidth_gbps(64 << 20, 10)
    l2 = bandwidth_gbps(working_set, 200)
    k = cfg.vi_horizon

    def bound(n_bytes: int, gbps: float) -> float:
        return n_bytes * k / (gbps * 1e9) * 1e3

    bound_ms = {"log_space_l2": bound(per_iter, l2), "log_space_dram": bound(per_iter, dram),
                "fused_l2": bound(fused_touched, l2), "fused_dram": bound(fused_touched, dram),
                "fused_minimal_l2": bound(fused_minimal, l2), "fused_minimal_dram": bound(fused_minimal, dram)}
    ratios = {"hot_fused_over_fused_l2": hot_ms["torch (fused kernel)"] / bound_ms["fused_l2"],
              "hot_fused_over_fused_minimal_l2": hot_ms["torch (fused kernel)"] / bound_ms["fused_minimal_l2"],
              "in_model_fused_over_fused_dram": measured_ms["torch"] / bound_ms["fused_dram"],
              "in_model_fused_over_fused_minimal_dram": measured_ms["torch"] / bound_ms["fused_minimal_dram"],
              "hot_log_space_over_log_space_l2": hot_ms["torch log-space"] / bound_ms["log_space_l2"],
              **{f"in_model_{name}_over_log_space_dram": v / bound_ms["log_space_dram"]
                 for name, v in measured_ms.items() if name != "torch"}}
    return {"grid": [grid.height, grid.width], "horizon": k, "bytes_per_iteration_log_space": per_iter,
            "bytes_per_iteration_fused_touched": fused_touched, "bytes_per_iteration_fused_minimal": fused_minimal,
            "working_set_bytes": working_set, "dram_copy_gbps": dram, "l2_copy_gbps": l2, "bound_ms": bound_ms,
            "dispatch_floor_ms_torch_log_space": dispatch_floor_ms(grid.height, grid.width, k),
            "measured_in_model_ms": measured_ms, "measured_hot_ms": hot_ms, "ratios": ratios,
            "target_met": bool(ratios["hot_fused_over_fused_l2"] <= 2.0
                               and ratios["in_model_fused_over_fused_dram"] <= 2.0)}


def vi_bound_line(cfg_name: str, b: dict) -> str:
    """Printed lines of a ``vi_bound_row``."""
    r, ms = b["ratios"], b["bound_ms"]
    return (f"soft VI+SVF {cfg_name}: fused kernel touches {b['bytes_per_iteration_fused_touched']} B/iteration "
            f"(minimal {b['bytes_per_iteration_fused_minimal']}; log-space formulation "
            f"{b['bytes_per_iteration_log_space']}) x {b['horizon']}\n"
            f"  alone, hot: {b['measured_hot_ms']['torch (fused kernel)']:.3f} ms vs L2 bound {ms['fused_l2']:.3f} ms "
            f"({b['l2_copy_gbps']:.0f} GB/s): {r['hot_fused_over_fused_l2']:.1f}x (minimal bytes "
            f"{r['hot_fused_over_fused_minimal_l2']:.1f}x); log-space torch "
            f"{b['measured_hot_ms']['torch log-space']:.3f} ms = "
            f"{r['hot_log_space_over_log_space_l2']:.1f}x its L2 bound\n"
            f"  in the model: {b['measured_in_model_ms']['torch']:.3f} ms vs DRAM bound {ms['fused_dram']:.3f} ms "
            f"({b['dram_copy_gbps']:.0f} GB/s): {r['in_model_fused_over_fused_dram']:.1f}x (minimal bytes "
            f"{r['in_model_fused_over_fused_minimal_dram']:.1f}x); others vs the log-space DRAM bound "
            f"{ms['log_space_dram']:.3f} ms: "
            + ", ".join(f"{k.removeprefix('in_model_').removesuffix('_over_log_space_dram')} {v:.1f}x"
                        for k, v in r.items() if k.endswith("_over_log_space_dram"))
            + f"\n  target <= 2x (fused kernel, both pairings): {'met' if b['target_met'] else 'MISSED'}")


# --- report ------------------------------------------------------------------------------------------------
def verdict(row: str, cfg_name: str, runtime: str, value: float, unit: str) -> str:
    """'met (...)' / 'MISSED by x unit (...)' for a targeted (row, config, runtime, unit), else ''."""
    key = (row, cfg_name, runtime)
    if key not in TARGETS or TARGETS[key][1] != unit:
        return ""
    bound, unit, kind = TARGETS[key]
    ok = value >= bound if kind == "min" else value <= bound
    if ok:
        return f"met ({'>=' if kind == 'min' else '<='} {bound:g} {unit})"
    return f"MISSED by {abs(value - bound):.1f} {unit} ({'>=' if kind == 'min' else '<='} {bound:g} {unit})"


def print_table(rows: list[dict]) -> None:
    print(f"{'row':<34}{'config':>9}{'torch':>10}{'onnx':>10}{'int8':>10}{'onnx/t':>8}{'int8/t':>8}  target")
    for r in rows:
        vals = [r.get(rt) for rt in RUNTIMES]
        cells = "".join(f"{v:>10.2f}" if isinstance(v, float) and v == v else f"{'-' if v is None else 'n/a':>10}"
                        for v in vals)
        ratios = ""
        for rt in ("onnx", "int8"):
            t, x = r.get("torch"), r.get(rt)
            ok = isinstance(t, float) and isinstance(x, float) and t == t and x == x and t > 0
            ratios += f"{x / t:>8.2f}" if ok else f"{'':>8}"
        print(f"{r['row'] + ' [' + r['unit'] + ']':<34}{r['config']:>9}{cells}{ratios}  {r.get('note', '')}")


def add(rows: list[dict], row: str, cfg_name: str, unit: str, values: dict[str, float], note: str = "") -> None:
    entry = {"row": row, "config": cfg_name, "unit": unit, **values}
    checks = [f"{rt}: {v}" for rt in RUNTIMES if rt in values and (v := verdict(row, cfg_name, rt, values[rt], unit))]
    checks += [verdict(row, cfg_name, "-", values["torch"], unit)] if "torch" in values else []
    entry["note"] = "; ".join(c for c in [note, *checks] if c)
    rows.append(entry)


def add_accuracy_rows(rows: list[dict], checkpoint: Path, cache: Path, frames: int) -> dict:
    """Open-loop Table-I metrics of a trained checkpoint under the three runtimes (val split of ``cache``)."""
    result = compare_runtimes(checkpoint, cache, frames)
    metrics = result["metrics"]
    for name in metrics["torch"]:
        if name != "samples":
            add(rows, f"accuracy: {name}", "default", "", {rt: metrics[rt][name] for rt in RUNTIMES},
                f"{result['frames']} val frames, {Path(checkpoint).name}, int8 = {result['int8_precision']}")
    return result


def training_cache(checkpoint: Path) -> Path:
    """The sample cache ``checkpoint`` was trained on (its train config's ``data.cache_dir``, relative to the
    checkout), else data/cache_fast (the 12-channel cache of the checkpoints before the speed-limit inputs)."""
    cache_dir = (read_checkpoint(checkpoint).get("train_config") or {}).get("data", {}).get("cache_dir")
    return ROOT / (cache_dir or "data/cache_fast")


def machine_info() -> dict[str, object]:
    import onnxruntime

    return {"platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
            "onnxruntime": onnxruntime.__version__, "ort_intra_op_threads": THREADS, "numpy": np.__version__,
            "load_avg_start": list(os.getloadavg()), "int8_mode": DEFAULT_INT8_MODE}


def random_checkpoint(folder: Path, cfg_name: str) -> Path:
    """A seeded random-init checkpoint of a preset (timings do not depend on the weights), reading the shipped
    checkpoint's inputs (the speed-limit channel, every state)."""
    bev_cfg = bev_presets.bev_preset(CONFIGS[cfg_name])
    cfg = ModelConfig.from_bev_config(bev_cfg, cfg_name, state_names=STATE_NAMES)
    torch.manual_seed(0)
    path = folder / f"bench_{cfg_name}.pt"
    save_checkpoint(path, build_model(cfg), cfg, bev_cfg, {"note": "bench_suite random init"})
    return path


def add_replay_rows(rows: list[dict], extra: dict, cfg_name: str, checkpoint: Path,
                    model_ms: dict[str, float]) -> None:
    """Replay rows of one config (a failed replay becomes a FAILED row)."""
    runs = {rt: replay_with_retry(cfg_name, checkpoint, rt, "vtt") for rt in RUNTIMES}
    floor = replay_with_retry(cfg_name, checkpoint, "torch", "constant_velocity")
    if not all([*runs.values(), floor]):
        rows.append({"row": "replay", "config": cfg_name, "unit": "-", "note": "FAILED twice (see stderr)"})
        return
    extra[f"replay_{cfg_name}"] = {**runs, "constant_velocity": floor}
    add(rows, "input stamp -> plan (stack, DDS)", cfg_name, "ms",
        {rt: r["input_to_plan_ms"] for rt, r in runs.items()}, "replay, median wait for a plan")
    add(rows, "replay throughput", cfg_name, "x RT", {rt: r["x_real_time"] for rt, r in runs.items()},
        f"{REPLAY_BAG.stem}, open-loop pipelined (2 frames in flight), 10 Hz frames")
    overhead = {rt: 100.0 * (1.0 - r["planner_inference_ms_per_frame"] / r["wall_ms_per_frame"])
                for rt, r in runs.items()}
    add(rows, "replay overhead beyond inference", cfg_name, "%", overhead,
        "1 - planner_node's inference ms (its /diagnostics, same run) / replay wall ms per frame; open-loop, "
        "vtt-stack --isolated, 2 frames in flight")
    add(rows, "replay wall per frame", cfg_name, "ms", {rt: r["wall_ms_per_frame"] for rt, r in runs.items()},
        f"constant-velocity planner (harness + nodes, no model): {floor['wall_ms_per_frame']:.1f} ms")


def run_config(cfg_name: str, folder: Path, repeats: int, rows: list[dict], extra: dict, replay: bool) -> None:
    checkpoint = random_checkpoint(folder, cfg_name)
    t0 = time.perf_counter()
    onnx_for_checkpoint(checkpoint, "int8")
    extra[f"export_and_quantise_s_{cfg_name}"] = time.perf_counter() - t0
    stages = bench_model_stages(cfg_name, checkpoint, repeats)
    stack = bench_full_stack(cfg_name, checkpoint, max(5, repeats // 2))
    add(rows, "BEV rasterization", cfg_name, "ms", {"torch": stack["raster_ms"]}, "runtime-independent")
    for stage, values in stages.items():
        add(rows, stage, cfg_name, "ms", *stage_columns(values))
    add_stack_rows(rows, cfg_name, stack)
    if replay:
        add_replay_rows(rows, extra, cfg_name, checkpoint, stages["model (whole graph)"])
    cfg = ModelConfig.from_bev_config(bev_presets.bev_preset(CONFIGS[cfg_name]), cfg_name)
    extra[f"soft_vi_bound_{cfg_name}"] = vi_bound_row(cfg, vi_measured_ms(stages))


def add_stack_rows(rows: list[dict], cfg_name: str, stack: dict) -> None:
    """The in-process full-stack rows (ms and Hz) of :func:`bench_full_stack`: VTT + gate and hybrid."""
    add(rows, "full stack (in-process)", cfg_name, "ms", stack["stack_ms"], "raster+states+planner+gate+MPC")
    add(rows, "full stack (in-process)", cfg_name, "Hz", {rt: 1e3 / v for rt, v in stack["stack_ms"].items()})
    add(rows, "full stack hybrid (in-process)", cfg_name, "ms", stack["hybrid_stack_ms"],
        "raster+states+model+hybrid proposals/scoring+MPC (planner_node's default backend)")
    add(rows, "full stack hybrid (in-process)", cfg_name, "Hz",
        {rt: 1e3 / v for rt, v in stack["hybrid_stack_ms"].items()})


REPLAY_ROWS = ("input stamp -> plan (stack, DDS)", "replay throughput", "replay overhead beyond inference",
               "replay wall per frame", "replay")


def rerun_replay_rows(out: Path) -> None:
    """Replace the replay rows of an existing results.json (the other rows stay as measured)."""
    result = json.loads(out.read_text())
    rows = [r for r in result["rows"] if r["row"] not in REPLAY_ROWS]
    fresh: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for cfg_name in CONFIGS:
            checkpoint = random_checkpoint(Path(tmp), cfg_name)  # as run_config (timings do not need weights)
            onnx_for_checkpoint(checkpoint, "int8")  # exported before the stacks start, not inside them
            add_replay_rows(fresh, result, cfg_name, checkpoint, {})
    result["rows"] = rows + fresh
    result["machine"]["replay_rows_load_avg_end"] = list(os.getloadavg())
    print_table(fresh)
    out.write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"replaced the replay rows in {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--quick", action="store_true", help="default config only, fewer repeats")
    parser.add_argument("--threads", type=int, default=1, help="intra-op threads (1: this machine is shared)")
    parser.add_argument("--no-replay", action="store_true", help="skip the DDS stack replay rows")
    parser.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT), help="trained checkpoint for accuracy rows")
    parser.add_argument("--cache", default=None, help="sample cache for accuracy rows (default: the one the checkpoint "
                        "was trained on, from its train config: it holds the inputs the checkpoint reads)")
    parser.add_argument("--accuracy-frames", type=int, default=300)
    parser.add_argument("--out", default=str(Path(__file__).with_name("results.json")))
    parser.add_argument("--replay-rows", action="store_true",
                        help="only re-run the replay rows (both configs) and replace them in --out")
    args = parser.parse_args()
    global THREADS
    THREADS = args.threads
    torch.set_num_threads(THREADS)
    if args.replay_rows:
        return rerun_replay_rows(Path(args.out))
    repeats = 5 if args.quick else args.repeats
    rows: list[dict] = []
    extra: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for cfg_name in (("default",) if args.quick else tuple(CONFIGS)):
            run_config(cfg_name, Path(tmp), repeats, rows, extra, replay=not args.no_replay)
    mpc = bench_mpc("default (N=30, 3 s)", MPC_CONFIGS["default (N=30, 3 s)"], 100 if args.quick else 300)
    add(rows, "MPC QP median", "-", "ms", {"torch": mpc["qp_median_ms"]}, "runtime-independent (OSQP)")
    for cfg_name in (("default",) if args.quick else tuple(CONFIGS)):
        batch = 8 if cfg_name == "default" else 2
        add(rows, "training samples/s", cfg_name, "1/s", {"torch": bench_training(cfg_name, batch, 2 if args.quick
                                                                                     else 3)},
            f"batch {batch}, forward+losses+backward")
    if args.cache is None and args.checkpoint and Path(args.checkpoint).is_file():
        args.cache = str(training_cache(Path(args.checkpoint)))
    if args.checkpoint and Path(args.checkpoint).is_file() and args.cache and Path(args.cache).is_dir():
        extra["accuracy"] = add_accuracy_rows(rows, Path(args.checkpoint), Path(args.cache), args.accuracy_frames)
    else:
        rows.append({"row": "accuracy (open loop)", "config": "default", "unit": "-",
                     "note": f"NOT MEASURED: needs a trained checkpoint ({args.checkpoint}) + cache ({args.cache})"})
    rows.append({"row": "input stamp -> command", "config": "-", "unit": "-",
                 "note": "NOT MEASURED: the controller ticks on sim time; the row above stops at the plan"})
    print_table(rows)
    for cfg_name in (("default",) if args.quick else tuple(CONFIGS)):
        print(vi_bound_line(cfg_name, extra[f"soft_vi_bound_{cfg_name}"]))
    result = {"machine": {**machine_info(), "load_avg_end": list(os.getloadavg())}, "repeats": repeats,
              "rows": rows, **extra}
    Path(args.out).write_text(json.dumps(result, indent=2, default=float) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
