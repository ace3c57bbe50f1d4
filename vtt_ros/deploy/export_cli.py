"""vtt-export: checkpoint -> ONNX (the whole planner in one graph), parity-checked against torch; optional int8.

    vtt-export --checkpoint vtt_ros/resources/vtt_default.pt --out out/vtt.onnx [--int8 out/vtt_int8.onnx]

Prints a JSON report (file sizes, max abs error per output against torch); exit code 1 when the parity check
fails. The command line only (argparse, nothing heavy: --help stays fast); the work is vtt_ros.deploy.export.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vtt_ros.cli_format import HelpFormatter
from vtt_ros.deploy import DEFAULT_OPSET  # the package's __init__ is light: no torch, no onnx


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of vtt-export (imports nothing beyond argparse)."""
    parser = argparse.ArgumentParser(prog="vtt-export", description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="vtt_ros checkpoint (default: the shipped vtt_ros/resources/vtt_default.pt)")
    parser.add_argument("--out", type=Path, required=True, help="fp32 ONNX file to write")
    parser.add_argument("--opset", type=int, default=DEFAULT_OPSET,
                        help="ONNX opset of the exported graph (17: LayerNormalization is a native op)")
    parser.add_argument("--check-frames", type=int, default=4, help="synthetic frames for the parity check")
    parser.add_argument("--int8", type=Path, default=None, help="also write an int8 model here")
    parser.add_argument("--quant", choices=("dynamic", "static"), default="dynamic",
                        help="int8 quantisation: dynamic (activations scaled per run; what planner_node's int8 "
                             "runtime uses) or static (calibrated activation ranges)")
    parser.add_argument("--calibration-cache", type=Path, default=None,
                        help="sample cache (vtt-dataset build) whose 'train' split calibrates static int8; "
                             "default: synthetic frames")
    parser.add_argument("--calibration-frames", type=int, default=64, help="frames that calibrate static int8")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of vtt-export: parse, then export (vtt_ros.deploy.export.run)."""
    args = build_parser().parse_args(argv)
    from vtt_ros.deploy.export import run

    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
