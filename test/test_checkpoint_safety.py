"""Checkpoints load without executing code: a pickle that carries code is refused and the code never runs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from vtt_ros.train.checkpoint import DEFAULT_CHECKPOINT, FORMAT, CheckpointError, read_checkpoint


class _Payload:
    """Unpickling this calls os.system: what a crafted checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_that_carries_code_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "code_ran"
    crafted = tmp_path / "crafted.pt"
    torch.save({"format": FORMAT, "model_config": {}, "bev_config": {}, "state_dict": {},
                "extra": _Payload(marker)}, crafted)
    with pytest.raises(CheckpointError, match="refused to load"):
        read_checkpoint(crafted)
    assert not marker.exists()


def test_the_shipped_checkpoint_and_plain_data_still_load(tmp_path):
    payload = read_checkpoint(DEFAULT_CHECKPOINT)
    assert payload["format"] == FORMAT and payload["state_dict"]
    plain = tmp_path / "plain.pt"
    torch.save({"format": FORMAT, "state_dict": {"w": torch.zeros(2)}, "history": [{"loss": 1.5}], "epoch": 3},
               plain)
    assert read_checkpoint(plain)["history"] == [{"loss": 1.5}]


def test_a_corrupt_file_is_a_clear_error(tmp_path):
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        read_checkpoint(broken)
