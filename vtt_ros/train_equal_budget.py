"""Table I at an equal budget (issue 14): VTT, VTN, P2T and BC on the same cache, the same optimiser steps and
batch, several seeds each, evaluated on the held-out split.

Run: ``python -m vtt_ros.train_equal_budget --steps 4000 --parallel 2 --out out/equal_budget`` (``--set KEY=VALUE``
goes to every run, e.g. ``--set data.manifest=... --set data.cache_dir=...``), then
``python -m vtt_ros.model_card --equal-budget out/equal_budget/equal_budget.json --out
vtt_ros/resources/MODEL_CARD.md``.

Each (model, seed) is one ``vtt-train`` subprocess (``params/train_<kind>.yaml``, ``train_default.yaml`` for vtt)
with ``optim.max_steps=N``, ``optim.batch_size``, ``optim.epochs`` one more than N steps need (so max_steps
decides), no time budget, its ``seed``, one torch thread, and out_dir ``OUT/<model>_s<seed>``; ``--parallel`` of
them side by side. The cache is built once beforehand (every run must read the same data hash; parallel runs would
otherwise race to build it). Resumable: a run whose ``last.pt`` holds N steps is not rerun, a shorter one resumes
(vtt-train's own resume); its evaluation is kept next to it (``eval_<split>_<checkpoint>.json``).

Evaluated checkpoint: ``last.pt`` by default, the weights after exactly N steps. ``best.pt`` is the best on the
*val* split among the validations (each epoch end and the last step), i.e. after a step count that differs from
model to model and seed to seed: equal steps is the budget this table is about. ``--checkpoint best`` is there to
compare.

``--eval-data MANIFEST`` evaluates the same checkpoints on another generated set instead, e.g. new maps made
with ``vtt-data generate --held-out`` (a bigger held-out sample: the test and val splits hold only 2-3 maps each);
its cache is built with the training cache's settings, a set sharing a map with the training set is refused, the
result names it (``eval_data``) and each run's evaluation is kept per set (``eval_<split>_<checkpoint>_<hash>.json``).

Writes ``OUT/equal_budget.json``: ``rows`` (one per finished run: model, seed, steps, epochs, minutes and the
open-loop metrics; ``svf_diff_pct`` is null for a model without cost maps, bc), ``failed`` (model, seed, stage,
error, log), ``val_curves`` (per run: validation FDE@6s and loss at each epoch end and the last step, to tell a
model still improving at N steps from a converged one), and the command and settings. ``minutes`` is the run's
training wall time (``train_seconds`` of the checkpoint: summed over resumes, validation included, process
start-up and evaluation not). A failed run is reported and the others still finish; the exit status is 1 when
any failed.

An entry point next to ``vtt-train`` and the model card (it uses both; vtt_ros.train may import neither).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vtt_ros.cli_format import HelpFormatter

if TYPE_CHECKING:
    from vtt_ros.train.config import TrainConfig

MODELS = ("vtt", "vtn", "p2t", "bc")
RESULT_FILE = "equal_budget.json"
ERROR_TAIL_LINES = 25  # of a failed run's stderr, into the report


@dataclass
class Run:
    """One (model, seed) of the table."""

    model: str
    seed: int
    config: Path
    overrides: list[str]
    out_dir: Path
    cfg: TrainConfig | None = None
    state: str = "fresh"  # fresh | resume | done | failed
    error: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.model}_s{self.seed}"


def build_parser() -> argparse.ArgumentParser:
    """Argument parser (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="python -m vtt_ros.train_equal_budget", description=__doc__,
                                     formatter_class=HelpFormatter)
    parser.add_argument("--steps", type=int, required=True, help="optimiser steps of every run")
    parser.add_argument("--models", nargs="+", default=list(MODELS), help="model kinds")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1], help="seeds of every model")
    parser.add_argument("--batch-size", type=int, default=16, help="batch of every run")
    parser.add_argument("--parallel", type=int, default=2, help="runs side by side (one torch thread each)")
    parser.add_argument("--out", type=Path, required=True, help="OUT/<model>_s<seed> per run, OUT/equal_budget.json")
    parser.add_argument("--result", default=RESULT_FILE, metavar="NAME",
                        help="file name of the table in OUT (another name keeps an earlier table, e.g. when a "
                             "second invocation adds seeds of some models)")
    parser.add_argument("--config-dir", type=Path, default=Path("params"),
                        help="where train_<kind>.yaml (train_default.yaml for vtt) are")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config entry of every run, e.g. --set data.cache_dir=data/cache_fast")
    parser.add_argument("--split", default="test", help="cache split the checkpoints are evaluated on")
    parser.add_argument("--eval-data", type=Path, metavar="MANIFEST",
                        help="evaluate on this other generated set instead (its --split; e.g. made with "
                             "vtt-data generate --held-out); refused when it shares a map with the training set")
    parser.add_argument("--eval-cache", type=Path, metavar="DIR",
                        help="sample cache of --eval-data, built with the runs' cache settings when missing "
                             "(default: the runs' data.cache_dir + '_' + the set's folder name)")
    parser.add_argument("--checkpoint", choices=("last", "best"), default="last",
                        help="evaluate last.pt (after exactly --steps) or best.pt (best on val at an epoch end)")
    parser.add_argument("--nice", type=int, default=0, help="niceness of the training subprocesses")
    return parser


def config_path(config_dir: Path, model: str) -> Path:
    """``train_<model>.yaml``, or ``train_default.yaml`` for vtt (the shipped model's config)."""
    own = config_dir / f"train_{model}.yaml"
    if own.is_file() or model != "vtt":
        return own
    return config_dir / "train_default.yaml"


def run_overrides(common: list[str], model: str, seed: int, steps: int, batch_size: int, epochs: int,
                  out_dir: Path) -> list[str]:
    """The ``--set`` list of one run: the user's, then what makes the budget equal (those win)."""
    return [*common, f"model_kind={model}", f"seed={seed}", f"optim.max_steps={steps}",
            f"optim.batch_size={batch_size}", f"optim.epochs={epochs}", "optim.time_budget_s=null",
            "num_threads=1", f"out_dir={out_dir}"]


def load_config(path: Path, overrides: list[str]) -> TrainConfig:
    import yaml

    from vtt_ros.train.config import TrainConfig
    from vtt_ros.train_cli import apply_overrides

    values = yaml.safe_load(path.read_text()) or {}
    return TrainConfig.from_dict(apply_overrides(values, overrides))


def expected_hash(cfg: TrainConfig) -> str:
    """The data hash vtt-train computes for ``cfg`` (manifest + cache settings)."""
    from vtt_ros.train.cache import data_hash
    from vtt_ros.train_cli import _settings

    manifest = Path(cfg.data.manifest)
    if not manifest.is_file():
        raise FileNotFoundError(f"no manifest at {manifest}: generate logs first (vtt-data generate --out ...)")
    return data_hash(manifest.read_text(), dataclasses.asdict(_settings(cfg)))


def train_samples(cache_dir: Path, limit: int | None) -> int:
    """Samples in the cache's train split (augmented copies included, as SampleDataset loads them)."""
    from vtt_ros.train.cache import read_index

    total = sum(e["samples"] for e in (read_index(cache_dir) or {}).get("logs", []) if e["split"] == "train")
    return total if limit is None else min(total, limit)


def epochs_for(steps: int, steps_per_epoch: int) -> int:
    """Epochs to configure so that max_steps, not the epoch count, ends the run (one to spare)."""
    return math.ceil(steps / max(1, steps_per_epoch)) + 1


def run_state(out_dir: Path, steps: int, batch_size: int) -> tuple[str, str]:
    """(fresh | resume | done | failed, why) of a run directory for a budget of ``steps``.

    An unreadable last.pt or one of other data is left to vtt-train, which refuses it with its own message."""
    from vtt_ros.train.checkpoint import CheckpointError, read_checkpoint

    last = out_dir / "last.pt"
    if not last.is_file():
        return "fresh", ""
    try:
        payload = read_checkpoint(last)
    except CheckpointError as err:
        return "resume", str(err)
    done = int(payload.get("step", 0))
    batch = payload.get("train_config", {}).get("optim", {}).get("batch_size")
    if batch is not None and batch != batch_size:
        return "failed", f"{last} was trained with batch {batch}, not {batch_size}: use another --out"
    if done > steps:
        return "failed", f"{last} has {done} steps, more than the budget {steps}: use another --out"
    return ("done", "") if done == steps else ("resume", f"from step {done}")


def train_run(run: Run, nice: int, steps: int, batch_size: int) -> Run:
    """One ``vtt-train`` subprocess; stdout to OUT/<run>/train.log, stderr (tqdm, errors) to train.err. Done when
    it exits 0 with ``last.pt`` at ``steps``."""
    run.out_dir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "vtt_ros.train_cli", "--config", str(run.config)]
    for item in run.overrides:
        cmd += ["--set", item]
    if nice > 0:
        cmd = ["nice", "-n", str(nice), *cmd]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    log, err = run.out_dir / "train.log", run.out_dir / "train.err"
    with log.open("a") as out, err.open("a") as errors:
        out.write(f"$ {shlex.join(cmd)}\n")
        out.flush()
        start = err.stat().st_size
        code = subprocess.run(cmd, stdout=out, stderr=errors, env=env, check=False).returncode
    if code != 0:
        tail = error_tail(err.read_bytes()[start:].decode(errors="replace"))
        run.state, run.error = "failed", {"stage": "train", "returncode": code, "error": tail, "log": str(err)}
        return run
    state, why = run_state(run.out_dir, steps, batch_size)
    run.state = "done" if state == "done" else "failed"
    if state != "done":
        run.error = {"stage": "train", "returncode": code, "log": str(err),
                     "error": f"vtt-train exited 0 without {steps} steps in last.pt ({state} {why})"}
    return run


def error_tail(text: str) -> str:
    """The last lines of a stderr, tqdm's carriage-return redraws folded into their last state."""
    lines = [line.rsplit("\r", 1)[-1] for line in text.split("\n")]
    return "\n".join([line for line in lines if line.strip()][-ERROR_TAIL_LINES:])


def evaluate_run(run: Run, checkpoint: str, split: str, steps_per_epoch: int,
                 eval_data: dict[str, Any] | None = None) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The table row of a finished run and its validation curve ({step, fde_6s_m, val_loss} at each epoch end
    and at the last step); the evaluation is cached next to the checkpoint. ``eval_data`` ({cache_dir,
    data_hash}): evaluate on that other set's cache instead of the run's own."""
    from vtt_ros.model_card import EQUAL_BUDGET_METRICS, evaluate_checkpoint
    from vtt_ros.train.checkpoint import read_checkpoint

    last = read_checkpoint(run.out_dir / "last.pt")
    path = run.out_dir / f"{checkpoint}.pt"
    payload = last if checkpoint == "last" else read_checkpoint(path)
    cache_dir, suffix = Path(run.cfg.data.cache_dir), ""
    key = {"step": payload["step"], "data_hash": payload["data_hash"], "checkpoint": str(path)}
    if eval_data is not None:  # another set: a cache file of its own, keyed by that set's hash too
        cache_dir, suffix = Path(eval_data["cache_dir"]), f"_{eval_data['data_hash']}"
        key["eval_data_hash"] = eval_data["data_hash"]
    cached = run.out_dir / f"eval_{split}_{checkpoint}{suffix}.json"
    previous = json.loads(cached.read_text()) if cached.is_file() else {}
    if {k: previous.get(k) for k in key} == key:
        metrics = previous["metrics"]
    else:
        metrics, _meta = evaluate_checkpoint(path, cache_dir, split)
        cached.write_text(json.dumps({**key, "metrics": metrics}, indent=2))
    row = {"model": run.model, "seed": run.seed, "steps": int(payload["step"]),
           "epochs": round(payload["step"] / steps_per_epoch, 2), "minutes": round(last["train_seconds"] / 60, 3)}
    row.update({k: (float(metrics[k]) if metrics.get(k) is not None else None) for k in EQUAL_BUDGET_METRICS})
    curve = [{"step": h["step"], "fde_6s_m": h.get("fde_6s_m"), "val_loss": h.get("val_loss")}
             for h in last.get("history", [])]
    return row, curve


def plan_runs(args: argparse.Namespace) -> tuple[list[Run], dict[str, Any]]:
    """Configs of every run, the cache built once, each run's state; the settings shared by all."""
    from vtt_ros.train_cli import ensure_cache

    runs = []
    for model in args.models:
        for seed in args.seeds:
            out_dir = args.out / f"{model}_s{seed}"
            runs.append(Run(model, seed, config_path(args.config_dir, model), [], out_dir))
    hashes: dict[str, str] = {}
    for run in runs:  # epochs unknown until the cache is there: parse once with a placeholder
        try:
            run.cfg = load_config(run.config, run_overrides(args.set, run.model, run.seed, args.steps,
                                                            args.batch_size, 1, run.out_dir))
            hashes[run.name] = expected_hash(run.cfg)
        except (FileNotFoundError, ValueError) as err:
            run.state, run.error = "failed", {"stage": "config", "error": str(err), "log": str(run.config)}
    ok = [r for r in runs if r.state != "failed"]
    if not ok:
        return runs, {}
    if len(set(hashes.values())) > 1 or len({r.cfg.data.cache_dir for r in ok}) > 1:
        raise ValueError("the runs do not read the same data (data hash / cache_dir per run: "
                         f"{ {r.name: (hashes[r.name], r.cfg.data.cache_dir) for r in ok} }); "
                         "set the same data.* for all")
    first = ok[0].cfg
    data_hash = ensure_cache(first, rank=0)
    per_epoch = math.ceil(train_samples(Path(first.data.cache_dir), first.data.train_limit) / args.batch_size)
    epochs = epochs_for(args.steps, per_epoch)
    for run in ok:
        run.overrides = run_overrides(args.set, run.model, run.seed, args.steps, args.batch_size, epochs,
                                      run.out_dir)
        run.state, why = run_state(run.out_dir, args.steps, args.batch_size)
        if run.state == "failed":
            run.error = {"stage": "config", "error": why, "log": str(run.out_dir / "last.pt")}
    shared = {"data_hash": data_hash, "cache_dir": first.data.cache_dir, "manifest": first.data.manifest,
              "steps_per_epoch": per_epoch, "epochs_configured": epochs}
    if args.eval_data is not None:
        shared["eval_data"] = prepare_eval_data(first, args.eval_data, args.eval_cache, args.split)
    return runs, shared


def shared_maps(train_manifest: Path, eval_manifest: Path) -> list[str]:
    """Maps of ``eval_manifest`` that are also in ``train_manifest``, as 'eval map = training map' strings: the same
    road network (``net_sha256`` of the map's world.json, e.g. a set recorded with ``--net`` on a training map's
    net) or the same net spec / net file / sumocfg."""
    def identities(manifest: Path) -> dict[str, set[str]]:
        out = {}
        for map_id, entry in json.loads(manifest.read_text())["maps"].items():
            keys = {json.dumps({k: entry.get(k) for k in ("net_spec", "net_file", "sumocfg")}, sort_keys=True)}
            try:
                keys.add(json.loads((manifest.parent / entry["dir"] / "world.json").read_text())["net_sha256"])
            except (OSError, KeyError, ValueError):
                pass  # no world.json (a set without its maps folder): the spec alone
            out[map_id] = keys
        return out

    trained = identities(train_manifest)
    return [f"{map_id} = {train_id}" for map_id, keys in identities(eval_manifest).items()
            for train_id, train_keys in trained.items() if keys & train_keys]


def prepare_eval_data(train_cfg: TrainConfig, manifest: Path, cache_dir: Path | None, split: str) -> dict[str, Any]:
    """Check another set for evaluation and build its cache with the training cache's settings (so the models
    see the same BEV and inputs); returns {manifest, cache_dir, data_hash, maps, logs} of its ``split``."""
    if not manifest.is_file():
        raise FileNotFoundError(f"--eval-data: no manifest at {manifest}")
    overlap = shared_maps(Path(train_cfg.data.manifest), manifest)
    if overlap:
        raise ValueError(f"--eval-data {manifest} shares {len(overlap)} maps with the training set "
                         f"{train_cfg.data.manifest} ({', '.join(overlap[:5])}): not unseen maps")
    cache_dir = cache_dir or Path(f"{train_cfg.data.cache_dir}_{manifest.resolve().parent.name}")
    if Path(cache_dir).resolve() == Path(train_cfg.data.cache_dir).resolve():
        raise ValueError(f"--eval-cache {cache_dir} is the training cache: give the other set a cache of its own")
    from vtt_ros.train_cli import ensure_cache

    cfg = dataclasses.replace(train_cfg, data=dataclasses.replace(train_cfg.data, manifest=str(manifest),
                                                                  cache_dir=str(cache_dir)))
    print(f"evaluation set {manifest}: sample cache {cache_dir}", file=sys.stderr)
    data_hash = ensure_cache(cfg, rank=0)
    logs = [e for e in json.loads(manifest.read_text())["logs"] if e["split"] == split]
    if not logs:
        raise ValueError(f"--eval-data {manifest} has no '{split}' logs (a set of vtt-data generate --held-out "
                         "has only 'test')")
    return {"manifest": str(manifest), "cache_dir": str(cache_dir), "data_hash": data_hash,
            "maps": len({e["map_id"] for e in logs}), "logs": len(logs)}


def train_all(runs: list[Run], parallel: int, nice: int, steps: int, batch_size: int) -> None:
    """Train every run not done yet, ``parallel`` at a time, with a progress bar over runs."""
    from tqdm import tqdm

    todo = [r for r in runs if r.state in ("fresh", "resume")]
    bar = tqdm(total=len(runs), initial=len(runs) - len(todo), desc="equal-budget runs", unit="run")
    with ThreadPoolExecutor(max_workers=max(1, parallel)) as pool:
        futures = {pool.submit(train_run, run, nice, steps, batch_size): run for run in todo}
        for future in as_completed(futures):
            run = future.result()
            bar.set_postfix_str(f"{run.name} {run.state}")
            bar.update(1)
            if run.state == "failed":
                tqdm.write(f"{run.name} failed (exit {run.error['returncode']}; {run.error['log']}):\n"
                           f"{run.error['error']}", file=sys.stderr)
    bar.close()


def evaluate_all(runs: list[Run], checkpoint: str, split: str, steps_per_epoch: int,
                 eval_data: dict[str, Any] | None = None) -> tuple[list[dict[str, Any]],
                                                                  dict[str, list[dict[str, Any]]]]:
    """Rows of the finished runs, and their validation curves by run name."""
    from tqdm import tqdm

    rows, curves = [], {}
    where = split if eval_data is None else f"{split} of {eval_data['manifest']}"
    for run in tqdm([r for r in runs if r.state == "done"], desc=f"evaluating on {where}", unit="run"):
        try:
            row, curves[run.name] = evaluate_run(run, checkpoint, split, steps_per_epoch, eval_data)
            rows.append(row)
        except (FileNotFoundError, ValueError, KeyError) as err:
            run.state, run.error = "failed", {"stage": "eval", "error": str(err), "log": str(run.out_dir)}
            print(f"{run.name}: evaluation failed: {err}", file=sys.stderr)
    return rows, curves


def print_table(rows: list[dict[str, Any]], failed: list[dict[str, Any]]) -> None:
    from vtt_ros.metrics.report import markdown_table
    from vtt_ros.model_card import EQUAL_BUDGET_METRICS

    header = ["model", "seed", "steps", "epochs", "minutes", *EQUAL_BUDGET_METRICS]
    print(markdown_table(header, [[r[k] for k in header] for r in rows], {"seed": "{:d}", "steps": "{:d}"}))
    for entry in failed:
        print(f"FAILED {entry['model']} seed {entry['seed']} ({entry['stage']}): {entry['log']}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    started = time.time()
    from vtt_ros.logs.reader import LogError

    try:
        runs, shared = plan_runs(args)
    except (FileNotFoundError, ValueError, LogError) as err:
        print(f"equal_budget: error: {err}", file=sys.stderr)
        return 2
    rows: list[dict[str, Any]] = []
    curves: dict[str, list[dict[str, Any]]] = {}
    if shared:
        import torch

        train_all(runs, args.parallel, args.nice, args.steps, args.batch_size)
        threads = torch.get_num_threads()
        torch.set_num_threads(max(1, args.parallel))  # the evaluation has the cores the runs had
        try:
            rows, curves = evaluate_all(runs, args.checkpoint, args.split, shared["steps_per_epoch"],
                                        shared.get("eval_data"))
        finally:
            torch.set_num_threads(threads)
    failed = [{"model": r.model, "seed": r.seed, **r.error} for r in runs if r.state == "failed"]
    result = {"command": shlex.join(["python", "-m", "vtt_ros.train_equal_budget", *argv]),
              "steps": args.steps, "batch_size": args.batch_size, "models": args.models, "seeds": args.seeds,
              "split": args.split, "checkpoint": f"{args.checkpoint}.pt", "parallel": args.parallel,
              "overrides": args.set, **shared, "rows": rows, "failed": failed, "val_curves": curves,
              "wall_minutes_this_invocation": round((time.time() - started) / 60, 2)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / args.result).write_text(json.dumps(result, indent=2))
    print_table(rows, failed)
    print(f"wrote {args.out / args.result} ({len(rows)} runs, {len(failed)} failed)")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
