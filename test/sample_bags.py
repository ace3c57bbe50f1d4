"""The sample bags (bags/) copied with a split of their own: in bags/manifest.json they are all 'test'."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

BAGS = Path(__file__).resolve().parents[1] / "bags"


def split_sample_bags(root: Path, splits: dict[str, str]) -> Path:
    """Copy bags/ to ``root``/bags with each log's split set from ``splits`` (log name -> split); the copy."""
    shutil.copytree(BAGS, root / "bags")
    manifest = json.loads((root / "bags" / "manifest.json").read_text())
    for entry in manifest["logs"]:
        entry["split"] = splits[entry["log"]]
    (root / "bags" / "manifest.json").write_text(json.dumps(manifest))
    return root / "bags"
