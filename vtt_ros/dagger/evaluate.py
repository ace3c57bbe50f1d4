"""Held-out evaluation of DAgger rounds with the ROS harness, and the before / after table.

``python -m vtt_ros.dagger.evaluate run --name NAME --checkpoint C --out DIR [--max-seconds 30]``: the closed-loop
world-sim harness (``vtt-replay LOG --mode world-sim``, the real nodes in lock-step, run as a subprocess so this
module stays ROS-free) on every test-map log of the expert manifest, **one log per call** into
``DIR/NAME/<log>/``: a log that already has its ``metrics.json`` is not run again, and a run that fails (a lost
answer, a stack that died, a bag with plans of a foreign stack: :func:`one_plan_per_frame`) is retried once, so
a long evaluation survives interruptions and is resumable. The
world-sim is deterministic per log (the log's saved SUMO state), so every model meets the same traffic at the
start ("same harness, same seeds"); what differs is only how the traffic reacts to each model's drive.

``python -m vtt_ros.dagger.evaluate table --names A B ... --out DIR``: closed-loop DS per scenario type, collision
rate and off-road rate per model over the logs that *every* model finished (printed as Markdown, and
``DIR/table.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vtt_ros import topics
from vtt_ros.metrics.closed_loop import SCENARIO_TYPES
from vtt_ros.metrics.report import markdown_table


def held_out_logs(manifest_path: Path, split: str = "test") -> list[Path]:
    """The manifest's logs of ``split`` (held-out maps), in manifest order."""
    manifest = json.loads(Path(manifest_path).read_text())
    return [Path(manifest_path).parent / e["log"] for e in manifest["logs"]
            if e["split"] == split and e.get("source", "expert") == "expert"]


def run_log(log: Path, checkpoint: Path, out: Path, max_seconds: float | None, sensor_range_m: float,
            pythonpath: str | None) -> bool:
    """One ``vtt-replay --mode world-sim`` call on one log; True when its metrics.json was written."""
    args = [sys.executable, "-m", "vtt_ros.harness.cli", str(log), "--mode", "world-sim", "--planners", "vtt",
            "--checkpoint", str(Path(checkpoint).resolve()), "--out", str(Path(out).resolve()), "--threads", "1",
            "--sensor-range-m", str(sensor_range_m), "--no-figures"]
    if max_seconds is not None:
        args += ["--max-seconds", str(max_seconds)]
    out = Path(out).resolve()  # the harness runs in ``pythonpath``'s directory
    if (out / "bags").exists():
        shutil.rmtree(out / "bags")  # a failed attempt's bag: the recorder never overwrites
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "replay.log", "a") as log_file:
        result = subprocess.run(args, env=env, cwd=pythonpath or None, stdout=log_file, stderr=subprocess.STDOUT,
                                check=False)
    return result.returncode == 0 and (out / "metrics.json").is_file() and one_plan_per_frame(out)


def one_plan_per_frame(out: Path) -> bool:
    """Every recorded bag of a run holds exactly one plan and one BEV frame per odometry message: more means a
    foreign stack published into the same ROS domain (two concurrent replays drew the same random domain)."""
    import yaml

    bags = sorted(Path(out).glob("bags/*/*/metadata.yaml"))
    for path in bags:
        info = yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
        frames = counts.get(topics.ODOMETRY.name, 0)
        if counts.get(topics.TRAJECTORY.name) != frames or counts.get(topics.BEV_STATES.name) != frames:
            return False
    return bool(bags)


def evaluate(name: str, checkpoint: Path, out: Path, manifest: Path, max_seconds: float | None,
             sensor_range_m: float, pythonpath: str | None, limit: int | None = None,
             shuffle_seed: int | None = None) -> list[str]:
    """Run every held-out log not yet done (retry once); the names of the logs that failed twice.

    ``shuffle_seed`` runs the logs in a seeded random order, so that an evaluation stopped early (the table
    uses the logs every model finished) covers a random subset of maps and scenarios, not the first maps."""
    from tqdm import tqdm

    logs = held_out_logs(manifest)
    if shuffle_seed is not None:
        logs = [logs[i] for i in np.random.default_rng(shuffle_seed).permutation(len(logs))]
    failed = []
    for log in tqdm(logs[:limit], desc=f"eval {name}", unit="log"):
        target = out / name / log.name
        if (target / "metrics.json").is_file():
            continue
        if not any(run_log(log, checkpoint, target, max_seconds, sensor_range_m, pythonpath) for _ in range(2)):
            failed.append(log.name)
    return failed


def episodes(out: Path, name: str) -> dict[str, dict[str, Any]]:
    """log name -> the scored episode (``metrics.json`` ``vtt.episodes[0]``) of one evaluated model."""
    found = {}
    for path in sorted((out / name).glob("*/metrics.json")):
        for episode in json.loads(path.read_text())["vtt"]["episodes"]:
            found[episode["name"]] = episode
    return found


def summarize(rows: list[dict[str, Any]]) -> dict[str, float]:
    """DS %, collision rate (% of routes with a collision), off-road rate (% of routes ended off the road)."""
    if not rows:
        return {"routes": 0}
    return {"routes": len(rows),
            "ds_pct": 100.0 * float(np.mean([r["driving_score"] for r in rows])),
            "rc_pct": 100.0 * float(np.mean([r["route_completion"] for r in rows])),
            "collision_rate_pct": 100.0 * float(np.mean([sum(r["collisions"].values()) > 0 for r in rows])),
            "offroad_rate_pct": 100.0 * float(np.mean([r["status"] == "off_road" for r in rows])),
            "offroad_time_pct": 100.0 * sum(r["offroad_time_s"] for r in rows) / max(1e-9, sum(r["end_time_s"]
                                                                                          for r in rows))}


def comparison(out: Path, names: list[str]) -> dict[str, Any]:
    """Per model: overall and per-scenario summaries over the logs every model finished."""
    per_model = {name: episodes(out, name) for name in names}
    common = sorted(set.intersection(*(set(e) for e in per_model.values()))) if per_model else []
    table: dict[str, Any] = {"logs": common, "models": {}}
    earlier: dict[str, np.ndarray] = {}
    for name, found in per_model.items():
        rows = [found[log] for log in common]
        table["models"][name] = {"overall": summarize(rows), "per_scenario": {
            s: summarize([r for r in rows if s in r["scenario_types"]]) for s in SCENARIO_TYPES}}
        ds = np.array([r["driving_score"] for r in rows])
        table["models"][name]["paired"] = {other: paired_difference(ds, ref) for other, ref in earlier.items()}
        earlier[name] = ds
    return table


def paired_difference(ds: np.ndarray, reference: np.ndarray, resamples: int = 10000, seed: int = 0
                      ) -> dict[str, float]:
    """Mean per-route DS difference (percentage points) to a reference model, its 95 % paired-bootstrap interval
    over routes, and how many routes got better / worse (by more than 1 point)."""
    diff = 100.0 * (np.asarray(ds, float) - np.asarray(reference, float))
    if len(diff) == 0:
        return {}
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, len(diff), size=(resamples, len(diff)))].mean(axis=1)
    return {"ds_diff_pp": float(diff.mean()), "ci95_low_pp": float(np.percentile(means, 2.5)),
            "ci95_high_pp": float(np.percentile(means, 97.5)), "better_routes": int((diff > 1.0).sum()),
            "worse_routes": int((diff < -1.0).sum())}


def markdown(table: dict[str, Any]) -> str:
    """DS per scenario type, overall DS / RC, collision and off-road rates, one row per model."""
    scenarios = [s for s in SCENARIO_TYPES if any(m["per_scenario"][s].get("routes", 0)
                                                  for m in table["models"].values())]
    first = next(iter(table["models"].values()), None)
    header = ["model", "routes"] + [f"DS {s} ({first['per_scenario'][s]['routes']})" for s in scenarios] + \
        ["DS all %", "RC %", "collision rate %", "off-road rate %", "off-road time %"]
    rows = []
    for name, m in table["models"].items():
        o = m["overall"]
        rows.append([name, o.get("routes", 0)] + [m["per_scenario"][s].get("ds_pct") for s in scenarios]
                    + [o.get("ds_pct"), o.get("rc_pct"), o.get("collision_rate_pct"), o.get("offroad_rate_pct"),
                       o.get("offroad_time_pct")])
    formats = {"routes": "{:d}", **{h: "{:.1f}" for h in header[2:]}}
    text = markdown_table(header, rows, formats)
    for name, model in table["models"].items():
        for other, d in model.get("paired", {}).items():
            if d:
                text += (f"\n{name} vs {other}: DS {d['ds_diff_pp']:+.1f} points per route (95 % paired bootstrap "
                         f"[{d['ci95_low_pp']:+.1f}, {d['ci95_high_pp']:+.1f}]), {d['better_routes']} routes "
                         f"better, {d['worse_routes']} worse (by more than 1 point).\n")
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="evaluate one checkpoint on the held-out maps (resumable)")
    run.add_argument("--name", required=True)
    run.add_argument("--checkpoint", required=True, type=Path)
    run.add_argument("--out", required=True, type=Path)
    run.add_argument("--manifest", type=Path, default=Path("data/expert/manifest.json"))
    run.add_argument("--max-seconds", type=float, default=30.0)
    run.add_argument("--sensor-range-m", type=float, default=60.0, help="the expert logs were recorded with 60 m")
    run.add_argument("--limit", type=int, default=None)
    run.add_argument("--shuffle-seed", type=int, default=None, help="run the logs in this seeded random order")
    run.add_argument("--pythonpath", default=None,
                     help="run the harness from this source tree (e.g. a frozen snapshot) instead of this one")
    tab = sub.add_parser("table", help="the comparison table of evaluated models")
    tab.add_argument("--names", nargs="+", required=True)
    tab.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    if args.command == "run":
        failed = evaluate(args.name, args.checkpoint, args.out, args.manifest.resolve(), args.max_seconds,
                          args.sensor_range_m, args.pythonpath, args.limit, args.shuffle_seed)
        print(f"{args.name}: done; failed twice: {failed or 'none'}")
        return 1 if failed else 0
    table = comparison(args.out, args.names)
    (args.out / "table.json").write_text(json.dumps(table, indent=2))
    print(markdown(table))
    print(f"\n{len(table['logs'])} held-out logs finished by every model")
    return 0


if __name__ == "__main__":
    sys.exit(main())
