"""DAgger rollouts (vtt_ros.dagger.rollout): the in-process closed loop draws what bev_node would draw, and its
log, written in the expert-log format, reads back and replays to the same BEV frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vtt_ros.bev import bev_preset
from vtt_ros.dagger.relabel import RelabelConfig
from vtt_ros.dagger.rollout import RolloutConfig, rollout_world_sim
from vtt_ros.dagger.samples import is_dagger_log, relabel_log, relabelled_samples, save_labels, write_rollout_log
from vtt_ros.logs.reader import read_log
from vtt_ros.planning.backends import BackendOutput, ConstantVelocityBackend
from vtt_ros.train.samples import replay_rasters

LOG_DIR = Path(__file__).resolve().parents[1] / "bags" / "lane_change"
SAMPLE_SENSOR_RANGE_M = 50.0  # the sample bags were recorded with a 50 m sensor


class RecordingBackend(ConstantVelocityBackend):
    """Constant velocity, keeping every input frame it was asked to plan for."""

    name = "recording"

    def __init__(self) -> None:
        super().__init__()
        self.frames: list[tuple[np.ndarray, np.ndarray]] = []

    def infer(self, bev: np.ndarray, states: np.ndarray) -> BackendOutput:
        self.frames.append((bev.copy(), np.asarray(states).copy()))
        return super().infer(bev, states)


@pytest.fixture(scope="module")
def rolled(tmp_path_factory):
    source = read_log(LOG_DIR)
    cfg = bev_preset("fast")
    backend = RecordingBackend()
    rollout = rollout_world_sim(source, backend, cfg, RolloutConfig(max_s=3.0, sensor_range_m=SAMPLE_SENSOR_RANGE_M))
    log_dir = write_rollout_log(tmp_path_factory.mktemp("dagger") / "lane_change", rollout, source, 1, "recording")
    return source, cfg, backend, rollout, log_dir


def test_the_rollout_starts_at_the_log_and_is_driven_by_the_planner(rolled):
    source, _cfg, backend, rollout, _dir = rolled
    ego = rollout.frames.ego
    assert len(ego) == 31 and rollout.end_reason == "max_duration"  # 3 s at 10 Hz, both ends included
    assert [e.stamp_ns for e in ego] == [e.stamp_ns for e in source.ego[:31]]  # the log's time base
    assert math.hypot(ego[0].x_m - source.ego[0].x_m, ego[0].y_m - source.ego[0].y_m) < 0.05
    assert len(backend.frames) == 31  # one plan per stamp, as the harness's lock-step loop
    # constant velocity + MPC: the ego keeps about its speed and heading instead of the expert's lane change
    assert abs(ego[-1].speed_mps - ego[0].speed_mps) < 1.0
    travelled = math.hypot(ego[-1].x_m - ego[0].x_m, ego[-1].y_m - ego[0].y_m)
    assert travelled == pytest.approx(ego[0].speed_mps * 3.0, rel=0.15)
    assert len(rollout.frames.objects) == len(rollout.frames.lights) == 31


def test_the_rollout_log_reads_back_and_replays_to_the_frames_the_planner_saw(rolled):
    _source, cfg, backend, rollout, log_dir = rolled
    log = read_log(log_dir)
    assert log.metadata["source"] == "dagger" and log.metadata["round"] == "1"
    assert log.world["dagger"]["round"] == 1 and (log_dir / "state.xml.gz").is_file()
    assert [e.stamp_ns for e in log.ego] == [e.stamp_ns for e in rollout.frames.ego]
    replayed = list(replay_rasters(log.lane_map, log.route, log.ego, log.objects, log.lights, cfg))
    assert len(replayed) == len(backend.frames)
    for (_ego, raster, states, _scene), (seen_bev, seen_states) in zip(replayed, backend.frames, strict=True):
        assert np.array_equal(raster, seen_bev)  # the same rasterizer and inputs as in the loop (and bev_node)
        assert np.allclose(states, seen_states, atol=1e-4)


def test_relabelled_samples_of_the_rollout_carry_the_labels(rolled):
    source, cfg, _backend, _rollout, log_dir = rolled
    labels = relabel_log(read_log(log_dir), source, cfg)
    save_labels(log_dir, labels)
    assert is_dagger_log(log_dir)
    assert len(labels["stamp_ns"]) == 3  # 2.0, 2.5, 3.0 s (after the 2 s warm-up)
    samples = relabelled_samples(log_dir, cfg, RelabelConfig())
    valid = labels["valid"]
    assert valid.any()
    assert len(samples["stamp_ns"]) == int(valid.sum())
    assert np.allclose(samples["future"], labels["target"][valid])
    assert samples["perturbed"].all() and samples["bev"].shape[1:] == (cfg.num_channels, cfg.height_px, cfg.width_px)


def test_relabelled_samples_store_the_states_the_policy_reads(rolled):
    from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES

    source, cfg, _backend, _rollout, log_dir = rolled
    save_labels(log_dir, relabel_log(read_log(log_dir), source, cfg))
    legacy = relabelled_samples(log_dir, cfg, RelabelConfig())
    with_limit = relabelled_samples(log_dir, cfg, RelabelConfig(), STATE_NAMES)
    assert legacy["states"].shape[1] == len(LEGACY_STATE_NAMES) and with_limit["states"].shape[1] == len(STATE_NAMES)
    np.testing.assert_array_equal(with_limit["states"][:, :len(LEGACY_STATE_NAMES)], legacy["states"])
    limit = with_limit["states"][:, STATE_NAMES.index("speed_limit_mps")]
    assert np.all(limit > 0)  # the sample log's lanes have limits: the policy's input is filled, not zero
