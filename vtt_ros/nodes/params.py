"""The one parameter idiom of the node shells: a table declares each parameter once (default, range or choices,
description, the config field it fills); the same table declares the ROS parameters, reads them into the core's
typed config dataclasses (:func:`read_config`), checks a proposed set as a whole and writes the params files.

A node validates a change by building every config it uses from the table's values with the change applied:
the dataclasses' own checks (``BevConfig.validate``, ``MpcConfig.validate``) give the rejection reason.
"""

from __future__ import annotations

import typing
from collections.abc import Mapping
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from vtt_ros.bev import BevConfig, bev_preset

T = TypeVar("T")


@dataclass(frozen=True)
class Param:
    """One ROS parameter.

    ``default``: its value and, by its Python type, the parameter type (``20.0`` is a double, ``20`` an int).
    ``range``: inclusive (lo, hi) for numbers, enforced by ROS on every set. ``choices``: allowed strings.
    ``config`` / ``field``: the core dataclass and its (dotted, for nested dataclasses) field this parameter
    fills; ``field`` defaults to the parameter name. ``config=None``: a setting of the node shell itself.
    """

    default: bool | int | float | str
    description: str
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    config: type | None = None
    field: str = ""

    def descriptor(self) -> ParameterDescriptor:
        """The ROS descriptor: description (+ choices) and the range of the parameter's type."""
        text = self.description + (f" (one of {', '.join(self.choices)})" if self.choices else "")
        if self.range is None:
            return ParameterDescriptor(description=text)
        lo, hi = self.range
        if isinstance(self.default, int) and not isinstance(self.default, bool):
            return ParameterDescriptor(description=text,
                                       integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])
        return ParameterDescriptor(description=text, floating_point_range=[
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)])


ParameterTable = dict[str, Param]


def bound(config: type, table: Mapping[str, Param]) -> ParameterTable:
    """``table`` with every parameter bound to ``config`` (one section of a node's table)."""
    return {name: Param(p.default, p.description, p.range, p.choices, config, p.field) for name, p in table.items()}


def declare_table(node: Node, table: ParameterTable) -> None:
    """Declare every parameter of ``table`` with its descriptor (a params file may override the defaults)."""
    for name, param in table.items():
        node.declare_parameter(name, param.default, param.descriptor())


def table_values(node: Node, table: ParameterTable, changes: list[Parameter] | None = None) -> dict[str, Any]:
    """Current values of ``table``, with proposed ``changes`` applied (for whole-set validation).

    Changes to parameters outside the table that the node has (rclpy's own: ``use_sim_time``,
    ``qos_overrides.*``) are left to rclpy; a name the node does not have raises ValueError."""
    values = {name: node.get_parameter(name).value for name in table}
    for p in changes or []:
        if p.name in values:
            values[p.name] = p.value
        elif not node.has_parameter(p.name):
            raise ValueError(f"unknown parameter(s) ['{p.name}']")
    return values


def check_choices(table: ParameterTable, values: Mapping[str, Any], names: tuple[str, ...] | None = None) -> None:
    """Raise ValueError when a string parameter (of ``names``, default all) is not one of its choices."""
    for name in table if names is None else names:
        choices = table[name].choices
        if choices and values[name] not in choices:
            raise ValueError(f"{name} must be one of {choices}, not '{values[name]}'")


def read_config(config: type[T], table: ParameterTable, values: Mapping[str, Any]) -> T:
    """The ``config`` dataclass filled from the table's parameters bound to it (other fields keep their
    defaults). Float parameters are passed as float; nested dataclass fields are built from dotted fields.
    The dataclass's own validation raises ValueError with the reason."""
    tree: dict[str, Any] = {}
    for name, param in table.items():
        if param.config is not config:
            continue
        *groups, leaf = (param.field or name).split(".")
        node = tree
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = float(values[name]) if isinstance(param.default, float) else values[name]
    built = _build(config, tree)
    if hasattr(built, "validate"):
        built.validate()
    return built


def _build(cls: type, tree: dict[str, Any]) -> Any:
    hints = typing.get_type_hints(cls)
    return cls(**{key: _build(hints[key], value) if isinstance(value, dict) else value for key, value in tree.items()})


def unbound_fields(config: type, table: ParameterTable) -> set[str]:
    """Fields (dotted for nested dataclasses) of ``config`` that no parameter of ``table`` fills."""
    bound_fields = {p.field or name for name, p in table.items() if p.config is config}

    def leaves(cls: type, prefix: str = "") -> set[str]:
        hints = typing.get_type_hints(cls)
        out = set()
        for f in fields(cls):
            kind = hints[f.name]
            out |= leaves(kind, f"{prefix}{f.name}.") if is_dataclass(kind) else {prefix + f.name}
        return out

    return leaves(config) - bound_fields


# Defaults = the shipped checkpoint's raster (BEV preset 'fast_limits': the 'fast' geometry with the 'speed_limits'
# channel; test_params_files checks it against the checkpoint), so every node started without parameters runs the
# shipped VTT. A checkpoint without that channel (e.g. 'fast') still plans: planner_node picks its channels by name.
# BevConfig() and the 'fast' preset keep the channel off (caches and older checkpoints are keyed on them).
# The paper's raster: params/bev_paper.yaml.
_BEV = bev_preset("fast_limits")
_MATCH = "; planner_node: must match the checkpoint (a mismatch is rejected)"
# BEV raster geometry: bev_node draws it, planner_node checks the checkpoint against it (same params file).
BEV_GEOMETRY: ParameterTable = bound(BevConfig, {
    "height_px": Param(_BEV.height_px, "BEV raster rows, px" + _MATCH, (8, 4096)),
    "width_px": Param(_BEV.width_px, "BEV raster columns, px" + _MATCH, (8, 4096)),
    "resolution_m": Param(_BEV.resolution_m, "edge of one BEV pixel, m" + _MATCH, (0.01, 10.0)),
    "ego_row": Param(_BEV.ego_row, "raster row of the ego rear axle (heading up), px; must lie inside the raster",
                     (0, 4095)),
    "ego_col": Param(_BEV.ego_col, "raster column of the ego rear axle, px; must lie inside the raster", (0, 4095)),
    "history_s": Param(_BEV.history_s, "span of the obstacle history channels, s (channels = history_s / "
                       "history_step_s + 1)", (0.0, 10.0)),
    "history_step_s": Param(_BEV.history_step_s, "age step between two obstacle history channels, s", (0.05, 5.0)),
    "goal_block_px": Param(_BEV.goal_block_px, "cell size of the coarse goal mask, px", (1, 256)),
    "goal_dilate_blocks": Param(_BEV.goal_dilate_blocks, "goal region = the route end's block +- this many blocks",
                                (0, 16)),
    "light_lookahead_m": Param(_BEV.light_lookahead_m, "stop lines farther ahead than this, m, do not set the "
                               "traffic-light state", (0.0, 500.0)),
    "speed_limit_channel": Param(_BEV.speed_limit_channel, "draw the 'speed_limits' channel (each lane's limit, "
                                 "255 = speed_limit_max_mps); planner_node: needed when the checkpoint reads it (the "
                                 "shipped one does)",),
    "speed_limit_max_mps": Param(_BEV.speed_limit_max_mps, "speed limit drawn as 255 in the 'speed_limits' channel "
                                 "and cap of the speed_limit_mps state, m/s", (1.0, 200.0)),
    "vehicle.length_m": Param(_BEV.vehicle.length_m, "ego box length (drawn in the ego channel), m", (0.5, 30.0)),
    "vehicle.width_m": Param(_BEV.vehicle.width_m, "ego box width (drawn in the ego channel), m", (0.3, 5.0)),
    "vehicle.rear_overhang_m": Param(_BEV.vehicle.rear_overhang_m, "rear bumper behind the rear axle, m",
                                     (0.0, 10.0)),
    "vehicle.wheelbase_m": Param(_BEV.vehicle.wheelbase_m, "rear axle to front axle, m", (0.5, 10.0)),
})


def bev_config_from_values(values: Mapping[str, Any]) -> BevConfig:
    """BevConfig from parameter values (raises ValueError with a reason when inconsistent)."""
    return read_config(BevConfig, BEV_GEOMETRY, values)


def yaml_value(value: bool | int | float | str) -> str:
    """``value`` as it is written in a params file (strings quoted, booleans lower case)."""
    if isinstance(value, str):
        return f'"{value}"'
    return str(value).lower() if isinstance(value, bool) else str(value)


def params_yaml(table: ParameterTable, header: list[str], values: Mapping[str, Any] | None = None,
                comments: bool = True) -> str:
    """A ``/**: ros__parameters:`` file (dotted names nest): every parameter of ``table`` at its default, or
    only ``values`` (an overlay), with the description and the range / choices as comment."""
    lines = [f"# {line}" for line in header] + ["/**:", "  ros__parameters:"]
    written: set[str] = set()
    for name, param in table.items():
        if values is not None and name not in values:
            continue
        *groups, leaf = name.split(".")
        for depth, group in enumerate(groups):
            key = ".".join(groups[:depth + 1])
            if key not in written:
                written.add(key)
                lines.append(f"{'  ' * (depth + 2)}{group}:")
        value = yaml_value(param.default if values is None else values[name])
        bounds = f" [{param.range[0]}, {param.range[1]}]" if param.range else \
            (f" ({' | '.join(param.choices)})" if param.choices else "")
        comment = f"  # {param.description}{bounds}" if comments else ""
        lines.append(f"{'  ' * (len(groups) + 2)}{leaf}: {value}{comment}")
    return "\n".join(lines) + "\n"


def help_rows(table: ParameterTable) -> list[dict[str, str]]:
    """The parameters of ``table`` as a node's ``--help`` lists them (vtt_ros.nodes.node_help): name, type,
    default as in a params file, the range or the choices, and the description; all strings (JSON-ready)."""
    rows = []
    for name, param in table.items():
        bounds = f"  range [{param.range[0]}, {param.range[1]}]" if param.range else \
            (f"  one of {' | '.join(param.choices)}" if param.choices else "")
        rows.append({"name": name, "type": type(param.default).__name__, "default": yaml_value(param.default),
                     "bounds": bounds, "description": param.description})
    return rows

