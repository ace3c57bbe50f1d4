"""vtt-dagger --checkpoint C --rounds R --out DIR: DAgger-style closed-loop data aggregation in world-sim.

Each round k = 1..R:

1. roll out the current policy closed-loop in world-sim (vtt_ros.dagger.rollout.rollout_world_sim,
   the nodes' core functions in one process) on --logs expert logs drawn from the training maps;
2. record every drive as a log in the expert-log bag format (DIR/round_k/logs/<log>, source: dagger)
   and relabel its visited states with the OSQP recovery expert rejoining the expert's route at the
   expert's speed profile (vtt_ros.dagger.relabel says why this expert and not SUMO's driver);
3. aggregate with the original data, split by map (DIR/manifest.json, DIR/round_k/cache; held-out
   maps are refused, vtt_ros.dagger.aggregate.check_no_leak);
4. fine-tune the policy from its own weights on the aggregate (vtt-train's Trainer: tqdm, TensorBoard in
   DIR/round_k/train/tb, checkpoints, resume) and export DIR/round_k/vtt_dagger_round<k>.pt.

With --control the input checkpoint is also fine-tuned for the same number of steps on the original data
only (DIR/round_k/control), the like-for-like baseline for "did the DAgger data help".

Every rollout runs in a process of its own, --workers at a time, or as one task each on an existing Ray cluster
(--ray-address; optional extra: pip install 'vtt_ros[ray]'; --out, --manifest's logs and the checkpoint on
storage every node shares); a crashed rollout is retried once, then reported and left out of that round.

Resumable: finished rollouts (DIR/round_k/samples/<log>.json), training (last.pt) and rounds
(DIR/dagger.json) are kept; run the same command again to continue. Round statistics go to DIR/tb.
Evaluate with the ROS harness (vtt-replay data/expert --split test --mode world-sim --checkpoint ... --out ...).

This module holds only the command line (argparse, nothing heavy: --help stays fast); the rounds are in
vtt_ros.dagger.rounds.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-dagger (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="vtt-dagger", formatter_class=HelpFormatter,
                                     description=__doc__.split("\n\nThis module")[0])
    parser.add_argument("--checkpoint", required=True, type=Path, help="the policy of round 1")
    parser.add_argument("--rounds", type=int, default=1,
                        help="DAgger rounds (each: roll out, relabel, aggregate, fine-tune)")
    parser.add_argument("--out", required=True, type=Path, help="output folder (logs, caches, checkpoints)")
    # the defaults: the shipped checkpoint's data (its cache holds the speed-limit inputs it reads)
    parser.add_argument("--manifest", type=Path, default=Path("data/expert10h/manifest.json"),
                        help="manifest of the expert logs (vtt-data generate)")
    parser.add_argument("--cache", type=Path, default=Path("data/cache10h_fast_limits"),
                        help="the expert sample cache (with the inputs the policy reads)")
    parser.add_argument("--logs", type=int, default=24, help="training logs driven per round (seeded choice)")
    parser.add_argument("--max-seconds", type=float, default=40.0, help="drive at most this much of each log, s")
    parser.add_argument("--sensor-range-m", type=float, default=60.0, help="world-sim perception range, m")
    parser.add_argument("--max-deviation-m", type=float, default=8.0, help="end a drive this far off the route, m")
    parser.add_argument("--epochs", type=int, default=1, help="fine-tune epochs over the aggregate per round")
    parser.add_argument("--lr", type=float, default=2e-4, help="fine-tune learning rate")
    parser.add_argument("--batch-size", type=int, default=16, help="fine-tune batch size")
    parser.add_argument("--max-steps", type=int, default=None, help="cap the fine-tune steps per round")
    parser.add_argument("--train-limit", type=int, default=None, help="cap the training samples (smoke runs)")
    parser.add_argument("--val-limit", type=int, default=None, help="cap the validation samples")
    parser.add_argument("--val-batches", type=int, default=None, help="cap the validation batches per evaluation")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (rollouts and training)")
    parser.add_argument("--workers", type=int, default=1, help="rollout processes at a time (one SUMO world each)")
    parser.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                        help="run each rollout as a task on this Ray cluster instead (optional extra: pip install "
                             "'vtt_ros[ray]')")
    parser.add_argument("--seed", type=int, default=0, help="seed of the log choice and the fine-tuning")
    parser.add_argument("--control", action="store_true",
                        help="also fine-tune the input checkpoint as long on the original data only")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, not {args.workers}")
    if args.ray_address and importlib.util.find_spec("ray") is None:
        parser.error("--ray-address needs Ray, an optional extra: pip install 'vtt_ros[ray]'")
    import torch

    from vtt_ros.dagger.finetune import FinetuneSettings
    from vtt_ros.dagger.relabel import RelabelConfig
    from vtt_ros.dagger.rollout import RolloutConfig
    from vtt_ros.dagger.rounds import RoundPlan, run
    from vtt_ros.fanout import FanoutError
    from vtt_ros.logs.reader import LogError
    from vtt_ros.train.checkpoint import CheckpointError

    torch.set_num_threads(max(1, args.threads))
    plan = RoundPlan(
        out=args.out, manifest_path=args.manifest, expert_cache=args.cache, logs=args.logs,
        rollout=RolloutConfig(max_s=args.max_seconds, sensor_range_m=args.sensor_range_m,
                              max_deviation_m=args.max_deviation_m),
        relabel=RelabelConfig(),
        finetune=FinetuneSettings(epochs=args.epochs, lr=args.lr, batch_size=args.batch_size,
                                  max_steps=args.max_steps, train_limit=args.train_limit, val_limit=args.val_limit,
                                  val_batches=args.val_batches, num_threads=args.threads, seed=args.seed),
        threads=args.threads, seed=args.seed, control=args.control, workers=args.workers,
        ray_address=args.ray_address)
    if not args.manifest.is_file():
        print(f"vtt-dagger: error: no manifest at {args.manifest}", file=sys.stderr)
        return 2
    try:
        state = run(plan, args.checkpoint, args.rounds)
    except (LogError, CheckpointError, FileNotFoundError, ValueError, FanoutError) as err:
        print(f"vtt-dagger: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # the running rollouts are stopped by then
        print("vtt-dagger: interrupted (the same command resumes: finished rollouts are kept)", file=sys.stderr)
        return 130
    for record in state["rounds"]:
        print(f"round {record['round']}: {record['logs']} rollouts, {record['dagger_samples']} relabelled samples, "
              f"{record['steps']} fine-tune steps -> {record['checkpoint']}")
        for fail in record.get("failed_rollouts", []):
            print(f"vtt-dagger: round {record['round']}: rollout of {fail['log']} FAILED ({fail['reason']}); "
                  "left out of the round", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
