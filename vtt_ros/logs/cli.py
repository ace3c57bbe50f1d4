"""vtt-data: record SUMO expert driving into rosbag2 logs.

    vtt-data generate --out DIR --maps N --minutes M --seed S --workers W [--net FILE | --sumocfg FILE]
    vtt-data generate ... --ray-address auto|HOST:PORT      (one Ray task per map on an existing cluster)
    vtt-data samples --out bags/

--minutes is the simulated log time recorded per map. Every map is recorded in a process of its own; one that
crashes is retried once, then listed as failed (stderr, manifest.json's failed_maps; exit code 1) while the
other maps are kept. The same command again skips the maps that finished (resume). Bad input (also a map that
fails on it, e.g. an --ego-route that cannot be driven) gives a one-line error and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter
from vtt_ros.fanout import FanoutError
from vtt_ros.sim.sumo_env import SimError


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``vtt-data``."""
    parser = argparse.ArgumentParser(prog="vtt-data", description=__doc__, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="generate a dataset of expert logs", formatter_class=HelpFormatter,
                         description="Generate SUMO worlds (or use --net / --sumocfg), drive a feasible expert "
                                     "ego and record\n10 Hz rosbag2 logs with world.json, state.xml.gz and a "
                                     "manifest.json (split by map).")
    gen.add_argument("--out", type=Path, required=True, help="output directory (manifest.json, maps/, logs/)")
    gen.add_argument("--maps", type=int, default=4, help="number of worlds (maps)")
    gen.add_argument("--minutes", type=float, default=5.0, help="simulated minutes of logs per map")
    gen.add_argument("--seed", type=int, default=0, help="seed of maps, traffic and routes (same seed = same logs)")
    gen.add_argument("--workers", type=int, default=1, help="map processes at a time (one SUMO world each)")
    gen.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                     help="record each map as a task on this Ray cluster instead (optional extra: pip install "
                          "'vtt_ros[ray]'); --out (and --net / --sumocfg) on storage every node shares")
    source = gen.add_mutually_exclusive_group()
    source.add_argument("--net", type=Path, help="record on this .net.xml instead of generated maps")
    source.add_argument("--sumocfg", type=Path, help="record in this SUMO scenario (its own net and demand)")
    gen.add_argument("--log-seconds", type=float, default=60.0, help="maximum duration of one log, s")
    gen.add_argument("--ego-route", help="drive the ego only on this route (comma-separated SUMO edge ids), "
                                         "repeatedly until --minutes are recorded; default: balanced random routes")
    gen.add_argument("--sensor-range-m", type=float, default=60.0, help="perception range around the ego, m")
    gen.add_argument("--position-noise-m", type=float, default=0.0,
                     help="standard deviation of the noise on recorded object positions, m")
    gen.add_argument("--dropout", type=float, default=0.0, help="probability that an object is missed per frame")
    gen.add_argument("--pedestrians", action="store_true",
                     help="every generated map gets sidewalks + crosswalks and walking persons (with --demand "
                          "variety about a third of them do anyway)")
    gen.add_argument("--demand", default="mixed",
                     help="background demand: sparse | medium | dense | mixed (each map draws 40-400) or a number, "
                          "departures per hour and km of lane; with it every map gets its own varied vehicle "
                          "types (cars IDM / Krauss, trucks, buses, bicycles) and every log its own expert style")
    gen.add_argument("--uniform-traffic", action="store_true",
                     help="the older uniform demand: one departure every 2 s, three fixed types, one expert style")
    gen.add_argument("--held-out", action="store_true",
                     help="every map in the test split: a set of unseen maps for evaluating models trained on "
                          "another set (e.g. python -m vtt_ros.train_equal_budget --eval-data)")
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")
    samples = sub.add_parser("samples", help="re-create the small sample logs (bags/)", formatter_class=HelpFormatter,
                             description="Re-create the three sample logs of bags/ (byte-identical).")
    samples.add_argument("--out", type=Path, default=Path("bags"), help="output folder")
    return parser


def _check_generate(args: argparse.Namespace) -> None:
    if args.maps < 1:
        raise SimError("--maps must be at least 1")
    if args.minutes <= 0 or args.log_seconds <= 0:
        raise SimError("--minutes and --log-seconds must be positive")
    if args.workers < 1:
        raise SimError("--workers must be at least 1")
    if args.ray_address and importlib.util.find_spec("ray") is None:
        raise SimError("--ray-address needs Ray, an optional extra: pip install 'vtt_ros[ray]'")
    if not 0.0 <= args.dropout < 1.0:
        raise SimError("--dropout must be in [0, 1)")
    if args.demand not in ("sparse", "medium", "dense", "mixed"):
        try:
            if float(args.demand) <= 0:
                raise ValueError
        except ValueError:
            raise SimError(f"--demand must be sparse, medium, dense, mixed or a positive number, got "
                           f"'{args.demand}'") from None
    for flag, path in (("--net", args.net), ("--sumocfg", args.sumocfg)):
        if path is not None and not path.is_file():
            raise SimError(f"{flag}: file not found: {path}")


def report_map_conversion(net_path: Path, shown: int = 5) -> list[str]:
    """Convert a user's net once up front and return the lines ``generate`` prints: warning counts, the
    first ``shown`` warnings and how many road lanes closed to cars (bus lanes ...) became drivable area."""
    from vtt_ros.sim.net import lane_map_from_net, read_net

    _, index = lane_map_from_net(read_net(net_path), log_warnings=False)
    lines = []
    if index.restricted_lanes:
        lines.append(f"map {net_path.name}: {len(index.restricted_lanes)} road lanes closed to cars (bus, bicycle, "
                     "...) are drivable area, not routed on")
    if index.warnings:
        lines.append(f"map {net_path.name}: {len(index.warnings)} conversion warnings ({index.warning_summary()})")
        lines += [f"  {text}" for text in index.warnings[:shown]]
        if len(index.warnings) > shown:
            lines.append(f"  ... and {len(index.warnings) - shown} more")
    return lines


def cmd_generate(args: argparse.Namespace) -> int:
    """Run ``generate``; prints the output summary."""
    from vtt_ros.logs.generate import plan_jobs, run_jobs, write_manifest
    from vtt_ros.logs.provenance import describe_generator, generator_version
    from vtt_ros.sim.episode import SensorModel
    from vtt_ros.sim.routes import EgoPlan
    from vtt_ros.sim.scenario import RecordingOptions

    _check_generate(args)
    if args.net or args.sumocfg:
        from vtt_ros.sim.world import spec_from_sumocfg

        net_path = args.net or Path(spec_from_sumocfg(args.sumocfg).net_file)
        for line in report_map_conversion(net_path):
            print(line, file=sys.stderr)
    maps = 1 if (args.net or args.sumocfg) else args.maps
    options = RecordingOptions(max_log_s=args.log_seconds, pedestrian_period_s=4.0 if args.pedestrians else None,
                               sensor=SensorModel(
        range_m=args.sensor_range_m, position_noise_m=args.position_noise_m, dropout_prob=args.dropout))
    args.out.mkdir(parents=True, exist_ok=True)
    demand = None if (args.uniform_traffic or args.sumocfg) else args.demand
    jobs = plan_jobs(args.out, maps, args.minutes, args.seed, options, args.net, args.sumocfg, demand,
                     held_out=args.held_out)
    for job in jobs:
        if job.net_spec is not None and args.pedestrians:
            job.net_spec.sidewalks_and_crossings = True
        if args.ego_route:
            edges = [e.strip() for e in args.ego_route.split(",") if e.strip()]
            repeats = int(math.ceil(args.minutes * 60.0 / min(args.log_seconds, 10.0)))
            job.fixed_plans = [EgoPlan(edges, "best", "given") for _ in range(repeats)]
    start = time.perf_counter()
    entries, failed = run_jobs(jobs, args.workers, args.ray_address, progress=not args.no_progress)
    manifest = write_manifest(args.out, jobs, entries, args.seed, failed)
    total_s = sum(e["duration_s"] for e in entries)
    wall_s = time.perf_counter() - start
    print(f"wrote {len(entries)} logs ({total_s / 60:.1f} simulated min) in {wall_s:.1f} s "
          f"({total_s / max(wall_s, 1e-9):.1f}x real time); manifest: {manifest}")
    print(f"generator: {describe_generator(generator_version())}")
    if failed:
        print(f"vtt-data: {len(failed)} map(s) failed (listed in the manifest's failed_maps; the same command "
              "records them again, the others are kept):", file=sys.stderr)
        for fail in failed:
            log = f" (log: {args.out / fail['job_log']})" if fail["job_log"] else ""
            print(f"  {fail['map_id']}: {fail['reason']}{log}", file=sys.stderr)
        bad_input = [fail for fail in failed if fail["input_error"]]
        if bad_input:  # as before the fan-out: a bad input is an error (exit code 2), not a crash
            raise SimError(f"{bad_input[0]['map_id']}: {bad_input[0]['reason']}")
        return 1
    return 0


def cmd_samples(args: argparse.Namespace) -> int:
    """Run ``samples``."""
    from vtt_ros.logs.samples import make_samples

    entries = make_samples(args.out)
    for entry in entries:
        print(f"{entry['log']}: {entry['duration_s']:.1f} s, {','.join(entry['scenario_types'])}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vtt-data`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        code = cmd_generate(args) if args.command == "generate" else cmd_samples(args)
    except (SimError, FanoutError) as err:
        print(f"vtt-data: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vtt-data: interrupted (the same command resumes: finished maps are kept)", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
