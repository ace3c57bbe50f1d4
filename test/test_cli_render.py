"""`vtt render`: the built-in example scene through the real BEV pipeline to PNG + JSON."""

from __future__ import annotations

import json

import cv2

from vtt_ros.cli import main


def test_render_writes_png_and_json(tmp_path):
    assert main(["render", "--out", str(tmp_path), "--preset", "fast"]) == 0
    image = cv2.imread(str(tmp_path / "bev_example_fast.png"))
    assert image is not None and image.shape[1] == 512
    summary = json.loads((tmp_path / "bev_example_fast.json").read_text())
    assert summary["shape"] == [12, 128, 128] and summary["states"]["light_red"] == 1.0
