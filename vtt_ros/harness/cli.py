"""vtt-replay LOGS --mode open-loop|log-sim|world-sim --out DIR: judge planners on logs with the real stack.

For each log and planner a fresh vtt-stack process runs in simulated time; the harness publishes the log,
records every output into DIR/bags/<planner>/<log> (mcap) and fails loudly on a lost message. Metrics:

- open-loop: the paper's Table I columns (ADE/FDE, crash and off-road rate at 3 s / 6 s) of each plan against
  the expert's future, on the same preprocessing as training (vtt_ros.train.samples.build_samples);
- log-sim: the ego is driven by controller_node through the kinematic bicycle, other agents replay the log;
  world-sim: the same, with other agents from the log's SUMO world reacting to the ego (IDM); both report
  route completion, infractions and the driving score per scenario type.

Planners (planner_node's backend): hybrid (proposals scored with the network's cost maps), vtt (the
network's trajectory; a checkpoint, default the shipped one), rules (the hybrid scoring without the network),
constant_velocity (stack baseline), and expert (the log itself, closed loop only). Writes metrics.json,
summary.md / .csv, scenarios.csv and PNG figures.

This module holds only the command line (argparse, nothing heavy: --help stays fast); the work is in
vtt_ros.harness.evaluation.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter

MODES = ("open-loop", "log-sim", "world-sim")
PLANNERS = ("hybrid", "vtt", "rules", "constant_velocity", "expert")


WORLD_SIM_TIMEOUT_FACTOR = 1.5  # world-sim episodes may take this x the expert's time (CARLA / nuPlan timeout)
# An episode's harness passes through a wait every control cycle; nothing it does blocks for minutes (its own
# waits give up after answer_timeout_s), so this long without progress is a hang (seen: Fast DDS participant
# creation on stale shared memory, 12 min and counting). Generous for a slow start (SUMO load, checkpoint).
STALL_TIMEOUT_S = 180.0


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-replay (imports nothing beyond argparse)."""
    summary, _, details = __doc__.partition("\n\n")
    parser = argparse.ArgumentParser(prog="vtt-replay", formatter_class=HelpFormatter,
                                     description=summary + "\n\n" + details.split("\n\nThis module")[0])
    parser.add_argument("logs", help="a rosbag2 log, a folder of logs, or a folder with manifest.json")
    parser.add_argument("--mode", choices=MODES, default="log-sim",
                        help="open-loop: plans scored against the log's future; log-sim / world-sim: closed loop "
                             "(the stack drives the ego)")
    parser.add_argument("--out", required=True, help="output folder (bags, metrics, figures)")
    parser.add_argument("--checkpoint", default="", help="planner checkpoint (empty: the shipped one)")
    parser.add_argument("--params", action="append", type=Path,
                        help="params file(s) for vtt-stack instead of its defaults (repeatable)")
    parser.add_argument("--planners", nargs="+", choices=PLANNERS, default=list(PLANNERS),
                        help="planners to run (expert: the log itself; skipped in open-loop)")
    parser.add_argument("--split", default=None, help="with a manifest: only this split (e.g. test)")
    parser.add_argument("--limit", type=int, default=None, help="at most this many logs")
    parser.add_argument("--per-map", type=int, default=None, metavar="N",
                        help="with a manifest: at most N logs of each map (a sample that spans every map; "
                             "before --limit)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the planner")
    parser.add_argument("--max-seconds", type=float, default=None, help="replay at most this much of each log, s")
    parser.add_argument("--isolated", action="store_true", help="run the stack as one process per node "
                        "(vtt-stack --isolated): faster on few cores")
    parser.add_argument("--frames-in-flight", type=int, default=2,
                        help="open-loop: frames published ahead of their plan, 1..8 (1 = strict lock-step; the "
                             "plans are the same, more overlaps BEV drawing with inference)")
    parser.add_argument("--domain", type=int, default=None, metavar="ID",
                        help="ROS domain of the stacks and the harness, e.g. your ROS_DOMAIN_ID, to watch a replay "
                             "in RViz / Foxglove (default: a private domain reserved for this run, so that "
                             "concurrent replays never see each other)")
    parser.add_argument("--timeout-factor", type=float, default=WORLD_SIM_TIMEOUT_FACTOR,
                        help="world-sim: an episode ends when the expert's route is done or after this x the "
                             "expert's time (CARLA / nuPlan timeout; the SUMO world runs past the log's end)")
    parser.add_argument("--sensor-range-m", type=float, default=50.0,
                        help="world-sim: perception range, m (the sample bags were recorded with 50 m)")
    parser.add_argument("--workers", type=int, default=1,
                        help="episodes run at once, each in a process of its own with its own stack and private "
                             "ROS domain (a crashing episode is retried once, then reported as failed)")
    parser.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                        help="run each episode as a task on this Ray cluster (optional extra: pip install "
                             "'vtt_ros[ray]'); logs, checkpoint, params and --out on storage every node shares")
    parser.add_argument("--stall-timeout-s", type=float, default=STALL_TIMEOUT_S,
                        help="stop (and retry once) an episode that makes no progress this long, e.g. a DDS "
                             "start-up hang on stale shared memory; 0: never")
    parser.add_argument("--no-figures", action="store_true",
                        help="write no PNG figures (they need one offline model pass per log)")
    return parser


def __getattr__(name: str) -> object:
    """The names that lived here before the command line was split from the work (expert_route, Evaluation,
    find_logs, ...): forwarded to vtt_ros.harness.evaluation, imported on first use only."""
    if name.startswith("__"):
        raise AttributeError(name)
    from vtt_ros.harness import evaluation

    try:
        return getattr(evaluation, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not 1 <= args.frames_in_flight <= 8:
        parser.error(f"--frames-in-flight must be 1..8 (the stack's queues hold 8 frames), not {args.frames_in_flight}")
    if args.domain is not None and not 0 <= args.domain <= 232:
        parser.error(f"--domain must be a ROS domain id 0..232, not {args.domain}")
    if args.stall_timeout_s < 0:
        parser.error(f"--stall-timeout-s must be >= 0 (0: no stall watchdog), not {args.stall_timeout_s}")
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, not {args.workers}")
    if args.ray_address and importlib.util.find_spec("ray") is None:
        parser.error("--ray-address needs Ray, an optional extra: pip install 'vtt_ros[ray]'")
    if args.domain is not None and (args.workers > 1 or args.ray_address):
        parser.error("--domain puts every stack in one domain: use it with --workers 1 only (concurrent episodes "
                     "each take a private domain)")
    if not args.timeout_factor >= 1.0:
        parser.error(f"--timeout-factor must be >= 1 (the expert's own time), not {args.timeout_factor}")
    from vtt_ros.harness.evaluation import run_replay

    return run_replay(args)


if __name__ == "__main__":
    sys.exit(main())
