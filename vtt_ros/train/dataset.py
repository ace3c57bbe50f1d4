"""torch Dataset over the sample cache: inputs + every training target the losses need (ROS-free)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.targets import build_targets
from vtt_ros.train.cache import cache_input_names, load_split, read_index


def unpack_occupancy(packed: np.ndarray, width_px: int) -> np.ndarray:
    """Bit-packed ``[..., ceil(W/8)]`` -> uint8 0/1 ``[..., W]``."""
    return np.unpackbits(packed, axis=-1)[..., :width_px]


def pick_by_name(values: np.ndarray, have: list[str], want: list[str], what: str, where: str) -> np.ndarray:
    """``values[:, i]`` for the columns ``want`` of ``have`` (``values`` itself when they agree); ValueError when
    one is missing."""
    if list(have) == list(want):
        return values
    missing = [name for name in want if name not in have]
    if missing:
        raise ValueError(f"the cache in {where} has no {what} {missing} (it holds {list(have)}): rebuild it for "
                         "this model's inputs (vtt-train does, into another cache_dir)")
    return values[:, [have.index(name) for name in want]]


class SampleDataset(Dataset):
    """One split of the cache. Targets (grid path, controls, cost maps) are built once at load time.

    The model's inputs are picked by name from the cache's (``cfg.input_names``; a cache built with more channels
    or states serves a model that reads fewer)."""

    def __init__(self, cache_dir: Path, split: str, cfg: ModelConfig, limit: int | None = None) -> None:
        data = load_split(Path(cache_dir), split)
        if limit is not None:
            data = {k: v[:limit] for k, v in data.items()}
        self.cfg = cfg
        channels, state_names = cache_input_names(read_index(Path(cache_dir)) or {})
        if channels and len(channels) == data["bev"].shape[1]:
            data["bev"] = pick_by_name(data["bev"], channels, cfg.bev.channel_names, "BEV channel(s)", cache_dir)
        data["states"] = pick_by_name(data["states"], state_names, list(cfg.state_names), "state(s)", cache_dir)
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
