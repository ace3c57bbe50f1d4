"""The command lines' help: defaults shown, every option explained, no RST markup, no heavy import to build a
parser; node --help lists the parameter table; an undeclared parameter is refused with a clear reason."""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rcl_interfaces.srv import SetParameters
from ros_helpers import ClientNode, param_msg, spin_until

# console script -> module whose build_parser() is its command line (setup.py's entry points)
PARSERS = {
    "vtt": "vtt_ros.cli",
    "vtt-replay": "vtt_ros.harness.cli",
    "vtt-play": "vtt_ros.harness.play",
    "vtt-data": "vtt_ros.logs.cli",
    "vtt-dataset": "vtt_ros.logs.dataset",
    "vtt-train": "vtt_ros.train_cli",
    "vtt-export": "vtt_ros.deploy.export_cli",
    "vtt-dagger": "vtt_ros.dagger.cli",
    "vtt-stack": "vtt_ros.nodes.stack",
}
HEAVY = ("torch", "rclpy", "onnx", "onnxruntime", "matplotlib", "libsumo", "cv2", "rosbags")


def parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and its subcommands' parsers."""
    out = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += parsers(sub)
    return out


@pytest.mark.parametrize("script", sorted(PARSERS))
def test_building_the_parser_imports_nothing_heavy(script):
    code = (f"import sys; import {PARSERS[script]} as m; m.build_parser()\n"
            f"print(sorted(x for x in {HEAVY!r} if x in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", f"{script}: building the parser imported {out.strip()}"


@pytest.mark.parametrize("script", sorted(PARSERS))
def test_every_option_has_help_and_shows_its_default(script):
    for parser in parsers(importlib.import_module(PARSERS[script]).build_parser()):
        text = parser.format_help()
        assert "``" not in text, f"{parser.prog}: RST markup in the help"
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help, f"{parser.prog} {action.option_strings or action.dest}: no help"
            default = action.default
            says_nothing = default is None or default is False or default is argparse.SUPPRESS or \
                (isinstance(default, (str, list, tuple)) and not default)
            if action.option_strings and not says_nothing and not action.required:
                entry = " ".join(parser._get_formatter()._format_action(action).split())
                assert f"(default: {default})" in entry, \
                    f"{parser.prog} {action.option_strings[0]}: default {default!r} not shown"


def test_vtt_replay_help_names_every_mode_once():
    text = importlib.import_module("vtt_ros.harness.cli").build_parser().format_help()
    assert text.count("judge planners on logs") == 1
    usage = text.split("\n\n")[0]
    assert "{open-loop,log-sim,world-sim}" in usage and "--out OUT" in usage
    assert "(default: 1)" in text  # --threads


def test_vtt_replay_module_still_offers_the_evaluation_names():
    from vtt_ros.harness import cli, evaluation
    from vtt_ros.harness.cli import expert_route

    assert expert_route is evaluation.expert_route and cli.Evaluation is evaluation.Evaluation
    with pytest.raises(AttributeError):
        cli.no_such_name  # noqa: B018


def test_vtt_preset_choices_are_the_bev_presets():
    from vtt_ros.bev.config import PRESETS
    from vtt_ros.cli import PRESETS as CLI_PRESETS

    assert set(CLI_PRESETS) == set(PRESETS)


def test_vtt_stack_splits_ros_arguments_like_rcl():
    from rclpy.utilities import remove_ros_args

    from vtt_ros.nodes.stack import split_ros_args

    for argv in (["vtt-stack", "--isolated", "--ros-args", "-p", "use_sim_time:=true"],
                 ["vtt-stack", "--ros-args", "-p", "a:=1", "--", "--no-controller", "--ros-args", "-r", "x:=y"],
                 ["vtt-stack", "--executor", "single-threaded"]):
        own, ros = split_ros_args(argv[1:])
        assert own == remove_ros_args(argv)[1:]
        assert [a for a in argv[1:] if a not in ("--ros-args", "--")] == sorted(own + ros, key=argv.index)


def test_vtt_train_ship_writes_into_out_dir_unless_asked(tmp_path):
    from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, read_checkpoint
    from vtt_ros.train_cli import build_parser, ship

    args = build_parser().parse_args(["--config", "x.yaml", "--ship"])
    assert args.ship and not args.ship_into_package
    before = (DEFAULT_CHECKPOINT.stat().st_mtime_ns, DEFAULT_CHECKPOINT.read_bytes())
    written = ship(DEFAULT_CHECKPOINT, tmp_path, into_package=args.ship_into_package)
    assert written == tmp_path / "shipped.pt"
    assert read_checkpoint(written)["model_config"] == read_checkpoint(DEFAULT_CHECKPOINT)["model_config"]
    assert (DEFAULT_CHECKPOINT.stat().st_mtime_ns, DEFAULT_CHECKPOINT.read_bytes()) == before


@pytest.mark.parametrize("node", ["bev_node", "planner_node", "controller_node"])
def test_node_help_lists_its_parameters_with_defaults_and_ranges(node):
    from vtt_ros.nodes.params import yaml_value

    module = importlib.import_module(f"vtt_ros.nodes.{node}")
    result = subprocess.run([sys.executable, "-m", f"vtt_ros.nodes.{node}", "--help"], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert "``" not in text
    for name, param in module.PARAMETERS.items():
        line = next((x for x in text.splitlines() if x.strip().startswith(f"{name} (")), None)
        assert line is not None, f"{node} --help does not list {name}"
        assert f"= {yaml_value(param.default)}" in line
        if param.range:
            assert f"range [{param.range[0]}, {param.range[1]}]" in line
        for choice in param.choices:
            assert choice in line


@pytest.mark.parametrize("node", ["bev_node", "planner_node", "controller_node"])
def test_node_console_script_answers_help_without_importing_the_node(node):
    """The console script (setup.py -> vtt_ros.nodes.node_help) prints the same help as the node module, listing
    every parameter, from the generated copy of the tables: no rclpy, torch, numpy or node module imported."""
    code = (f"import sys\nfrom vtt_ros.nodes import node_help\ntry:\n    node_help.{node}()\n"
            f"except SystemExit:\n    pass\n"
            f"print('IMPORTED', sorted(x for x in {HEAVY + ('numpy', 'vtt_ros.nodes.' + node)!r} if x in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    text, imported = result.stdout.rsplit("IMPORTED ", 1)
    assert imported.strip() == "[]", f"{node} --help imported {imported.strip()}"
    full = subprocess.run([sys.executable, "-m", f"vtt_ros.nodes.{node}", "--help"], capture_output=True, text=True,
                          timeout=60)
    assert full.returncode == 0, full.stderr
    assert text.replace("usage: -c", f"usage: {node}") == full.stdout
    names = {line.split(" (")[0].strip() for line in text.splitlines() if line.startswith("  ") and " (" in line}
    assert set(importlib.import_module(f"vtt_ros.nodes.{node}").PARAMETERS) <= names


def test_node_console_scripts_are_the_light_entry_points():
    text = (Path(__file__).resolve().parents[1] / "setup.py").read_text()
    for node in ("bev_node", "planner_node", "controller_node"):
        assert f'"{node} = vtt_ros.nodes.node_help:{node}"' in text


def test_an_undeclared_parameter_is_refused_with_its_name_and_a_suggestion():
    import rclpy

    from vtt_ros.nodes.common import explain_undeclared_parameters

    context = rclpy.Context()
    rclpy.init(context=context)
    target = rclpy.create_node("vtt_help_target", context=context)
    target.declare_parameter("vi_temperature", 1.0)
    explain_undeclared_parameters(target)
    client = ClientNode("vtt_help_client")
    client.executor.add_node(target)  # one executor serves both sides
    try:
        set_params = client.node.create_client(SetParameters, "/vtt_help_target/set_parameters")
        assert spin_until(client.executor, set_params.service_is_ready, 10.0)
        future = set_params.call_async(SetParameters.Request(parameters=[param_msg("vi_temperatur", 0.5)]))
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            client.executor.spin_once(timeout_sec=0.05)
        result = future.result().results[0]
        assert not result.successful
        assert "vtt_help_target has no parameter 'vi_temperatur'" in result.reason
        assert "did you mean 'vi_temperature'" in result.reason and "--help" in result.reason
        ok = target.set_parameters([rclpy.parameter.Parameter("vi_temperature", value=0.5)])[0]
        assert ok.successful and target.get_parameter("vi_temperature").value == 0.5
    finally:
        client.executor.remove_node(target)
        client.close()
        target.destroy_node()
        rclpy.shutdown(context=context)
