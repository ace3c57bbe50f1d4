"""The nodes' parameter tables: params files generated from them and in sync, every config field bound once,
values read into the typed configs and whole-set validation with a reason (ROS-free paths of vtt_ros.nodes)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vtt_ros.bev import BevConfig, BevInputLimits, bev_preset
from vtt_ros.control import ControlInputLimits, MpcConfig
from vtt_ros.nodes import bev_node, controller_node, planner_node
from vtt_ros.nodes.node_help import HELP_TABLES
from vtt_ros.nodes.params import bev_config_from_values, check_choices, read_config, unbound_fields
from vtt_ros.nodes.write_params import FILES, render, render_help
from vtt_ros.planning.safety import SafetyLimits
from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(FILES))
def test_params_file_is_what_write_params_generates(name):
    assert (ROOT / "params" / name).read_text() == render(name), \
        f"params/{name} is out of sync with its table: run `python -m vtt_ros.nodes.write_params`"


def test_the_help_copy_of_the_tables_is_what_write_params_generates():
    assert HELP_TABLES.read_text() == render_help(), \
        f"{HELP_TABLES.name} is out of sync with the tables: run `python -m vtt_ros.nodes.write_params`"


@pytest.mark.parametrize("config, table", [
    (BevConfig, bev_node.PARAMETERS), (BevInputLimits, bev_node.PARAMETERS), (BevConfig, planner_node.PARAMETERS),
    (SafetyLimits, planner_node.PARAMETERS), (MpcConfig, controller_node.PARAMETERS),
    (ControlInputLimits, controller_node.PARAMETERS)])
def test_every_config_field_has_one_parameter_with_its_default(config, table):
    assert unbound_fields(config, table) == set()
    defaults = {name: p.default for name, p in table.items()}
    # the BEV defaults to the shipped checkpoint's raster (fast, with the speed-limit channel), not to BevConfig()'s
    expected = bev_preset("fast_limits") if config is BevConfig else config()
    assert read_config(config, table, defaults) == expected


def test_node_defaults_are_the_shipped_checkpoints_geometry():
    """Nodes started without parameters run the shipped VTT: its BEV geometry and channels are their default."""
    shipped = BevConfig.from_dict(read_checkpoint(DEFAULT_CHECKPOINT)["bev_config"])
    assert shipped.speed_limit_channel  # the shipped VTT reads the speed limits
    for table in (bev_node.PARAMETERS, planner_node.PARAMETERS):
        defaults = {name: p.default for name, p in table.items()}
        assert bev_config_from_values(defaults).to_dict() == shipped.to_dict()


def test_paper_overlay_is_the_paper_preset():
    _table, _header, overlay = FILES["bev_paper.yaml"]
    defaults = {name: p.default for name, p in bev_node.PARAMETERS.items()}
    # the geometry only: the channels stay the nodes' (with the speed-limit channel)
    assert bev_config_from_values({**defaults, **overlay}) == bev_preset("paper_limits")


def test_speed_limits_overlay_is_the_limits_preset():
    _table, _header, overlay = FILES["bev_speed_limits.yaml"]
    defaults = {name: p.default for name, p in bev_node.PARAMETERS.items()}
    assert bev_config_from_values({**defaults, **overlay}) == bev_preset("fast_limits")
    paper = {**defaults, **FILES["bev_paper.yaml"][2], **overlay}
    assert bev_config_from_values(paper) == bev_preset("paper_limits")
    off = {**defaults, **FILES["bev_no_speed_limits.yaml"][2]}
    assert bev_config_from_values({**off, **overlay}) == bev_preset("fast_limits")  # on again after a file off


def test_no_speed_limits_overlay_is_the_twelve_channel_preset():
    _table, _header, overlay = FILES["bev_no_speed_limits.yaml"]
    defaults = {name: p.default for name, p in bev_node.PARAMETERS.items()}
    fast = bev_config_from_values({**defaults, **overlay})
    assert fast == bev_preset("fast") and fast.num_channels == 12 and "speed_limits" not in fast.channel_names
    paper = {**defaults, **FILES["bev_paper.yaml"][2], **overlay}
    assert bev_config_from_values(paper) == bev_preset("paper")


def test_descriptions_say_more_than_the_name():
    for table in (bev_node.PARAMETERS, planner_node.PARAMETERS, controller_node.PARAMETERS):
        for name, p in table.items():
            spelled = name.split(".")[-1].replace("_", " ")
            assert len(p.description) >= 15 and not p.description.endswith(spelled), name
            assert isinstance(p.default, str) or not p.choices, name


def test_fast_overlay_is_the_fast_preset():
    _table, _header, overlay = FILES["bev_fast.yaml"]
    defaults = {name: p.default for name, p in bev_node.PARAMETERS.items()}
    assert bev_config_from_values({**defaults, **overlay}) == bev_preset("fast_limits")  # the geometry only
    assert bev_config_from_values({**defaults, **overlay, "speed_limit_channel": False}) == bev_preset("fast")


def test_values_are_read_into_the_configs_and_rejected_with_a_reason():
    values = {name: p.default for name, p in controller_node.PARAMETERS.items()}
    values.update({"weights.lateral": 7.0, "solver.max_iter": 9, "max_future_s": 0.25})
    mpc = controller_node.mpc_config_from_values(values)
    assert (mpc.weight_lateral, mpc.max_iter) == (7.0, 9)
    assert controller_node.limits_from_values(values).max_future_s == 0.25
    with pytest.raises(ValueError, match="brake_decel_mps2"):
        controller_node.mpc_config_from_values({**values, "brake_decel_mps2": 9.0})  # > limits.max_decel_mps2
    bev = {name: p.default for name, p in bev_node.PARAMETERS.items()}
    with pytest.raises(ValueError, match="ego pixel"):
        bev_config_from_values({**bev, "ego_row": 600})
    with pytest.raises(ValueError, match="trigger must be one of"):
        check_choices(bev_node.PARAMETERS, {**bev, "trigger": "lidar"})
