"""The nodes' console scripts (``bev_node``, ``planner_node``, ``controller_node``; ``ros2 run vtt_ros <node>``):
``--help`` answered from a generated copy of the parameter tables, before rclpy, torch or the node module is
imported, then the node.

Why a copy: the tables take their defaults from the core's config dataclasses, whose modules import numpy, OSQP
or cv2, and the node modules import rclpy and the message packages: importing them took 0.8-1.5 s on the
2-core machine (2-5 s at load 9), only to print a help (bench/bench_cli_help.py times both paths).
``vtt_ros/resources/node_parameters.json`` holds each node's description and parameter rows;
``python -m vtt_ros.nodes.write_params`` writes it from the tables (with the params files), and
test/test_params_files.py fails when it is out of sync. ``python -m vtt_ros.nodes.<node> --help`` still builds
the same help from the live table (test/test_cli_help.py checks that the two are identical).

Stdlib only: this module must stay cheap to import.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

from vtt_ros.dds import PROFILE_ENV

HELP_TABLES = Path(__file__).resolve().parents[1] / "resources" / "node_parameters.json"
NODE_MODULES = {"bev_node": "vtt_ros.nodes.bev_node", "planner_node": "vtt_ros.nodes.planner_node",
                "controller_node": "vtt_ros.nodes.controller_node"}
HELP_WIDTH = 110


def format_parameters(rows: list[dict[str, str]], width: int = HELP_WIDTH) -> str:
    """One entry per parameter row (vtt_ros.nodes.params.help_rows): ``name (type) = default`` with the range or
    the choices, then the description (indented, wrapped to ``width``)."""
    lines = []
    for row in rows:
        lines.append(f"  {row['name']} ({row['type']}) = {row['default']}{row['bounds']}")
        lines += textwrap.wrap(row["description"], width, initial_indent="      ", subsequent_indent="      ")
    return "\n".join(lines)


def epilog(rows: list[dict[str, str]] | None) -> str:
    """The text after the options: the parameters (when known) and how to pass ROS arguments."""
    text = "ROS arguments follow --ros-args, e.g. --ros-args --params-file params/bev.yaml -p name:=value\n" \
           f"DDS: uses the SHM-only Fast DDS profile unless {PROFILE_ENV} is already set."
    if rows:
        text = ("parameters (name (type) = default, range or choices; set with -p name:=value, a params file, or at "
                "run time):\n" + format_parameters(rows) + "\n\n" + text)
    return text


def build_parser(prog: str, description: str, rows: list[dict[str, str]] | None) -> argparse.ArgumentParser:
    """A node's command line (it has no options of its own: everything else is a ROS argument)."""
    return argparse.ArgumentParser(prog=prog, description=description.replace("``", ""),  # no RST markup
                                   formatter_class=argparse.RawDescriptionHelpFormatter, epilog=epilog(rows))


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``argv`` (without the program name) -> (own arguments, ROS arguments): as rcl reads them, every
    ``--ros-args`` starts ROS arguments up to a ``--`` or the end (rclpy-free, so that --help stays fast)."""
    own, ros = [], []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif in_ros:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def help_entry(node: str) -> dict[str, Any]:
    """``{"description": ..., "parameters": [rows]}`` of ``node`` from the generated copy."""
    return json.loads(HELP_TABLES.read_text())[node]


def run(node: str, argv: list[str] | None = None) -> None:
    """Parse the command line from the copy (``--help`` and bad arguments end here), then start the node."""
    argv = sys.argv if argv is None else argv
    entry = help_entry(node)
    build_parser(Path(argv[0]).name.removesuffix(".py"), entry["description"],
                 entry["parameters"]).parse_args(split_ros_args(argv[1:])[0])
    importlib.import_module(NODE_MODULES[node]).main(argv)


def bev_node() -> None:
    """Console script ``bev_node``."""
    run("bev_node")


def planner_node() -> None:
    """Console script ``planner_node``."""
    run("planner_node")


def controller_node() -> None:
    """Console script ``controller_node``."""
    run("controller_node")
