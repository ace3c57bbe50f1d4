"""BEV raster -> RGB picture for figures and debugging (ROS-free)."""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig

# RGB colours per channel, painted in this order (later ones on top).
_PALETTE = {
    "drivable_area": (55, 55, 60),
    "crosswalks": (120, 120, 40),
    "boundaries": (200, 200, 200),
    "ego": (40, 220, 60),
    "goal": (220, 40, 220),
}


def render_rgb(raster: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """``uint8 [C, H, W]`` raster -> ``uint8 [H, W, 3]`` RGB image (obstacles fade with age, newest brightest)."""
    names = cfg.channel_names
    if raster.shape[0] != len(names):
        raise ValueError(f"raster has {raster.shape[0]} channels, config expects {len(names)}")
    rgb = np.zeros((*raster.shape[1:], 3), dtype=np.uint8)
    for name in ("drivable_area", "crosswalks", "boundaries"):
        rgb[raster[names.index(name)] > 0] = _PALETTE[name]
    lanes = raster[names.index("centerlines")]
    mask = lanes > 0
    rgb[mask] = np.stack([255 - lanes[mask], np.full(mask.sum(), 150), lanes[mask]], axis=1)  # hue by heading
    stops = raster[names.index("stop_lines")]
    rgb[stops > 0] = np.stack([stops[stops > 0], 255 - stops[stops > 0], np.zeros((stops > 0).sum())], axis=1)
    obstacle_names = [n for n in names if n.startswith("obstacles")]
    for age_rank, name in reversed(list(enumerate(obstacle_names))):
        level = int(255 - 170 * age_rank / max(1, len(obstacle_names) - 1))
        rgb[raster[names.index(name)] > 0] = (level // 3, level // 2, level)
    for name in ("ego", "goal"):
        rgb[raster[names.index(name)] > 0] = _PALETTE[name]
    return rgb
