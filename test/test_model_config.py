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
    ({"state_names": ["ego_speed_mps", "speed_limit_kph"]}, "state_names"),
    ({"state_names": ["ego_speed_mps"], "state_dim": 7}, "state_dim 7"),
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


def test_model_config_holds_its_bev_and_round_trips_it():
    bev = bev_preset("fast", goal_block_px=4)
    cfg = ModelConfig.from_bev_config(bev, "tiny")
    assert cfg.bev == bev and cfg.bev is not bev  # its own copy
    data = cfg.to_dict()
    assert data["bev"] == bev.to_dict() and "resolution_m" not in data and "goal_channel" not in data
    assert ModelConfig.from_dict(json.loads(json.dumps(data))) == cfg
    assert ModelConfig().bev == bev_preset("fast") and preset("paper").bev == bev_preset("paper")


FLAT_FAST = {"kind": "vtt", "bev_height_px": 128, "bev_width_px": 128, "resolution_m": 0.8, "ego_row": 90,
             "ego_col": 64, "in_channels": 12, "goal_channel": 11, "drivable_channel": 0, "obstacle_channel": 5,
             "vehicle_length_m": 4.8, "vehicle_width_m": 1.9, "rear_overhang_m": 1.0, "embed_dim": 32}


def test_flat_geometry_of_older_dicts_is_folded_into_the_bev():
    cfg = ModelConfig.from_dict(FLAT_FAST)
    assert cfg == preset("default", embed_dim=32)
    paper = ModelConfig.from_dict({**FLAT_FAST, "bev_height_px": 512, "bev_width_px": 512, "resolution_m": 0.2,
                                   "ego_row": 362, "ego_col": 256})
    assert paper.bev == bev_preset("paper")  # the BEV preset with that raster
    given = bev_preset("fast", light_lookahead_m=40.0)
    assert ModelConfig.from_dict(FLAT_FAST, given).bev == given  # e.g. a checkpoint's bev_config
    longer = ModelConfig.from_dict({**FLAT_FAST, "vehicle_length_m": 5.2})
    assert longer.vehicle_length_m == longer.bev.vehicle.length_m == 5.2
    with pytest.raises(ValueError, match="obstacle_channel 4"):
        ModelConfig.from_dict({**FLAT_FAST, "obstacle_channel": 4})


def test_a_checkpoint_with_flat_fields_loads_with_its_bev_config(tmp_path):
    """The format of the formerly shipped checkpoint (test/legacy_checkpoint.py)."""
    from legacy_checkpoint import save_legacy_checkpoint

    from vtt_ros.train.checkpoint import load_model, read_checkpoint

    path = save_legacy_checkpoint(tmp_path / "legacy.pt")
    payload = read_checkpoint(path)
    assert "resolution_m" in payload["model_config"] and "bev" not in payload["model_config"]  # written flat
    _, model_cfg, bev_cfg, _ = load_model(path)
    assert bev_cfg is model_cfg.bev and bev_cfg.to_dict() == payload["bev_config"]
    assert (model_cfg.bev_height_px, model_cfg.resolution_m, model_cfg.goal_channel) == (128, 0.8, 11)
    assert model_cfg.to_dict()["bev"] == payload["bev_config"]


def test_the_shipped_checkpoint_is_written_nested_with_the_speed_limit_channel():
    from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, load_model, read_checkpoint

    payload = read_checkpoint(DEFAULT_CHECKPOINT)
    assert payload["model_config"]["bev"] == payload["bev_config"] and "resolution_m" not in payload["model_config"]
    _, model_cfg, bev_cfg, _ = load_model(DEFAULT_CHECKPOINT)
    assert bev_cfg == bev_preset("fast_limits") and model_cfg.in_channels == 13
    assert (model_cfg.goal_channel, model_cfg.obstacle_channel) == (12, 6)  # 'speed_limits' before the obstacles


def test_flat_geometry_in_train_model_overrides_sets_the_model_bev():
    from vtt_ros.train.config import TrainConfig
    from vtt_ros.train.loop import model_config

    cfg = TrainConfig.from_dict({"model_preset": "tiny", "model_overrides": {"ego_row": 80, "goal_channel": 11}})
    model_cfg = model_config(cfg, bev_preset("fast"))
    assert model_cfg.bev == bev_preset("fast", ego_row=80) and model_cfg.ego_row == 80


def test_old_names_of_the_kinematic_bounds_are_read_under_the_one_name():
    """max_accel_mps2 / max_curvature_1pm everywhere (safety gate, traj, nodes); older dicts said it the other way."""
    from vtt_ros.model.config import ModelConfig
    from vtt_ros.model.config import preset as model_preset

    old = model_preset("tiny").to_dict()
    old["accel_max_mps2"], old["curvature_max_1pm"] = old.pop("max_accel_mps2"), old.pop("max_curvature_1pm") / 2
    cfg = ModelConfig.from_dict(old)
    assert cfg.max_accel_mps2 == model_preset("tiny").max_accel_mps2
    assert cfg.max_curvature_1pm == model_preset("tiny").max_curvature_1pm / 2


def test_state_names_set_the_state_size_and_scales_and_old_dicts_read_the_legacy_seven():
    from vtt_ros.bev.states import LEGACY_STATE_NAMES, STATE_NAMES

    new = ModelConfig(state_names=STATE_NAMES)
    assert new.state_dim == 8 and new.state_scale == (10.0, 0.5, 1.0, 1.0, 1.0, 1.0, 50.0, 10.0)
    assert ModelConfig.from_dict(new.to_dict()) == new
    old = ModelConfig().to_dict()
    del old["state_names"]  # a dict written before inputs were named
    assert ModelConfig.from_dict(old).state_names == LEGACY_STATE_NAMES == ModelConfig().state_names
    assert ModelConfig().state_dim == 7
