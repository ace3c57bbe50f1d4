"""The package installs the ROS way (colcon -> install/<pkg>/lib/<pkg>/<exe>, what `ros2 run` executes) and
its params files match the declared parameters."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from ros_helpers import read_params_file

from vtt_ros.nodes.write_params import FILES

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


@pytest.mark.parametrize("name", sorted(FILES))
def test_params_files_match_declared_defaults(name):
    params = read_params_file(ROOT / "params" / name)
    table, _header, overlay = FILES[name]
    defaults = {key: p.default for key, p in table.items()} if overlay is None else overlay
    assert params == defaults
    assert all(type(params[k]) is type(v) for k, v in defaults.items())  # 20.0 stays a double


def test_colcon_build_installs_an_executable_that_ros2_run_would_find(tmp_path):
    src = tmp_path / "ws" / "src" / "vtt_ros"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "out",
                                                             "data", "__pycache__", "*.egg-info", "bags"))
    env = {**os.environ, "PATH": f"{BIN}:{os.environ['PATH']}"}
    build = subprocess.run([str(BIN / "colcon"), "build", "--base-paths", "src"], cwd=tmp_path / "ws", env=env,
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / "ws" / "install" / "vtt_ros"
    for name in ("bev_node", "planner_node", "controller_node"):
        assert os.access(prefix / "lib" / "vtt_ros" / name, os.X_OK), name
    exe = prefix / "lib" / "vtt_ros" / "bev_node"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "vtt_ros").is_file()
    assert (prefix / "share" / "vtt_ros" / "package.xml").is_file()
    assert (prefix / "share" / "vtt_ros" / "params" / "bev.yaml").is_file()
    site = next(prefix.glob("lib/python3*/site-packages"))
    run_env = {**env, "AMENT_PREFIX_PATH": str(prefix), "PYTHONPATH": str(site)}
    # `ros2 run vtt_ros bev_node` = ament_index prefix lookup + lib/<pkg>/<exe>
    found = subprocess.run([sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as g;"
                            "import vtt_ros; print(g('vtt_ros')); print(vtt_ros.__file__)"],
                           env=run_env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    prefix_line, module_line = found.stdout.split()
    assert Path(prefix_line) == prefix and module_line.startswith(str(site))
    helped = subprocess.run([str(exe), "--help"], env=run_env, cwd=tmp_path, capture_output=True, text=True,
                            timeout=60)
    assert helped.returncode == 0 and "bev_node" in helped.stdout, helped.stderr
