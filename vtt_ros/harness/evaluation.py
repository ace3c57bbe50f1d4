"""The work behind ``vtt-replay`` (:mod:`vtt_ros.harness.cli`): run every (planner, log) pair through a fresh
stack, score the results, write reports and figures. Kept apart from the command line so that
``vtt-replay --help`` imports no torch, rclpy or matplotlib."""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import pickle
import re
import shutil
import signal
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros.bev import bev_preset
from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.states import EgoPose
from vtt_ros.dds import clean_stale_shm_and_say
from vtt_ros.geometry import arc_lengths, point_at, project, world_to_ego, wrap_angle
from vtt_ros.harness.episode import EpisodeTask, write_atomically
from vtt_ros.harness.fanout import FanoutError, LocalPool, Outcome, RayPool, run_tasks
from vtt_ros.harness.runner import ReplayLossError, StackOptions
from vtt_ros.logs.reader import LogData, LogError, read_log
from vtt_ros.metrics.closed_loop import ClosedLoopEpisode, evaluate_episode
from vtt_ros.metrics.figures import Candidates, episode_figure, frame_figure, scenario_bars
from vtt_ros.metrics.open_loop import open_loop_metrics
from vtt_ros.metrics.report import OPEN_LOOP_COLUMNS, csv_table, markdown_table, summary_markdown, write_report
from vtt_ros.metrics.score import safe_stop_totals, score
from vtt_ros.metrics.turns import turn_bulge_metrics
from vtt_ros.model.grid import GridGeometry
from vtt_ros.model.targets import footprint_targets
from vtt_ros.planning.inputs import received_state_names
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.scene import EgoState, Route, Trajectory
from vtt_ros.train.dataset import unpack_occupancy
from vtt_ros.train.samples import SampleSpec, build_samples

PLANNERS_WITHOUT_COST_MAPS = frozenset({"rules", "constant_velocity"})


def find_logs(path: Path, split: str | None, per_map: int | None = None) -> list[Path]:
    """A bag directory, a folder with manifest.json (optionally one split; ``per_map``: at most that many logs of
    each map, the first in the manifest's order, so that a sample spans every map), or a folder of bags."""
    if (path / "metadata.yaml").is_file():
        return [path]
    manifest = path / "manifest.json"
    if manifest.is_file():
        entries = [e for e in json.loads(manifest.read_text())["logs"] if split is None or e["split"] == split]
        if per_map is not None:
            if per_map < 1:
                raise LogError(f"--per-map must be at least 1, got {per_map}")
            taken: Counter[str] = Counter()
            kept = []
            for e in entries:
                taken[e["map_id"]] += 1
                if taken[e["map_id"]] <= per_map:
                    kept.append(e)
            entries = kept
        return [path / e["log"] for e in entries]
    if per_map is not None:
        raise LogError(f"--per-map needs a folder with manifest.json (it names each log's map), not {path}")
    logs = sorted(p.parent for p in path.glob("*/metadata.yaml"))
    if not logs:
        raise LogError(f"no rosbag2 logs in {path} (expected metadata.yaml or a manifest.json)")
    return logs


def expert_route(log: LogData, expert_ego: list) -> Route:
    """The part of the navigation route the expert drove (a log covers only a stretch of it; ``expert_ego`` may be
    cut to the replayed span), so that the expert completes 100 % and every planner is judged on the same distance."""
    route = log.route.points
    ends = np.array([[expert_ego[0].x_m, expert_ego[0].y_m], [expert_ego[-1].x_m, expert_ego[-1].y_m]])
    s_start, s_end = project(ends, route)[0]
    if s_end <= s_start:
        return log.route
    arc = arc_lengths(route)
    inside = route[arc < s_end]
    end_xy, _heading = point_at(route, np.array([s_end]))
    return Route(log.route.stamp_ns, np.vstack([inside, end_xy]))


def plan_in_ego_frame(plan: Trajectory, pose: np.ndarray) -> np.ndarray:
    """A map-frame plan -> ``[T, 4]`` in the ego frame of ``pose`` (x, y, yaw)."""
    ego = EgoState(0, float(pose[0]), float(pose[1]), float(pose[2]))
    xy = world_to_ego(plan.xy_m, ego)
    yaw = wrap_angle(plan.yaw_rad - pose[2])
    return np.column_stack([xy, yaw, plan.speed_mps])


class Evaluation:
    """Runs every (planner, log) pair of one mode and keeps the results."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.out = Path(args.out)
        self.bev_cfg = bev_preset("fast")
        self.open_loop_arrays: dict[str, dict[str, list]] = {}
        self.episodes: dict[str, list] = {}
        self.timing: dict[str, dict[str, float]] = {}
        # planner -> (log, plan stamp) -> why a stop replaced the plan, or None
        self.safe_stops: dict[str, dict[tuple[str, int], str | None]] = {}
        self.failed: list[dict[str, Any]] = []  # episodes that failed twice: planner, log, reason, their logs

    def stack_options(self, planner: str) -> StackOptions:
        params = [str(p) for p in self.args.params] if self.args.params else []
        domain = getattr(self.args, "domain", None)
        return StackOptions(backend=planner, checkpoint=self.args.checkpoint or "", params_files=params,
                            num_threads=self.args.threads, isolated=self.args.isolated, domain_id=domain)

    def run(self, logs: list[Path]) -> None:
        """Every (planner, log) episode, each in a process of its own (``--workers`` at a time, or as Ray tasks
        with ``--ray-address``); the results are added in the order of the sequential run, so that the metrics
        do not depend on which episode finished first. Episodes already done with the same configuration
        (``--out``/episodes) are reused; a failed one lands in ``self.failed``."""
        planners = [p for p in self.args.planners if not (p == "expert" and self.args.mode == "open-loop")]
        jobs = [(planner, log) for planner in planners for log in logs]
        routes = self._check_logs(logs)
        tasks = [self._task(planner, log_path, routes[log_path]) for planner, log_path in jobs
                 if planner != "expert"]
        done = {t.name: r for t in tasks if (r := self._saved_result(t)) is not None}
        to_run = [t for t in tasks if t.name not in done]
        for task in to_run:
            self._claim_output(task)
        outcomes = {o.task.name: o for o in (run_tasks(to_run, self._pool(), self._save, desc=self.args.mode)
                                              if to_run else [])}
        for planner, log_path in jobs:
            log = read_log(log_path)
            if planner == "expert":
                self._add_episode(planner, log, self._expert_ego(log))
                continue
            name = f"{planner}/{log_path.name}"
            if name in done:
                self._add_result(planner, log, done[name])
            elif outcomes[name].ok:
                self._add_result(planner, log, outcomes[name].result)
            else:
                self.failed.append(self._failure(outcomes[name]))

    def _check_logs(self, logs: list[Path]) -> dict[Path, Route | None]:
        """Refuse logs the mode cannot use before any episode starts; world-sim: each log's expert route."""
        routes: dict[Path, Route | None] = {}
        for log_path in logs:
            log = read_log(log_path)
            if self.args.mode != "open-loop" and log.route is None:
                raise LogError(f"{log.path} has no /planning/route: closed-loop scoring needs one")
            if self.args.mode == "world-sim" and not log.world:
                raise LogError(f"{log_path} has no world.json: world-sim needs the log's SUMO world")
            routes[log_path] = expert_route(log, self._expert_ego(log)) \
                if self.args.mode == "world-sim" and log.route is not None else None
        return routes

    def _task(self, planner: str, log_path: Path, route: Route | None) -> EpisodeTask:
        # absolute paths: a Ray task or episode process may start in another working directory
        options = asdict(self.stack_options(planner))
        options["params_files"] = [str(Path(p).resolve()) for p in options["params_files"]]
        if options["checkpoint"]:
            options["checkpoint"] = str(Path(options["checkpoint"]).resolve())
        out = self.out.resolve()
        task = EpisodeTask(planner=planner, mode=self.args.mode, log_path=log_path.resolve(),
                           bag_out=out / "bags" / planner / log_path.name,
                           stack_log=out / f"stack_{planner}_{log_path.name}.log", options=options,
                           max_seconds=self.args.max_seconds, frames_in_flight=self.args.frames_in_flight,
                           expect_cost_maps=planner not in PLANNERS_WITHOUT_COST_MAPS,
                           wheelbase_m=self.bev_cfg.vehicle.wheelbase_m,
                           sensor_range_m=getattr(self.args, "sensor_range_m", 50.0),
                           timeout_factor=getattr(self.args, "timeout_factor", 1.0), route=route)
        task.key = task_key(task)
        return task

    def _pool(self) -> LocalPool | RayPool:
        address = getattr(self.args, "ray_address", None)
        # vtt-replay's parser gives the default (cli.STALL_TIMEOUT_S); a Namespace without it: no watchdog
        stall_timeout_s = getattr(self.args, "stall_timeout_s", None) or None
        if address:
            return RayPool(address, stall_timeout_s=stall_timeout_s)
        return LocalPool(getattr(self.args, "workers", 1), self.out / "episodes", stall_timeout_s)

    def _state_path(self, task: EpisodeTask, suffix: str) -> Path:
        return self.out / "episodes" / f"{task.planner}__{task.log_path.name}{suffix}"

    def _saved_result(self, task: EpisodeTask) -> Any:
        """The result an earlier run into the same --out saved for this episode with the same configuration."""
        path = self._state_path(task, ".pkl")
        if not path.is_file():
            return None
        try:
            saved = pickle.loads(path.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
            return None
        return saved["result"] if saved.get("key") == task.key else None

    def _claim_output(self, task: EpisodeTask) -> None:
        """Before an episode runs: its earlier output bag is replaced (a bag that an interrupted attempt left
        without metadata.yaml is ours too when this run's episode state says so); anything else is an error."""
        state = self._state_path(task, ".json")
        if task.bag_out.exists() and not (task.bag_out / "metadata.yaml").is_file() and state.is_file():
            shutil.rmtree(task.bag_out)
        replace_previous_output(task.bag_out)
        self._write_state(task, {"status": "pending"})

    def _write_state(self, task: EpisodeTask, state: dict) -> None:
        path = self._state_path(task, ".json")
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {"episode": task.name, "planner": task.planner, "log": str(task.log_path), "key": task.key,
                   **state}
        path.write_text(json.dumps(payload, indent=2) + "\n")

    def _save(self, outcome: Outcome) -> None:
        """Written as each episode finishes: its result (resumable) and its state (done / failed + why)."""
        task = outcome.task
        result_path = self._state_path(task, ".pkl")
        if outcome.ok:
            write_atomically(result_path, {"key": task.key, "result": outcome.result})
            self._write_state(task, {"status": "done", "attempts": outcome.attempts,
                                     "wall_s": getattr(outcome.result, "wall_s", None)})
        else:
            result_path.unlink(missing_ok=True)
            self._write_state(task, {"status": "failed", "attempts": outcome.attempts, "reason": outcome.reason,
                                     "episode_log": str(self._state_path(task, ".log")),
                                     "stack_log": str(task.stack_log)})

    def _failure(self, outcome: Outcome) -> dict[str, Any]:
        task = outcome.task
        return {"planner": task.planner, "log": str(task.log_path), "reason": outcome.reason,
                "attempts": outcome.attempts, "episode_log": str(self._state_path(task, ".log")),
                "stack_log": str(task.stack_log)}

    def _add_result(self, planner: str, log: LogData, result: Any) -> None:
        """One finished episode's ReplayResult into the tables (as the sequential loop added it)."""
        if self.args.mode == "open-loop":
            self._add_open_loop(planner, log, result.plans, result.cost_maps)
        elif self.args.mode == "log-sim":
            self._add_episode(planner, log, result.ego)
        else:
            self._add_episode(planner, log, result.ego, result.objects, result.lights)
        self.safe_stops.setdefault(planner, {}).update(
            {(log.path.name, stamp): reason for stamp, reason in result.safe_stops.items()})
        timing = self.timing.setdefault(planner, {"wall_s": 0.0, "sim_s": 0.0})
        timing["wall_s"] += result.wall_s
        timing["sim_s"] += result.sim_s

    def _add_open_loop(self, planner: str, log: LogData, plans: dict[int, Trajectory],
                       cost_maps: dict[int, np.ndarray]) -> None:
        samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, self.bev_cfg,
                                SampleSpec(sample_every_s=0.1))
        store = self.open_loop_arrays.setdefault(planner, {"pred": [], "expert": [], "bev": [], "occ": [],
                                                           "cost": [], "target": []})
        for i, stamp in enumerate(samples["stamp_ns"]):
            if int(stamp) not in plans:
                continue
            store["pred"].append(plan_in_ego_frame(plans[int(stamp)], samples["pose"][i]))
            store["expert"].append(samples["future"][i])
            store["bev"].append(samples["bev"][i])
            store["occ"].append(unpack_occupancy(samples["future_occ"][i], self.bev_cfg.width_px))
            if int(stamp) in cost_maps:
                store["cost"].append(cost_maps[int(stamp)])
                store["target"].append(self._footprint_targets(samples["future"][i], cost_maps[int(stamp)].shape))

    def _footprint_targets(self, future: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        """The expert's future footprint on the published cost-map grid (for the SVF diff)."""
        stride = self.bev_cfg.height_px / shape[1]
        grid = GridGeometry(shape[1], shape[2], stride, self.bev_cfg.resolution_m, self.bev_cfg.ego_row,
                            self.bev_cfg.ego_col)
        v = self.bev_cfg.vehicle
        return footprint_targets(future, grid, v.length_m, v.width_m, v.rear_overhang_m)

    def _add_episode(self, planner: str, log: LogData, ego: list, objects: list | None = None,
                     lights: list | None = None) -> None:
        if log.route is None:
            raise LogError(f"{log.path} has no /planning/route: closed-loop scoring needs one")
        expert = self._expert_ego(log)
        episode = ClosedLoopEpisode(name=log.path.name, ego=ego, route=expert_route(log, expert),
                                    lane_map=log.lane_map,
                                    objects=log.objects if objects is None else objects,
                                    lights=log.lights if lights is None else lights,
                                    scenario_types=tuple(log.scenario_types),
                                    expert_duration_s=(expert[-1].stamp_ns - expert[0].stamp_ns) / 1e9)
        metrics = evaluate_episode(episode)
        self.episodes.setdefault(planner, []).append((episode, metrics))

    def _expert_ego(self, log: LogData) -> list:
        """The log's ego states over the replayed span (``--max-seconds``)."""
        if self.args.max_seconds is None:
            return log.ego
        end_ns = log.ego[0].stamp_ns + int(self.args.max_seconds * 1e9)
        return [e for e in log.ego if e.stamp_ns <= end_ns]

    def open_loop_table(self) -> dict[str, dict[str, float]]:
        table = {}
        for planner, arrays in self.open_loop_arrays.items():
            if arrays["pred"]:
                with_costs = len(arrays["cost"]) == len(arrays["pred"])
                table[planner] = open_loop_metrics(
                    *(np.asarray(arrays[k]) for k in ("pred", "expert", "bev", "occ")), self.bev_cfg,
                    cost_maps=np.asarray(arrays["cost"]) if with_costs else None,
                    cost_targets=np.asarray(arrays["target"]) if with_costs else None)
                table[planner].update(safe_stop_summary(self.safe_stops.get(planner, {})))
                # turn bulge: the largest swing opposite to the turn in the first 2 s, plan and expert
                table[planner].update(turn_bulge_metrics(np.asarray(arrays["pred"]), np.asarray(arrays["expert"]),
                                                         SampleSpec().dt_s))
        return table

    def scored(self) -> dict[str, dict[str, Any]]:
        out = {}
        for planner, pairs in self.episodes.items():
            out[planner] = score([m for _e, m in pairs])
            if planner in self.safe_stops:
                out[planner]["overall"].update(safe_stop_summary(self.safe_stops[planner]))
            if planner in self.timing:
                t = self.timing[planner]
                out[planner]["replay"] = {**t, "x_real_time": t["sim_s"] / max(t["wall_s"], 1e-9)}
        return out


def safe_stop_summary(frames: dict[tuple[str, int], str | None]) -> dict[str, Any]:
    """``safe_stop_frames_pct`` (frames where a stop replaced the plan) and ``safe_stop_reasons`` (reason with its
    numbers masked -> frames), from the planner's per-frame reports."""
    reasons = Counter(re.sub(r"-?\d+(\.\d+)?", "#", r) for r in frames.values() if r is not None)
    return safe_stop_totals(reasons, len(frames))


def write_figures(evaluation: Evaluation, scored: dict[str, Any], logs: list[Path]) -> list[Path]:
    """Per-scenario DS bars, each episode's top view, and one BEV + cost map frame per log (offline model)."""
    figures_dir = evaluation.out / "figures"
    paths = []
    if scored:
        paths.append(scenario_bars(figures_dir / "driving_score_per_scenario.png", scored))
    for planner, pairs in evaluation.episodes.items():
        for episode, metrics in pairs:
            paths.append(episode_figure(figures_dir / f"episode_{planner}_{episode.name}.png", episode, metrics))
    if "vtt" in evaluation.args.planners:
        paths += _frame_figures(evaluation, logs, figures_dir)
    return paths


def _frame_figures(evaluation: Evaluation, logs: list[Path], figures_dir: Path) -> list[Path]:
    backend = TorchBackend(evaluation.args.checkpoint or None, evaluation.args.threads)
    # the checkpoint's own BEV and states (a model with the speed-limit inputs gets them), not a fixed preset
    bev_cfg, state_names = backend.bev_cfg, received_state_names(backend.model_cfg.state_names)
    paths = []
    for log_path in logs:
        log = read_log(log_path)
        samples = build_samples(log.lane_map, log.route, log.ego, log.objects, log.lights, bev_cfg,
                                SampleSpec(sample_every_s=0.5), state_names=state_names)
        if len(samples["stamp_ns"]) == 0:
            continue
        i = len(samples["stamp_ns"]) // 2
        output = backend.infer(samples["bev"][i], samples["states"][i])
        candidates = _hybrid_candidates(backend, bev_cfg, log, samples, i)
        paths.append(frame_figure(figures_dir / f"frame_{log_path.name}.png", samples["bev"][i], bev_cfg,
                                  output, samples["future"][i], title=f"{log_path.name} t={i * 0.5 + 2:.1f} s",
                                  candidates=candidates))
    return paths


def _hybrid_candidates(backend: TorchBackend, bev_cfg: BevConfig, log: LogData, samples: dict,
                       i: int) -> Candidates | None:
    """The hybrid planner's proposals and scores at sample ``i`` (the log's newest inputs at its stamp)."""
    stamp = int(samples["stamp_ns"][i])
    pose = samples["pose"][i]

    def newest(frames: list) -> object | None:
        before = [f for f in frames if f.stamp_ns <= stamp]
        return before[-1] if before else None

    pipeline = PlanningPipeline(backend, bev_cfg, mode="hybrid")
    result = pipeline.plan(samples["bev"][i], samples["states"][i], EgoPose(*map(float, pose[:3])), stamp,
                           newest(log.objects), log.lane_map, log.route, newest(log.lights))
    if result.hybrid is None:
        return None
    return Candidates(result.hybrid.candidates, result.hybrid.total, result.hybrid.index)


def write_open_loop_report(out: Path, open_loop: dict[str, dict[str, float]]) -> str:
    """metrics.json + summary.md / .csv with the paper's Table I columns, one row per planner."""
    header = ["planner"] + [c[1] for c in OPEN_LOOP_COLUMNS] + ["samples"]
    rows = [[name] + [m.get(c[0]) for c in OPEN_LOOP_COLUMNS] + [int(m.get("samples", 0))]
            for name, m in open_loop.items()]
    text = "## Open loop (Table I)\n\n" + markdown_table(header, rows, {c[1]: c[2] for c in OPEN_LOOP_COLUMNS})
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps({n: {"open_loop": m} for n, m in open_loop.items()}, indent=2))
    (out / "summary.md").write_text(text)
    (out / "summary.csv").write_text(csv_table(header, rows))
    return text


def _file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes ("" for an empty path: the default, e.g. the shipped checkpoint)."""
    if not path:
        return ""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return f"unreadable:{path}"


def task_key(task: EpisodeTask) -> str:
    """A hash of everything an episode's result depends on: the mode, planner and replay settings, the stack's
    options with the contents of its params files and checkpoint, and the log (path, size and time of its
    metadata). A resumed run reuses a saved result only when this matches; the ROS domain is left out."""
    options = {k: v for k, v in task.options.items() if k != "domain_id"}
    metadata = Path(task.log_path) / "metadata.yaml"
    stat = metadata.stat() if metadata.is_file() else None
    config = {"planner": task.planner, "mode": task.mode, "log": str(Path(task.log_path).resolve()),
              "log_stat": [stat.st_size, stat.st_mtime_ns] if stat else None, "options": options,
              "params": [_file_digest(p) for p in task.options.get("params_files", [])],
              "checkpoint": _file_digest(task.options.get("checkpoint", "")),
              "max_seconds": task.max_seconds, "frames_in_flight": task.frames_in_flight,
              "sensor_range_m": task.sensor_range_m, "timeout_factor": task.timeout_factor}
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def write_failures(out: Path, failed: list[dict[str, Any]]) -> str:
    """Add the failed episodes to metrics.json (``failed_episodes``) and summary.md; the Markdown added."""
    metrics_path = out / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    metrics["failed_episodes"] = failed
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    if not failed:
        return ""
    rows = [[f["planner"], Path(f["log"]).name, f["attempts"], f["reason"], f["log"]] for f in failed]
    text = "\n\n## Failed episodes (not scored)\n\n" + markdown_table(
        ["planner", "log", "attempts", "reason", "log path"], rows)
    with open(out / "summary.md", "a") as f:
        f.write(text)
    return text


def replace_previous_output(bag_out: Path) -> None:
    """A re-run into the same --out replaces its own earlier output bag; anything else there is an error."""
    if not bag_out.exists():
        return
    if not (bag_out / "metadata.yaml").is_file():
        raise LogError(f"{bag_out} exists and is not an output bag of an earlier run; choose another --out")
    shutil.rmtree(bag_out)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within: SIGTERM raises KeyboardInterrupt in the main thread (then the running episodes are stopped)."""
    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt
    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave SIGTERM alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_replay(args: argparse.Namespace) -> int:
    """Everything ``vtt-replay`` does after parsing: select the logs, run and score them, write the report and
    the figures; prints the summary. Returns the exit code (1 with a one-line error on a bad log or a lost
    message)."""
    started = time.monotonic()
    try:
        logs = find_logs(Path(args.logs), args.split, getattr(args, "per_map", None))[:args.limit]
        if not logs:
            raise LogError(f"no logs selected in {args.logs}")
        evaluation = Evaluation(args)
        if not getattr(args, "ray_address", None):  # the episodes' participants start on this machine
            clean_stale_shm_and_say("vtt-replay")
        with sigterm_as_interrupt():  # a SIGTERM stops the episodes (own sessions) like a Ctrl-C
            evaluation.run(logs)
    except (LogError, ReplayLossError, FileNotFoundError, ValueError, FanoutError) as err:
        print(f"vtt-replay: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"vtt-replay: interrupted; the episodes that finished are saved in {Path(args.out) / 'episodes'}: "
              "the same command resumes", file=sys.stderr)
        return 130
    scored = evaluation.scored()
    open_loop = evaluation.open_loop_table()
    if scored:
        write_report(evaluation.out, scored, open_loop)
        text = summary_markdown(scored, open_loop)
    else:
        text = write_open_loop_report(evaluation.out, open_loop)
    text += write_failures(evaluation.out, evaluation.failed)
    if not args.no_figures:
        write_figures(evaluation, scored, logs)
    print(text)
    print(f"\n{len(logs)} logs, {args.mode}, {time.monotonic() - started:.0f} s; results in {evaluation.out}")
    if evaluation.failed:
        print(f"vtt-replay: {len(evaluation.failed)} episode(s) failed and were not scored (metrics.json "
              "failed_episodes)", file=sys.stderr)
        return 1
    return 0
