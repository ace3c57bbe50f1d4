"""A checkpoint's input set: recorded, picked by name from what the planner receives, old checkpoints read as the
legacy inputs (the shipped one plans exactly as before), a missing input refused with the reason."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset, state_vector
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES, EgoPose
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.nodes.planner_node import PARAMETERS, make_backend
from vtt_ros.planning.inputs import received_state_names, select_states
from vtt_ros.planning.pipeline import PlanningPipeline
from vtt_ros.planning.vtt_backend import TorchBackend
from vtt_ros.scene import EgoState, Lane, LaneMap
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, CheckpointError, load_model, read_checkpoint, save_checkpoint

torch.set_num_threads(1)
FAST, LIMITS = bev_preset("fast"), bev_preset("fast_limits")
POSE = EgoPose(100.0, 50.0, math.pi / 2)
EGO = EgoState(0, POSE.x_m, POSE.y_m, POSE.yaw_rad, 8.0)
ROAD = LaneMap(lanes=[Lane(1, [[100.0, 0.0], [100.0, 300.0]], width_m=3.5, speed_limit_mps=13.89)])


def raster(cfg):
    return BevRasterizer(cfg).rasterize(BevScene(EGO, PreparedMap(ROAD)))


@pytest.fixture(scope="module")
def limits_checkpoint(tmp_path_factory):
    """A tiny VTT trained (initialised) on the speed-limit channel and every state."""
    cfg = ModelConfig.from_bev_config(LIMITS, "tiny", state_names=STATE_NAMES)
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("inputs") / "limits.pt"
    save_checkpoint(path, build_model(cfg), cfg, LIMITS, {})
    return path


def test_a_checkpoint_records_its_inputs_and_an_old_one_reads_the_legacy_set(limits_checkpoint):
    payload = read_checkpoint(limits_checkpoint)
    assert payload["inputs"] == {"states": list(STATE_NAMES), "channels": LIMITS.channel_names}
    _model, cfg, _bev, _meta = load_model(limits_checkpoint)
    assert cfg.state_names == STATE_NAMES and cfg.state_dim == 8 and cfg.state_scale[-1] == 10.0
    shipped = read_checkpoint(DEFAULT_CHECKPOINT)
    assert "inputs" not in shipped and "state_names" not in shipped["model_config"]  # written before inputs
    _model, old, bev, _meta = load_model(DEFAULT_CHECKPOINT)
    assert old.input_names == {"states": list(LEGACY_STATE_NAMES), "channels": FAST.channel_names}
    assert old.state_scale == (10.0, 0.5, 1.0, 1.0, 1.0, 1.0, 50.0) and bev == FAST


def test_recorded_inputs_that_contradict_the_config_are_refused(limits_checkpoint, tmp_path):
    payload = read_checkpoint(limits_checkpoint)
    payload["inputs"]["states"] = list(LEGACY_STATE_NAMES)
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="recorded inputs"):
        load_model(tmp_path / "bad.pt")


def test_the_shipped_checkpoint_plans_the_same_from_the_extended_inputs():
    """bev_node with the speed-limit channel and every state: the old checkpoint gets exactly its old inputs."""
    backend = TorchBackend(None, 1)
    backend.check_bev(LIMITS)  # more channels than the model reads: fine
    states = state_vector(EGO, ROAD, None, FAST)
    assert states.shape == (8,) and states[-1] == pytest.approx(13.89)
    before = PlanningPipeline(backend, FAST).plan(raster(FAST), states[:7], POSE, 1).trajectory_ego
    after_pipeline = PlanningPipeline(backend, LIMITS)
    assert after_pipeline.state_names == LEGACY_STATE_NAMES
    after = after_pipeline.plan(raster(LIMITS), states, POSE, 1).trajectory_ego
    np.testing.assert_array_equal(before, after)


def test_a_checkpoint_needing_a_missing_input_is_refused_with_the_reason(limits_checkpoint):
    values = {k: p.default for k, p in PARAMETERS.items()}  # the nodes' defaults: no speed-limit channel
    values.update(checkpoint=str(limits_checkpoint), num_threads=1)
    with pytest.raises(ValueError, match=r"needs BEV channel\(s\) \['speed_limits'\].*speed_limit_channel: true"):
        make_backend(values)
    with pytest.raises(ValueError, match="speed_limit_max_mps"):
        make_backend({**values, "speed_limit_channel": True, "speed_limit_max_mps": 30.0})
    backend = make_backend({**values, "speed_limit_channel": True})
    pipeline = PlanningPipeline(backend, LIMITS)
    assert pipeline.state_names == STATE_NAMES
    states = state_vector(EGO, ROAD, None, LIMITS)
    plan = pipeline.plan(raster(LIMITS), states, POSE, 1).trajectory_ego
    assert plan.shape == (12, 4) and np.isfinite(plan).all()
    with pytest.raises(ValueError, match=r"needs state\(s\) \['speed_limit_mps'\]"):
        pipeline.plan(raster(LIMITS), states[:7], POSE, 1)  # e.g. a bag recorded before the state existed


def test_states_are_picked_by_name():
    full = np.arange(8, dtype=np.float32)
    assert select_states(full, LEGACY_STATE_NAMES).tolist() == list(range(7))
    assert select_states(full, ("ego_speed_mps", "speed_limit_mps")).tolist() == [0.0, 7.0]
    same = full[:7]
    assert select_states(same, LEGACY_STATE_NAMES) is same  # exactly the model's: as given
    assert received_state_names(None) == LEGACY_STATE_NAMES
    assert received_state_names(("ego_speed_mps", "speed_limit_mps")) == STATE_NAMES
    with pytest.raises(ValueError, match="order"):
        ModelConfig(state_names=("speed_limit_mps", "ego_speed_mps"))


def test_replay_frame_figures_draw_a_speed_limit_checkpoint_with_its_own_inputs(limits_checkpoint, tmp_path):
    """vtt-replay's frame figures feed the checkpoint the BEV and states it reads (not the fixed fast preset)."""
    from types import SimpleNamespace

    from vtt_ros.harness.evaluation import _frame_figures

    evaluation = SimpleNamespace(args=SimpleNamespace(checkpoint=str(limits_checkpoint), threads=1), bev_cfg=FAST)
    bags = Path(__file__).resolve().parents[1] / "bags"
    figures = _frame_figures(evaluation, [bags / "car_following"], tmp_path / "figures")
    assert [p.name for p in figures] == ["frame_car_following.png"] and figures[0].stat().st_size > 10_000
