"""vtt_ros: ament_python package (colcon / ros2 run) that is also pip-installable (console scripts)."""

import re
from pathlib import Path

from setuptools import Extension, find_packages, setup

PACKAGE = "vtt_ros"
HERE = Path(__file__).parent


EXTRA_MARKER = re.compile(r"""^(?P<req>[^;]+);\s*extra\s*==\s*["'](?P<extra>[\w-]+)["']\s*$""")


def _pins() -> list[str]:
    lines = (HERE / "requirements.txt").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def requirements() -> list[str]:
    """The pins of requirements.txt, without the extras' lines."""
    return [line for line in _pins() if not EXTRA_MARKER.match(line)]


def extras() -> dict[str, list[str]]:
    """extra name -> its pins: the lines of requirements.txt marked ``; extra == "NAME"``."""
    out: dict[str, list[str]] = {}
    for line in _pins():
        if match := EXTRA_MARKER.match(line):
            out.setdefault(match["extra"], []).append(match["req"].strip())
    return out


def _files(folder: str, pattern: str) -> list[str]:
    # data_files wants paths relative to setup.py; colcon may run us from another working directory
    return sorted(str(p.relative_to(HERE)) for p in (HERE / folder).glob(pattern))


# The fused soft-VI kernel (vtt_ros/model/fused_vi.py calls it through ctypes). optional: without a C compiler
# the package still installs and the planner runs the torch implementation of the same maths.
# -fno-wrapv undoes Python's -fwrapv, which keeps the kernel's index arithmetic from vectorising.
SOFT_VI_KERNEL = Extension(f"{PACKAGE}.model._soft_vi_kernel", sources=[f"{PACKAGE}/model/_soft_vi_kernel.c"],
                           extra_compile_args=["-O3", "-fno-wrapv", "-fno-math-errno", "-fno-trapping-math"],
                           optional=True)

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["vtt_ros", "vtt_ros.*", "msg_adapters", "msg_adapters.*"]),
    package_data={PACKAGE: ["resources/*.xml", "resources/*.yaml", "resources/*.pt", "resources/*.md",
                            "resources/*.json", "resources/viz/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/params", _files("params", "*.yaml")),
        (f"share/{PACKAGE}/resources", _files("vtt_ros/resources", "*.xml")),
        (f"share/{PACKAGE}/viz", _files("vtt_ros/resources/viz", "*")),  # RViz2 config, Foxglove layout
    ],
    ext_modules=[SOFT_VI_KERNEL],
    install_requires=requirements(),
    extras_require=extras(),
    python_requires=">=3.10",
    zip_safe=False,  # the soft-VI kernel is a shared library loaded by path
    maintainer="vtt_ros developers",
    maintainer_email="dev@vtt-ros.local",
    description="VTT (value-based trajectory transformer) planning stack for ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bev_node = vtt_ros.nodes.node_help:bev_node",
            "controller_node = vtt_ros.nodes.node_help:controller_node",
            "planner_node = vtt_ros.nodes.node_help:planner_node",
            "vtt-stack = vtt_ros.nodes.stack:main",
            "vtt-replay = vtt_ros.harness.cli:main",
            "vtt-play = vtt_ros.harness.play:main",
            "vtt = vtt_ros.cli:main",
            "vtt-data = vtt_ros.logs.cli:main",
            "vtt-dataset = vtt_ros.logs.dataset:main",
            "vtt-train = vtt_ros.train_cli:main",
            "vtt-export = vtt_ros.deploy.export_cli:main",
            "vtt-dagger = vtt_ros.dagger.cli:main",
        ],
    },
)
