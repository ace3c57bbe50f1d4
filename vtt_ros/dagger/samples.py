"""Relabelled logs: a rollout written in the expert-log bag format plus its labels, and its training samples.

A DAgger log directory is an expert log directory (rosbag2 mcap with the same six topics, ``world.json``,
``state.xml.gz``, written by :func:`vtt_ros.logs.writer.write_log`; read by :func:`vtt_ros.logs.reader.read_log`,
replayable by ``vtt-replay``) whose odometry is the *policy's* drive, plus ``labels.npz``:

=================  ===================  ==============================================================
``stamp_ns``       int64 [N]            visited stamps that were relabelled (every 0.5 s after warm-up)
``target``         float32 [N, T, 4]    the expert's recovery in the visited ego frame (NaN: no label)
``valid``          bool [N]             a usable label (feasible, no collision with the rollout's agents)
``offset_m``       float32 [N]          distance to the expert's path
``reason``         str [N]              why a label is missing ("" when valid)
=================  ===================  ==============================================================

Its metadata (``metadata.yaml`` custom data and the manifest entry) say ``source: dagger``, the round and the
expert log it came from. Samples are drawn exactly like expert samples (:func:`vtt_ros.train.samples.
replay_rasters`, the bev_node preprocessing, on the bag read back), only the target is the label instead of
the log's own future.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from vtt_ros.bev import BevConfig, BevRasterizer
from vtt_ros.bev.states import LEGACY_STATE_NAMES
from vtt_ros.dagger.relabel import ExpertPath, RelabelConfig, relabel_state
from vtt_ros.dagger.rollout import Rollout
from vtt_ros.logs.reader import LogData, read_log
from vtt_ros.logs.writer import WORLD_FILE, write_log
from vtt_ros.metrics.open_loop import collision_steps
from vtt_ros.train.dataset import unpack_occupancy
from vtt_ros.train.samples import SAMPLE_KEYS, _empty, future_occupancy, replay_rasters
from vtt_ros.units import NS_PER_S

LABELS_FILE = "labels.npz"
STATE_FILE = "state.xml.gz"


def write_rollout_log(out_dir: Path, rollout: Rollout, source: LogData, round_number: int,
                      policy: str) -> Path:
    """Write ``rollout`` as a log at ``out_dir`` (replaced if it exists), restartable like its source: the
    source's ``world.json`` (map directory re-pointed) and saved SUMO state are copied."""
    out_dir = Path(out_dir)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    custom = dict(source.metadata)
    custom.update({"source": "dagger", "round": str(round_number), "source_log": str(source.path),
                   "policy": policy, "end_reason": rollout.end_reason,
                   "generator": f"vtt-dagger round {round_number} (world-sim rollout, OSQP recovery labels)"})
    world = dict(source.world)
    if world:
        world["map_dir"] = os.path.relpath((source.path / world["map_dir"]).resolve(), out_dir.resolve())
        world["dagger"] = {"round": round_number, "source_log": str(source.path), "policy": policy,
                           "end_reason": rollout.end_reason}
    write_log(out_dir, rollout.frames, custom, world or None)
    if (source.path / STATE_FILE).is_file():
        shutil.copy2(source.path / STATE_FILE, out_dir / STATE_FILE)
    return out_dir


def relabel_log(log: LogData, expert: LogData, bev_cfg: BevConfig, cfg: RelabelConfig | None = None) -> dict:
    """Labels (see the module docstring) for the visited states of ``log``, with the expert log ``expert``."""
    cfg = cfg or RelabelConfig()
    spec = cfg.spec
    path = ExpertPath(expert.ego)
    start = log.ego[0].stamp_ns + int(spec.warmup_s * NS_PER_S)
    step = int(spec.sample_every_s * NS_PER_S)
    rows: dict[str, list] = {"stamp_ns": [], "target": [], "valid": [], "offset_m": [], "reason": []}
    rasterizer = BevRasterizer(bev_cfg)
    check_steps = int(round(cfg.collision_check_s / spec.dt_s))
    station = None
    for ego in log.ego:
        station, _dist, _err = path.locate(ego, station, cfg)
        if ego.stamp_ns < start or (ego.stamp_ns - start) % step >= NS_PER_S // 20:
            continue
        label = relabel_state(ego, path, cfg, station)
        target, reason = label.target, label.reason
        if target is not None and check_steps > 0:
            occ = unpack_occupancy(future_occupancy(log.objects, ego, spec, rasterizer), bev_cfg.width_px)
            hits = collision_steps(target[None].astype(np.float64), occ[None], bev_cfg)[0, :check_steps]
            if hits.any():
                reason = f"the label hits an agent of the rollout at {(np.argmax(hits) + 1) * spec.dt_s:.1f} s"
                target = None
        rows["stamp_ns"].append(ego.stamp_ns)
        rows["target"].append(target if target is not None else np.full((spec.horizon_steps, 4), np.nan))
        rows["valid"].append(target is not None)
        rows["offset_m"].append(label.offset_m)
        rows["reason"].append(reason)
    return {"stamp_ns": np.asarray(rows["stamp_ns"], np.int64),
            "target": np.asarray(rows["target"], np.float32).reshape(-1, spec.horizon_steps, 4),
            "valid": np.asarray(rows["valid"], bool), "offset_m": np.asarray(rows["offset_m"], np.float32),
            "reason": np.asarray(rows["reason"], dtype=str)}


def save_labels(log_dir: Path, labels: dict) -> Path:
    path = Path(log_dir) / LABELS_FILE
    np.savez_compressed(path, **labels)
    return path


def load_labels(log_dir: Path) -> dict:
    with np.load(Path(log_dir) / LABELS_FILE) as data:
        return {key: data[key] for key in data.files}


def is_dagger_log(log_dir: Path) -> bool:
    """A relabelled log: its world.json carries the ``dagger`` block and the labels file exists."""
    world = Path(log_dir) / WORLD_FILE
    return (Path(log_dir) / LABELS_FILE).is_file() and world.is_file() and "dagger" in json.loads(world.read_text())


def relabelled_samples(log_dir: Path, bev_cfg: BevConfig, cfg: RelabelConfig | None = None,
                       state_names: tuple[str, ...] = LEGACY_STATE_NAMES) -> dict[str, np.ndarray]:
    """Training samples of a relabelled log (the cache's arrays, :data:`vtt_ros.train.samples.SAMPLE_KEYS`):
    the BEV drawn from the bag as bev_node draws it, the label as ``future``; ``perturbed`` is True (the target
    is a recovery, like an augmented sample's, and open-loop evaluation skips such samples). ``states``: the
    values of ``state_names`` (the policy's own inputs, so that its fine-tuning set has them)."""
    cfg = cfg or RelabelConfig()
    log = read_log(log_dir)
    labels = load_labels(log_dir)
    wanted = {int(s): i for s, i in zip(labels["stamp_ns"], range(len(labels["stamp_ns"])), strict=True)
              if labels["valid"][i]}
    rasterizer = BevRasterizer(bev_cfg)
    rows: dict[str, list] = {key: [] for key in SAMPLE_KEYS}
    for now, raster, states, _scene in replay_rasters(log.lane_map, log.route, log.ego, log.objects, log.lights,
                                                      bev_cfg, set(wanted), state_names):
        i = wanted[now.stamp_ns]
        values = (raster, states, labels["target"][i], future_occupancy(log.objects, now, cfg.spec, rasterizer),
                  now.stamp_ns, (now.x_m, now.y_m, now.yaw_rad), True)
        for key, value in zip(SAMPLE_KEYS, values, strict=True):
            rows[key].append(value)
    if not rows["bev"]:
        return _empty(bev_cfg, cfg.spec, len(state_names))
    return {key: np.asarray(value) for key, value in rows.items()}
