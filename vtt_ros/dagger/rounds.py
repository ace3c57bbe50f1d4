"""The rounds of ``vtt-dagger`` (its command line and the method: :mod:`vtt_ros.dagger.cli`): roll out,
record, relabel, aggregate, fine-tune; resumable. Kept apart from the command line so that ``vtt-dagger --help``
imports no torch.

Every rollout (drive, record, relabel, cache one log) runs in a process of its own (``python -m
vtt_ros.dagger.rollout_job``; libsumo runs one world per process), ``workers`` at a time or as Ray tasks
(:mod:`vtt_ros.fanout`): a crashed rollout is retried once, then reported and left out of that round's
aggregate (``failed_rollouts`` in the round's record); the same results as one at a time."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from vtt_ros.dagger.aggregate import (
    aggregated_manifest,
    build_aggregate_cache,
    dagger_entry,
    map_splits,
    rollout_candidates,
)
from vtt_ros.dagger.finetune import FinetuneSettings, finetune, finetune_config
from vtt_ros.dagger.relabel import RelabelConfig
from vtt_ros.dagger.rollout import RolloutConfig, rollout_world_sim
from vtt_ros.dagger.samples import relabel_log, relabelled_samples, save_labels, write_rollout_log
from vtt_ros.fanout import make_pool, run_tasks
from vtt_ros.logs.reader import read_log
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.sim.sumo_env import SimError
from vtt_ros.train.cache import read_index, save_samples
from vtt_ros.train.checkpoint import read_checkpoint

STATE_FILE = "dagger.json"
ROLLOUT_FILE = "rollout.json"  # next to a recorded drive: its statistics (the drive is reused on a re-run)
ROLLOUT_RUNNER = "vtt_ros.dagger.rollout_job"


@dataclasses.dataclass
class RoundPlan:
    """Everything a round needs (from the command line)."""

    out: Path
    manifest_path: Path
    expert_cache: Path
    logs: int | None
    rollout: RolloutConfig
    relabel: RelabelConfig
    finetune: FinetuneSettings
    threads: int
    seed: int
    control: bool
    workers: int = 1  # rollout processes at a time
    ray_address: str | None = None  # rollouts as tasks on this Ray cluster instead


@dataclasses.dataclass
class RolloutTask:
    """One log's rollout in round ``k`` (picklable: everything its process needs)."""

    plan: RoundPlan
    k: int
    policy: Path
    source: dict[str, Any]  # the expert log's manifest entry
    splits: dict[str, str]

    @property
    def name(self) -> str:
        return Path(self.source["log"]).name


def _load_state(out: Path) -> dict[str, Any]:
    path = out / STATE_FILE
    return json.loads(path.read_text()) if path.is_file() else {"rounds": []}


def _save_state(out: Path, state: dict[str, Any]) -> None:
    tmp = out / (STATE_FILE + ".tmp")
    tmp.write_text(json.dumps(state, indent=2))
    tmp.replace(out / STATE_FILE)


def _sample_files(plan: RoundPlan, k: int, name: str) -> tuple[Path, Path]:
    samples = plan.out / f"round_{k}" / "samples"
    return samples / f"{name}.json", samples / f"{name}.npz"


def collect_round(plan: RoundPlan, k: int, policy: Path, expert: dict[str, Any]
                  ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Roll out, record, relabel and cache one round's logs (finished ones are reused), each in a process of
    its own; (their entries in the order of the seeded choice, the failed rollouts: log, reason, attempts)."""
    splits = map_splits(expert)
    names, done, tasks = [], {}, []
    for source in rollout_candidates(expert, plan.logs, plan.seed + k):
        task = RolloutTask(plan, k, policy, source, splits)
        names.append(task.name)
        stats_path, npz = _sample_files(plan, k, task.name)
        if stats_path.is_file() and npz.is_file():
            done[task.name] = json.loads(stats_path.read_text())
        else:
            tasks.append(task)
    failed = []
    if tasks:
        pool = make_pool(ROLLOUT_RUNNER, plan.out / f"round_{k}" / "jobs", plan.workers, plan.ray_address)
        for outcome in run_tasks(tasks, pool, desc=f"round {k} rollouts", prog="vtt-dagger", unit="log"):
            if not outcome.ok:
                failed.append({"log": outcome.task.source["log"], "reason": outcome.reason,
                               "attempts": outcome.attempts})
            elif "skipped" in outcome.result:
                tqdm.write(f"vtt-dagger: skipping {outcome.result['skipped']}")
            else:
                done[outcome.task.name] = outcome.result
    return [done[name] for name in names if name in done], failed


def run_rollout(task: RolloutTask) -> dict[str, Any]:
    """In the rollout's process: drive, record, relabel and cache one log; its result (``{"entry",
    "samples_file", "samples"}``, also written to ``round_k/samples/<log>.json``) or ``{"skipped": why}``."""
    plan, k = task.plan, task.k
    backend = TorchBackend(task.policy, plan.threads)
    log_dir = plan.out / f"round_{k}" / "logs" / task.name
    stats_path, npz = _sample_files(plan, k, task.name)
    started = time.monotonic()
    src = read_log(plan.manifest_path.parent / task.source["log"])
    rollout_stats = _rollout(plan, k, task.policy, backend, src, log_dir)
    if isinstance(rollout_stats, str):
        return {"skipped": rollout_stats}
    labels = relabel_log(read_log(log_dir), src, backend.bev_cfg, plan.relabel)
    save_labels(log_dir, labels)
    # the policy's own states (a checkpoint with speed_limit_mps fine-tunes on samples that have it)
    state_names = tuple(backend.model_cfg.state_names)
    samples = relabelled_samples(log_dir, backend.bev_cfg, plan.relabel, state_names)
    save_samples(npz, samples)
    stats = {**rollout_stats, "labelled_states": int(len(labels["valid"])),
             "labels": int(labels["valid"].sum()), "samples": int(len(samples["stamp_ns"])),
             "mean_offset_m": round(float(np.mean(labels["offset_m"])) if len(labels["offset_m"]) else 0.0, 3),
             "wall_s": round(time.monotonic() - started, 1)}
    entry = dagger_entry(task.source, log_dir, plan.out, k, task.splits, stats)
    result = {"entry": entry, "samples_file": str(npz), "samples": stats["samples"]}
    stats_path.write_text(json.dumps(result, indent=2))
    return result


def _rollout(plan: RoundPlan, k: int, policy: Path, backend: object, src: object, log_dir: Path
             ) -> dict[str, Any] | str:
    """Drive and record one log (or reuse its recorded drive: ``rollout.json`` next to the bag); its stats,
    or why the world cannot be restarted."""
    done = log_dir / ROLLOUT_FILE
    if done.is_file() and (log_dir / "metadata.yaml").is_file():
        return json.loads(done.read_text())
    started = time.monotonic()
    try:
        rollout = rollout_world_sim(src, backend, backend.bev_cfg, plan.rollout)
    except SimError as err:  # e.g. the ego is never inserted: skip this world
        return f"{src.path}: {err}"
    write_rollout_log(log_dir, rollout, src, k, str(policy))
    stats = {"rollout_s": round(rollout.duration_s, 1), "end_reason": rollout.end_reason,
             "max_deviation_m": round(rollout.max_deviation_m, 2), "safe_stops": rollout.safe_stops,
             "brakes": rollout.brakes, "wall_rollout_s": round(time.monotonic() - started, 1)}
    done.write_text(json.dumps(stats, indent=2))
    return stats


def _export(src: Path, dst: Path, info: dict[str, Any]) -> Path:
    """A training checkpoint without optimiser state, with the DAgger provenance (what would be shipped)."""
    payload = read_checkpoint(src)
    for key in ("optimizer", "scheduler"):
        payload.pop(key, None)
    payload["dagger"] = info
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, dst)
    return dst


def _round_scalars(out: Path, k: int, results: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    stats = [r["entry"] for r in results]
    writer = SummaryWriter(str(out / "tb"))
    values = {
        "rollouts": len(stats), "samples": sum(r["samples"] for r in results),
        "label_rate": sum(s["labels"] for s in stats) / max(1, sum(s["labelled_states"] for s in stats)),
        "lost_rate": float(np.mean([s["end_reason"] == "lost" for s in stats])) if stats else 0.0,
        "mean_max_deviation_m": float(np.mean([s["max_deviation_m"] for s in stats])) if stats else 0.0,
        "mean_offset_m": float(np.mean([s["mean_offset_m"] for s in stats])) if stats else 0.0,
        "safe_stops_per_log": float(np.mean([s["safe_stops"] for s in stats])) if stats else 0.0,
        "finetune_steps": summary.get("step", 0), "val_fde_6s_m": summary.get("best_fde_6s_m", float("nan")),
    }
    for key, value in values.items():
        writer.add_scalar(f"dagger/{key}", value, k)
    writer.close()


def run(plan: RoundPlan, checkpoint: Path, rounds: int) -> dict[str, Any]:
    """All rounds (resuming finished ones); returns the state written to ``DIR/dagger.json``."""
    plan.out.mkdir(parents=True, exist_ok=True)
    expert = json.loads(plan.manifest_path.read_text())
    state = _load_state(plan.out)
    policy = checkpoint
    all_results: list[dict[str, Any]] = []
    for k in range(1, rounds + 1):
        done = next((r for r in state["rounds"] if r["round"] == k), None)
        round_dir = plan.out / f"round_{k}"
        if done is not None and Path(done["checkpoint"]).is_file():
            all_results += [json.loads(p.read_text()) for p in sorted((round_dir / "samples").glob("*.json"))]
            policy = Path(done["checkpoint"])
            continue
        results, failed = collect_round(plan, k, policy, expert)
        all_results += results
        manifest = aggregated_manifest(expert, plan.manifest_path.parent, [r["entry"] for r in all_results],
                                       plan.out)
        (plan.out / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True))
        dagger = [(r["entry"], Path(r["samples_file"]), r["samples"]) for r in all_results if r["samples"] > 0]
        _index, hash_ = build_aggregate_cache(plan.expert_cache, dagger, round_dir / "cache", manifest)
        cfg = finetune_config(policy, round_dir / "cache", round_dir / "train", plan.finetune)
        summary = finetune(policy, cfg, hash_)
        info = {"round": k, "parent": str(policy), "logs": len(results), "dagger_samples":
                sum(n for _e, _p, n in dagger), "steps": summary["step"], "data_hash": hash_}
        exported = _export(round_dir / "train" / "best.pt", round_dir / f"vtt_dagger_round{k}.pt", info)
        record = {**info, "checkpoint": str(exported), "summary": {k2: v for k2, v in summary.items()
                                                                   if k2 != "history"}}
        if failed:  # reported, and left out of this round's aggregate
            record["failed_rollouts"] = failed
        if plan.control:
            record["control"] = str(_control(plan, k, checkpoint, summary["step"]))
        _round_scalars(plan.out, k, results, summary)
        state["rounds"] = [r for r in state["rounds"] if r["round"] != k] + [record]
        _save_state(plan.out, state)
        policy = exported
    return state


def _control(plan: RoundPlan, k: int, checkpoint: Path, steps: int) -> Path:
    """The input checkpoint fine-tuned for ``steps`` on the original data only (same settings)."""
    base = read_index(plan.expert_cache)
    if base is None:
        raise FileNotFoundError(f"no sample cache in {plan.expert_cache}")
    control_dir = plan.out / f"round_{k}" / "control"
    settings = dataclasses.replace(plan.finetune, max_steps=steps, epochs=max(plan.finetune.epochs, 2))
    cfg = finetune_config(checkpoint, plan.expert_cache, control_dir, settings)
    summary = finetune(checkpoint, cfg, base["data_hash"])
    return _export(control_dir / "best.pt", plan.out / f"round_{k}" / f"vtt_control_round{k}.pt",
                   {"round": k, "control": True, "parent": str(checkpoint), "steps": summary["step"]})
