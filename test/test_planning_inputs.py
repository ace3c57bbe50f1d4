"""A checkpoint's input set: recorded, picked by name from what the planner receives, old checkpoints read as the
legacy inputs (and plan exactly as before on the nodes' default 13-channel BEV), a missing input refused with the
reason. The shipped checkpoint reads the speed-limit channel and every state."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from legacy_checkpoint import save_legacy_checkpoint

from vtt_ros.bev import BevRasterizer, BevScene, PreparedMap, bev_preset, state_vector
from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES, EgoPose
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model
from vtt_ros.nodes.params import bev_config_from_values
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


@pytest.fixture(scope="module")
def legacy_checkpoint(tmp_path_factory):
    """A tiny VTT as checkpoints were written before inputs were named: 12 channels ('fast'), 7 states."""
    return save_legacy_checkpoint(tmp_path_factory.mktemp("inputs") / "legacy.pt")


def node_defaults(**changes):
    """planner_node's parameters at their defaults (the shipped checkpoint's raster), with ``changes``."""
    return {**{k: p.default for k, p in PARAMETERS.items()}, "num_threads": 1, **changes}


def test_a_checkpoint_records_its_inputs_and_an_old_one_reads_the_legacy_set(limits_checkpoint, legacy_checkpoint):
    payload = read_checkpoint(limits_checkpoint)
    assert payload["inputs"] == {"states": list(STATE_NAMES), "channels": LIMITS.channel_names}
    _model, cfg, _bev, _meta = load_model(limits_checkpoint)
    assert cfg.state_names == STATE_NAMES and cfg.state_dim == 8 and cfg.state_scale[-1] == 10.0
    legacy = read_checkpoint(legacy_checkpoint)
    assert "inputs" not in legacy and "state_names" not in legacy["model_config"]  # written before inputs
    _model, old, bev, _meta = load_model(legacy_checkpoint)
    assert old.input_names == {"states": list(LEGACY_STATE_NAMES), "channels": FAST.channel_names}
    assert old.state_scale == (10.0, 0.5, 1.0, 1.0, 1.0, 1.0, 50.0) and bev == FAST


def test_the_shipped_checkpoint_reads_the_speed_limit_channel_and_every_state():
    shipped = read_checkpoint(DEFAULT_CHECKPOINT)
    assert shipped["inputs"] == {"states": list(STATE_NAMES), "channels": LIMITS.channel_names}
    _model, cfg, bev, _meta = load_model(DEFAULT_CHECKPOINT)
    assert cfg.state_names == STATE_NAMES and bev == LIMITS
    backend = make_backend(node_defaults())  # the nodes' defaults draw what it reads
    assert backend.checkpoint == DEFAULT_CHECKPOINT and PlanningPipeline(backend, LIMITS).state_names == STATE_NAMES
    with pytest.raises(ValueError, match=r"needs BEV channel\(s\) \['speed_limits'\].*speed_limit_channel: true"):
        make_backend(node_defaults(speed_limit_channel=False))  # e.g. params/bev_no_speed_limits.yaml


def test_recorded_inputs_that_contradict_the_config_are_refused(limits_checkpoint, tmp_path):
    payload = read_checkpoint(limits_checkpoint)
    payload["inputs"]["states"] = list(LEGACY_STATE_NAMES)
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="recorded inputs"):
        load_model(tmp_path / "bad.pt")


def test_a_legacy_checkpoint_plans_the_same_from_the_extended_inputs(legacy_checkpoint):
    """bev_node with the speed-limit channel and every state: the old checkpoint gets exactly its old inputs."""
    backend = TorchBackend(legacy_checkpoint, 1)
    backend.check_bev(LIMITS)  # more channels than the model reads: fine
    states = state_vector(EGO, ROAD, None, FAST)
    assert states.shape == (8,) and states[-1] == pytest.approx(13.89)
    before = PlanningPipeline(backend, FAST).plan(raster(FAST), states[:7], POSE, 1).trajectory_ego
    after_pipeline = PlanningPipeline(backend, LIMITS)
    assert after_pipeline.state_names == LEGACY_STATE_NAMES
    after = after_pipeline.plan(raster(LIMITS), states, POSE, 1).trajectory_ego
    np.testing.assert_array_equal(before, after)


def test_a_legacy_checkpoint_plans_on_the_nodes_default_13_channel_bev(legacy_checkpoint):
    """planner_node at its defaults (13 channels with 'speed_limits', 8 states) accepts a 12-channel, 7-state
    checkpoint and feeds it its own channels, picked by name (the speed-limit channel sits before the obstacles)."""
    node_bev = bev_config_from_values(node_defaults())
    assert node_bev == LIMITS and node_bev.num_channels == 13
    backend = make_backend(node_defaults(checkpoint=str(legacy_checkpoint)))
    pipeline = PlanningPipeline(backend, node_bev)
    assert pipeline.state_names == LEGACY_STATE_NAMES
    full = raster(LIMITS)
    picked = pipeline.model_raster(full)
    assert picked.shape == (12, 128, 128)
    np.testing.assert_array_equal(picked, raster(FAST))  # exactly the 12-channel raster of the 'fast' preset
    states = state_vector(EGO, ROAD, None, LIMITS)
    plan = pipeline.plan(full, states, POSE, 1).trajectory_ego
    expected = backend.infer(raster(FAST), states[:7]).trajectory_ego
    assert plan.shape == (12, 4) and np.isfinite(plan).all()
    np.testing.assert_array_equal(plan, expected)


def test_a_checkpoint_needing_a_missing_input_is_refused_with_the_reason(limits_checkpoint):
    values = node_defaults(checkpoint=str(limits_checkpoint), speed_limit_channel=False)  # no speed-limit channel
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
