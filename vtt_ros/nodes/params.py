"""Parameter tables shared by the node shells: declare with descriptors, read, validate as a whole."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from vtt_ros.bev import BevConfig
from vtt_ros.scene import VehicleGeometry

# name -> (default, description, ParameterDescriptor range kwargs)
ParameterTable = dict[str, tuple[Any, str, dict[str, Any]]]


def float_range(lo: float, hi: float) -> dict[str, Any]:
    return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]}


def int_range(lo: int, hi: int) -> dict[str, Any]:
    return {"integer_range": [IntegerRange(from_value=lo, to_value=hi, step=1)]}


_BEV = BevConfig()
BEV_GEOMETRY: ParameterTable = {
    "height_px": (_BEV.height_px, "raster rows", int_range(8, 4096)),
    "width_px": (_BEV.width_px, "raster columns", int_range(8, 4096)),
    "resolution_m": (_BEV.resolution_m, "metres per pixel", float_range(0.01, 10.0)),
    "ego_row": (_BEV.ego_row, "row of the ego rear axle (heading up)", int_range(0, 4095)),
    "ego_col": (_BEV.ego_col, "column of the ego rear axle", int_range(0, 4095)),
    "history_s": (_BEV.history_s, "obstacle history span, s", float_range(0.0, 10.0)),
    "history_step_s": (_BEV.history_step_s, "one obstacle channel per this many s", float_range(0.05, 5.0)),
    "goal_block_px": (_BEV.goal_block_px, "goal-mask block size, px", int_range(1, 256)),
    "goal_dilate_blocks": (_BEV.goal_dilate_blocks, "goal region half size in blocks", int_range(0, 16)),
    "light_lookahead_m": (_BEV.light_lookahead_m, "stop lines beyond this do not count", float_range(0.0, 500.0)),
    "vehicle.length_m": (_BEV.vehicle.length_m, "ego length", float_range(0.5, 30.0)),
    "vehicle.width_m": (_BEV.vehicle.width_m, "ego width", float_range(0.3, 5.0)),
    "vehicle.rear_overhang_m": (_BEV.vehicle.rear_overhang_m, "rear bumper behind rear axle",
                                float_range(0.0, 10.0)),
    "vehicle.wheelbase_m": (_BEV.vehicle.wheelbase_m, "wheelbase", float_range(0.5, 10.0)),
}


def declare_table(node: Node, table: ParameterTable) -> None:
    """Declare every parameter of ``table`` with its description and range."""
    for name, (default, description, ranges) in table.items():
        node.declare_parameter(name, default, ParameterDescriptor(description=description, **ranges))


def table_values(node: Node, table: ParameterTable, changes: list[Parameter] | None = None) -> dict[str, Any]:
    """Current values of ``table``, with proposed ``changes`` applied (for whole-set validation)."""
    values = {name: node.get_parameter(name).value for name in table}
    for p in changes or []:
        if p.name in values:
            values[p.name] = p.value
    return values


def bev_config_from_values(values: dict[str, Any]) -> BevConfig:
    """Build a BevConfig from parameter values (raises ValueError with a reason when inconsistent)."""
    vehicle = VehicleGeometry(**{k.split(".", 1)[1]: float(v) for k, v in values.items() if k.startswith("vehicle.")})
    plain = {k: v for k, v in values.items() if k in BEV_GEOMETRY and not k.startswith("vehicle.")}
    return BevConfig(vehicle=vehicle, **plain)


def params_yaml(table: ParameterTable, header: list[str]) -> str:
    """A ``/**: ros__parameters:`` file with every parameter of ``table`` at its default (dotted names nest)."""
    lines = [f"# {line}" for line in header] + ["/**:", "  ros__parameters:"]
    written: set[str] = set()
    for name, (default, description, _ranges) in table.items():
        *groups, leaf = name.split(".")
        for depth, group in enumerate(groups):
            key = ".".join(groups[:depth + 1])
            if key not in written:
                written.add(key)
                lines.append(f"{'  ' * (depth + 2)}{group}:")
        value = f'"{default}"' if isinstance(default, str) else str(default).lower() \
            if isinstance(default, bool) else default
        lines.append(f"{'  ' * (len(groups) + 2)}{leaf}: {value}  # {description}")
    return "\n".join(lines) + "\n"
