"""torch Dataset over the sample cache: inputs + every training target the losses need (ROS-free)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from vtt_ros.model.config import ModelConfig
from vtt_ros.model.targets import cost_targets, path_targets
from vtt_ros.train.cache import cache_input_names, load_split, read_index


def unpack_occupancy(packed: np.ndarray, width_px: int) -> np.ndarray:
    """Bit-packed ``[..., ceil(W/8)]`` -> uint8 0/1 ``[..., W]``."""
    return np.unpackbits(packed, axis=-1)[..., :width_px]


def columns_by_name(have: list[str], want: list[str], what: str, where: Path | str) -> list[int] | None:
    """Indices of the columns ``want`` in ``have`` (None when they agree: nothing to pick); ValueError when one
    is missing."""
    if list(have) == list(want):
        return None
    missing = [name for name in want if name not in have]
    if missing:
        raise ValueError(f"the cache in {where} has no {what} {missing} (it holds {list(have)}): rebuild it for "
                         "this model's inputs (vtt-train does, into another cache_dir)")
    return [have.index(name) for name in want]


def pick_by_name(values: np.ndarray, have: list[str], want: list[str], what: str, where: Path | str) -> np.ndarray:
    """``values[:, i]`` for the columns ``want`` of ``have`` (``values`` itself when they agree)."""
    columns = columns_by_name(have, want, what, where)
    return values if columns is None else values[:, columns]


class SampleDataset(Dataset):
    """One split of the cache, memory-mapped (``load_split``): BEV images and future occupancy stay in the page
    cache and are read per sample. The small targets (waypoints, controls, grid path) are built once at load
    time; the cost-map targets (``[T, hc, wc]`` float32, as large as the BEV) per sample, when read.

    The model's inputs are picked by name from the cache's (``cfg.input_names``; a cache built with more channels
    or states serves a model that reads fewer): BEV channels per sample, so that nothing is copied at load."""

    def __init__(self, cache_dir: Path, split: str, cfg: ModelConfig, limit: int | None = None) -> None:
        data = load_split(Path(cache_dir), split)
        if limit is not None:
            data = {k: v[:limit] for k, v in data.items()}
        self.cfg = cfg
        channels, state_names = cache_input_names(read_index(Path(cache_dir)) or {})
        self._channels = (columns_by_name(channels, cfg.bev.channel_names, "BEV channel(s)", cache_dir)
                          if channels and len(channels) == data["bev"].shape[1] else None)
        self._bev = data["bev"]
        expected = (cfg.in_channels, cfg.bev_height_px, cfg.bev_width_px)
        shape = (len(self._channels) if self._channels is not None else self._bev.shape[1], *self._bev.shape[2:])
        if shape != expected:
            raise ValueError(f"cached BEV {shape} does not match the model's input {expected}")
        states = pick_by_name(np.asarray(data["states"]), state_names, list(cfg.state_names), "state(s)", cache_dir)
        self.states = np.array(states, dtype=np.float32)  # a small, writable copy
        self.future_occ = data["future_occ"]
        self.perturbed = np.asarray(data["perturbed"]) if "perturbed" in data else np.zeros(len(self._bev), bool)
        futures = np.asarray(data["future"], dtype=np.float32)
        targets = [path_targets(f, float(s[0]), cfg) for f, s in zip(futures, self.states, strict=True)]
        self.targets = {key: np.stack([t[key] for t in targets]) for key in targets[0]} if targets else {}

    def __len__(self) -> int:
        return len(self._bev)

    def bev(self, index: int | np.ndarray) -> np.ndarray:
        """uint8 BEV of sample(s) ``index`` with the model's channels: ``[C, H, W]`` or ``[N, C, H, W]``."""
        images = self._bev[index]
        if self._channels is not None:
            images = images[..., self._channels, :, :]
        # a copy unless indexing made one: a view into the read-only map cannot back a torch tensor
        return images if images.flags.writeable and images.flags.c_contiguous else np.array(images)

    def cost_targets(self, index: int | np.ndarray) -> np.ndarray:
        """float32 expert-footprint targets of sample(s) ``index``: ``[T, hc, wc]`` or ``[N, T, hc, wc]``."""
        one = np.ndim(index) == 0
        waypoints = self.targets["expert_waypoints"][[index] if one else index]
        maps = np.stack([cost_targets(w, self.cfg) for w in waypoints])
        return maps[0] if one else maps

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        item = {"bev": torch.from_numpy(self.bev(i)), "states": torch.from_numpy(self.states[i]),
                "future_obstacles": torch.from_numpy(unpack_occupancy(self.future_occ[i], self.cfg.bev_width_px)),
                "cost_targets": torch.from_numpy(self.cost_targets(i))}
        for key, values in self.targets.items():
            item[key] = torch.from_numpy(values[i])
        return item

