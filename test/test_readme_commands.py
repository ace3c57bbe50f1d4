"""Every command in the README and docs/ runs as written, at least as far as its command line: each project
console script or ``python -m vtt_ros...`` module used exists, its ``--help`` exits 0, every flag used is one its
parser accepts, and where the tool exposes ``build_parser()`` the whole command line parses (required options
present, values of the right type). The README's Python examples compile and name real topics and parameters;
its topic table covers vtt_ros/topics.py."""

from __future__ import annotations

import ast
import functools
import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from vtt_ros import topics

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# setup.py's console scripts: name -> module (the nodes' scripts answer --help from vtt_ros.nodes.node_help, then
# run the node module)
_SETUP = (ROOT / "setup.py").read_text()
SCRIPTS = {**dict(re.findall(r'"([\w-]+) = ([\w.]+):main"', _SETUP)),
           **{node: f"vtt_ros.nodes.{node}" for node in re.findall(r'"(\w+) = vtt_ros\.nodes\.node_help:\w+"', _SETUP)}}
FLAG = re.compile(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*)")


def code_blocks(path: Path, languages: tuple[str, ...]) -> list[str]:
    """The fenced code blocks of ``path`` whose language is one of ``languages``."""
    return [m.group(2) for m in re.finditer(r"^```(\w*)\n(.*?)^```", path.read_text(), re.M | re.S)
            if m.group(1) in languages]


def shell_commands(block: str) -> list[list[str]]:
    """The commands of a shell block: continuation lines joined, comments dropped, split at && ; |."""
    text = re.sub(r"\\\n\s*", " ", block)
    commands = []
    for line in text.splitlines():
        line = re.sub(r"(^|\s)#.*$", "", line).strip()
        for part in re.split(r"&&|;|\|", line):
            tokens = shlex.split(part)
            if tokens:
                commands.append(tokens)
    return commands


def project_invocation(tokens: list[str]) -> tuple[str, list[str]] | None:
    """(module, arguments) when the command runs a project tool (console script, python -m, torchrun -m)."""
    if tokens[0] in SCRIPTS:
        return SCRIPTS[tokens[0]], tokens[1:]
    if "-m" in tokens and Path(tokens[0]).name in ("python", "python3", "torchrun"):
        i = tokens.index("-m")
        if tokens[i + 1].startswith("vtt_ros"):
            return tokens[i + 1], tokens[i + 2:]
    return None


def all_commands() -> list[tuple[str, list[str]]]:
    out = []
    for path in DOCS:
        for block in code_blocks(path, ("bash", "sh", "shell")):
            out += [(path.name, tokens) for tokens in shell_commands(block)]
    return out


def split_ros(args: list[str]) -> list[str]:
    from vtt_ros.nodes.stack import split_ros_args

    return split_ros_args(args)[0]


@functools.cache
def help_text(module: str, subcommand: str | None) -> str:
    argv = [sys.executable, "-m", module] + ([subcommand] if subcommand else []) + ["--help"]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, f"{' '.join(argv[2:])} exits {result.returncode}: {result.stderr[-2000:]}"
    return result.stdout


def subcommand_of(module: str, args: list[str]) -> str | None:
    """The subcommand ``args`` name when the tool has subcommands ({a,b} in its usage)."""
    usage = help_text(module, None).split("\n\n")[0]
    choices = re.search(r"\{([\w,-]+)\}\s*\.\.\.", usage)
    if choices and args and args[0] in choices.group(1).split(","):
        return args[0]
    return None


def project_commands() -> list[tuple[str, str, list[str]]]:
    return [(doc, *inv) for doc, tokens in all_commands() if (inv := project_invocation(tokens))]


def test_the_readme_uses_the_two_make_targets_and_they_exist():
    makefile = (ROOT / "Makefile").read_text()
    used = {tokens[1] for _doc, tokens in all_commands() if tokens[0] == "make"}
    assert {"demo", "test"} <= used
    for target in used:
        assert re.search(rf"^{target}:", makefile, re.M), f"make {target}: no such target"


def test_the_docs_use_project_tools():
    used = {module for _doc, module, _args in project_commands()}
    assert {"vtt_ros.nodes.stack", "vtt_ros.harness.play", "vtt_ros.harness.cli", "vtt_ros.train_cli"} <= used


@pytest.mark.parametrize("doc,module,args", project_commands(),
                         ids=lambda v: v if isinstance(v, str) else None)
def test_each_command_line_is_accepted(doc, module, args):
    own = split_ros(args) if module == "vtt_ros.nodes.stack" else args
    sub = subcommand_of(module, own)
    text = help_text(module, sub)
    known = set(FLAG.findall(text))
    for flag in FLAG.findall(" ".join(own)):
        assert flag in known, f"{doc}: {module} {sub or ''} has no option {flag}"
    parser_factory = getattr(importlib.import_module(module), "build_parser", None)
    if parser_factory is not None:  # the whole command line parses (required options, types, choices)
        try:
            parser_factory().parse_args(own)
        except SystemExit as exit_:
            pytest.fail(f"{doc}: '{module} {' '.join(args)}' is refused by its parser (exit {exit_.code})")


def test_inline_commands_use_real_options():
    """`vtt-... --flag` spans in the running text name options the tool has."""
    for path in DOCS:
        for span in re.findall(r"`([^`\n]+)`", path.read_text()):
            tokens = span.split()
            if not tokens or tokens[0] not in SCRIPTS:
                continue
            own = split_ros(tokens[1:]) if tokens[0] == "vtt-stack" else tokens[1:]
            module = SCRIPTS[tokens[0]]
            known = set(FLAG.findall(help_text(module, subcommand_of(module, own))))
            for flag in FLAG.findall(" ".join(own)):
                assert flag in known, f"{path.name}: `{span}`: {tokens[0]} has no option {flag}"


def test_python_examples_compile_and_name_real_topics_and_parameters():
    from vtt_ros.nodes import planner_node

    names = {t.name for t in (*topics.LOG_INPUTS, *topics.GRIDS, topics.BEV, topics.BEV_STATES, topics.BEV_RGB,
                              topics.TRAJECTORY, topics.DIAGNOSTICS_TOPIC, topics.CMD_TWIST, topics.ACTUATION,
                              topics.PREDICTED_PATH)}
    blocks = code_blocks(ROOT / "README.md", ("python",))
    assert len(blocks) >= 2
    for block in blocks:
        tree = ast.parse(block)
        compile(tree, "README.md", "exec")
        strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)]
        for text in strings:
            if text.startswith("/planner_node/"):
                continue  # a service of the node
            if text.startswith("/"):
                assert text in names, f"README example subscribes {text}, not a topic of vtt_ros/topics.py"
        for call in ast.walk(tree):
            if isinstance(call, ast.keyword) and call.arg == "name" and isinstance(call.value, ast.Constant):
                assert call.value.value in planner_node.PARAMETERS, f"planner_node has no {call.value.value}"


def test_the_topic_table_covers_every_topic():
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Topics"):readme.index("## Parameters")]
    listed = set(re.findall(r"^\| `(/[\w/]+)`", table, re.M))
    everything = [v for v in vars(topics).values() if isinstance(v, topics.Topic)] + list(topics.COST_MAPS)
    for topic in everything:
        if topic in topics.COST_MAPS[1:]:
            assert f"`{topics.COST_MAPS[0].name}` … `_{topics.NUM_COST_MAPS - 1}`" in table
            continue
        assert topic.name in listed, f"{topic.name} is missing from the README's topic table"
