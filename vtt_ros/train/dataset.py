"""torch Dataset over the sample cache: inputs + every training target the losses need (ROS-free)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.targets import build_targets
from vtt_ros.train.cache import load_split


def unpack_occupancy(packed: np.ndarray, width_px: int) -> np.ndarray:
    """Bit-packed ``[..., ceil(W/8)]`` -> uint8 0/1 ``[..., W]``."""
    return np.unpackbits(packed, axis=-1)[..., :width_px]


class SampleDataset(Dataset):
    """One split of the cache. Targets (grid path, controls, cost maps) are built once at load time."""

    def __init__(self, cache_dir: Path, split: str, cfg: ModelConfig, limit: int | None = None) -> None:
        data = load_split(Path(cache_dir), split)
        if limit is not None:
            data = {k: v[:limit] for k, v in data.items()}
        self.cfg = cfg
        self.bev = data["bev"]
        expected = (cfg.in_channels, cfg.bev_height_px, cfg.bev_width_px)
        if tuple(self.bev.shape[1:]) != expected:
            raise ValueError(f"cached BEV {self.bev.shape[1:]} does not match the model's input {expected}")
        self.states = data["states"].astype(np.float32)
        self.future_occ = data["future_occ"]
        self.perturbed = data.get("perturbed", np.zeros(len(self.bev), bool))
        targets = [build_targets(f, float(s[0]), cfg) for f, s in zip(data["future"], self.states, strict=True)]
        self.targets = {key: np.stack([t[key] for t in targets]) for key in targets[0]} if targets else {}

    def __len__(self) -> int:
        return len(self.bev)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        item = {"bev": torch.from_numpy(self.bev[i]), "states": torch.from_numpy(self.states[i]),
                "future_obstacles": torch.from_numpy(unpack_occupancy(self.future_occ[i], self.cfg.bev_width_px))}
        for key, values in self.targets.items():
            item[key] = torch.from_numpy(values[i])
        return item
