"""ModelConfig presets, dict round-trip, validation, derived grids, and the model factory."""

from __future__ import annotations

import json

import pytest

from vtt_ros.bev.config import bev_preset
from vtt_ros.model import MODEL_KINDS, LossWeights, ModelConfig, build_model, preset


def test_round_trip_through_json_and_nested_loss_dict():
    cfg = preset("default", kind="p2t", loss={"offroad": 2.0})
    again = ModelConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and again.loss.offroad == 2.0 and isinstance(again.loss, LossWeights)
    assert isinstance(again.state_scale, tuple) and isinstance(again.loss.state_weights, tuple)


@pytest.mark.parametrize("values", [{"embed_dims": 64}, {"loss": {"focal": 1.0}}])
def test_unknown_keys_rejected(values):
    with pytest.raises(ValueError, match="unknown"):
        ModelConfig.from_dict(values)


@pytest.mark.parametrize("values, reason", [
    ({"kind": "gpt"}, "unknown model kind"),
    ({"patch_px": 6}, "power of 2"),
    ({"embed_dim": 30, "num_heads": 4}, "divisible by num_heads"),
    ({"goal_channel": 12}, "goal_channel"),
    ({"loss": {"state_l1": -1.0}}, ">= 0"),
])
def test_invalid_values_rejected_with_reason(values, reason):
    with pytest.raises(ValueError, match=reason):
        ModelConfig.from_dict(values)


def test_unknown_preset_and_unknown_kind_in_factory():
    with pytest.raises(ValueError, match="unknown model preset"):
        preset("huge")
    cfg = preset("tiny")
    cfg.kind = "transformer-xl"  # bypasses validation on purpose
    with pytest.raises(ValueError, match="unknown model kind"):
        build_model(cfg)


def test_from_bev_config_takes_geometry_and_channels():
    for name, model_preset in (("fast", "default"), ("paper", "paper")):
        bev = bev_preset(name)
        cfg = ModelConfig.from_bev_config(bev, model_preset)
        assert (cfg.bev_height_px, cfg.bev_width_px, cfg.resolution_m) == (bev.height_px, bev.width_px,
                                                                          bev.resolution_m)
        assert (cfg.ego_row, cfg.ego_col, cfg.in_channels) == (bev.ego_row, bev.ego_col, bev.num_channels)
        assert bev.channel_names[cfg.goal_channel] == "goal"
        assert bev.channel_names[cfg.drivable_channel] == "drivable_area"
        assert bev.channel_names[cfg.obstacle_channel] == "obstacles_t-0.0s"
        assert cfg.vehicle_length_m == bev.vehicle.length_m


def test_default_matches_fast_bev_and_derived_grids():
    cfg = preset("default")
    assert ModelConfig.from_bev_config(bev_preset("fast")) == cfg
    assert (cfg.token_grid.height, cfg.token_grid.width) == (16, 16)
    assert (cfg.vi_grid.height, cfg.vi_grid.width, cfg.vi_grid.cell_m) == (32, 32, pytest.approx(3.2))
    assert (cfg.cost_grid.height, cfg.cost_grid.cell_m) == (64, pytest.approx(1.6))
    assert cfg.vi_grid.ego_cell == (22, 16)
    paper = preset("paper")
    assert paper.vi_grid.ego_cell == (22, 16) and paper.vi_grid.cell_m == pytest.approx(3.2)
    assert set(MODEL_KINDS) == {"vtt", "vtn", "p2t", "bc"}
