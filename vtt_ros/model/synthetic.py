"""Synthetic training batches for tests, smoke runs and benchmarks (numpy, no simulator, no ROS).

Each sample: the expert drives a constant-curvature, constant-accel arc from (0, 0, 0, v0); the drivable area is
a corridor of +- ``road_half_width_m`` around that arc (extended to 80 m), the goal is a block on the corridor
``goal_ahead_m`` along it, one parked obstacle sits beside the corridor. The BEV follows the rasterizer's channel
layout of ``ModelConfig`` (uint8, 255 = set) and the targets come from ``targets.build_targets``.
"""

from __future__ import annotations

import numpy as np
import torch

from vtt_ros.geometry import pixel_to_ego
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.targets import build_targets


def _arc(speed0_mps: float, accel_mps2: float, curvature_1pm: float, dt_s: float, steps: int) -> np.ndarray:
    """``[steps, 4]`` bicycle rollout with constant controls (numpy twin of ``bicycle.rollout``)."""
    x = y = yaw = 0.0
    v = speed0_mps
    out = []
    for _ in range(steps):
        x, y = x + v * np.cos(yaw) * dt_s, y + v * np.sin(yaw) * dt_s
        yaw, v = yaw + v * curvature_1pm * dt_s, max(v + accel_mps2 * dt_s, 0.0)
        out.append((x, y, yaw, v))
    return np.asarray(out, dtype=np.float64)


def _pixel_centres_m(cfg: ModelConfig) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.arange(cfg.bev_height_px), np.arange(cfg.bev_width_px)
    x = pixel_to_ego(np.column_stack([np.zeros(rows.size), rows]), cfg)[:, 0]  # x depends on the row only
    y = pixel_to_ego(np.column_stack([cols, np.zeros(cols.size)]), cfg)[:, 1]  # y on the column only
    return np.broadcast_to(x[:, None], (rows.size, cols.size)), np.broadcast_to(y[None, :], (rows.size, cols.size))


def _near(points_xy: np.ndarray, px: np.ndarray, py: np.ndarray, radius_m: float) -> np.ndarray:
    near = np.zeros(px.shape, dtype=bool)
    for x, y in points_xy:
        near |= (px - x) ** 2 + (py - y) ** 2 <= radius_m ** 2
    return near


def synthetic_sample(cfg: ModelConfig, rng: np.random.Generator, road_half_width_m: float = 6.0,
                     goal_ahead_m: float = 55.0) -> dict[str, np.ndarray]:
    """One sample: ``bev`` uint8 ``[C, H, W]``, ``states`` float32 ``[S]`` and the ``build_targets`` entries."""
    speed0 = float(rng.uniform(3.0, 12.0))
    accel = float(rng.uniform(-0.5, 0.5))
    curvature = float(rng.uniform(-0.015, 0.015))
    expert = _arc(speed0, accel, curvature, cfg.dt_s, cfg.num_waypoints)
    centre_line = _arc(10.0, 0.0, curvature, 0.25, 40)[:, :2]  # 100 m of the same arc, 2.5 m spacing
    centre_line = np.concatenate([[[-30.0, 0.0], [-15.0, 0.0], [0.0, 0.0]], centre_line])
    px, py = _pixel_centres_m(cfg)
    bev = np.zeros((cfg.in_channels, cfg.bev_height_px, cfg.bev_width_px), dtype=np.uint8)
    drivable = _near(centre_line, px, py, road_half_width_m)
    bev[cfg.drivable_channel][drivable] = 255
    goal_index = int(np.argmin(np.abs(np.hypot(centre_line[:, 0], centre_line[:, 1]) - goal_ahead_m)))
    bev[cfg.goal_channel][_near(centre_line[goal_index:goal_index + 1], px, py, 4.0)] = 255
    side = 1.0 if rng.random() < 0.5 else -1.0
    obstacle_xy = np.array([[float(rng.uniform(10.0, 40.0)), side * (road_half_width_m + 3.0)]])
    bev[cfg.obstacle_channel][_near(obstacle_xy, px, py, 1.5)] = 255
    states = np.zeros(cfg.state_dim, dtype=np.float32)
    states[0] = speed0
    if cfg.state_dim >= 7:
        states[1] = speed0 * curvature  # yaw rate
        states[3] = 1.0  # green light
        states[6] = 60.0  # no stop line in range
    return {"bev": bev, "states": states, **build_targets(expert.astype(np.float32), speed0, cfg)}


def synthetic_batch(cfg: ModelConfig, batch_size: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """A stacked batch of ``synthetic_sample`` as tensors (keys: ``bev``, ``states`` + ``compute_losses`` keys)."""
    rng = np.random.default_rng(seed)
    samples = [synthetic_sample(cfg, rng) for _ in range(batch_size)]
    return {key: torch.as_tensor(np.stack([s[key] for s in samples])) for key in samples[0]}
