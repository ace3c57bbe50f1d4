"""Open-loop metrics of the paper's Table I, vectorised over samples (ROS-free).

For N samples, T waypoints every ``dt_s``:

- ADE / FDE at 3 s and 6 s: mean / final L2 position error (m) over the waypoints up to that time.
- crash rate at 3 s / 6 s: share of samples whose predicted footprint overlaps another object's future
  occupancy at the same waypoint time, at any waypoint up to that time.
- off-road rate at 3 s / 6 s: share of samples where, at any waypoint up to that time, more than
  ``OFFROAD_FOOTPRINT_SHARE`` of the footprint is outside the drivable area. Footprint points beyond the raster
  are unknown and not counted (at 14 m/s the 6 s waypoint is 84 m ahead, past the fast raster's 72 m).
- SVF diff: mean absolute difference (%) between the predicted cost maps (0..1) and the expert's future
  footprint maps on the same grid.
"""

from __future__ import annotations

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.bev.footprint import footprint_pixels, lookup

OFFROAD_FOOTPRINT_SHARE = 0.25
HORIZONS_S = (3.0, 6.0)


def displacement_errors(pred: np.ndarray, expert: np.ndarray, dt_s: float) -> dict[str, float]:
    """ADE / FDE at each horizon; ``pred`` / ``expert`` ``[N, T, >=2]``."""
    err = np.linalg.norm(pred[..., :2] - expert[..., :2], axis=-1)  # [N, T]
    out = {}
    for horizon in HORIZONS_S:
        k = min(err.shape[1], int(round(horizon / dt_s)))
        out[f"ade_{horizon:g}s_m"] = float(err[:, :k].mean())
        out[f"fde_{horizon:g}s_m"] = float(err[:, k - 1].mean())
    return out


def collision_steps(pred: np.ndarray, future_occ: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """Bool ``[N, T]``: the footprint at waypoint k overlaps the occupancy raster of step k (``[N, T, H, W]``)."""
    pix, inside = footprint_pixels(pred, cfg)
    n, t = pred.shape[:2]
    hits = np.zeros((n, t), dtype=bool)
    for i in range(n):
        for k in range(t):
            hits[i, k] = lookup(future_occ[i, k], pix[i, k], inside[i, k], outside_value=False).any()
    return hits


def offroad_steps(pred: np.ndarray, bev: np.ndarray, cfg: BevConfig) -> np.ndarray:
    """Bool ``[N, T]``: more than OFFROAD_FOOTPRINT_SHARE of the footprint is off the drivable area."""
    pix, inside = footprint_pixels(pred, cfg)
    drivable_channel = cfg.channel_index("drivable_area")
    n, t = pred.shape[:2]
    off = np.zeros((n, t), dtype=bool)
    for i in range(n):
        on_road = lookup(bev[i, drivable_channel], pix[i], inside[i], outside_value=False)  # [T, S]
        off_known = (~on_road & inside[i]).sum(axis=-1)
        known = np.maximum(inside[i].sum(axis=-1), 1)
        off[i] = (off_known / known > OFFROAD_FOOTPRINT_SHARE) & (inside[i].sum(axis=-1) > 0)
    return off


def rate_within(flags: np.ndarray, dt_s: float) -> dict[str, float]:
    """Share of samples with any flagged waypoint up to each horizon (percent)."""
    out = {}
    for horizon in HORIZONS_S:
        k = min(flags.shape[1], int(round(horizon / dt_s)))
        out[f"{horizon:g}s"] = float(flags[:, :k].any(axis=1).mean() * 100.0)
    return out


def svf_diff_percent(cost_maps: np.ndarray, cost_targets: np.ndarray) -> float:
    """Mean |predicted cost map - expert footprint map| in percent, both ``[N, T, h, w]`` in 0..1."""
    return float(np.abs(cost_maps - cost_targets).mean() * 100.0)


def open_loop_metrics(pred: np.ndarray, expert: np.ndarray, bev: np.ndarray, future_occ: np.ndarray,
                      cfg: BevConfig, dt_s: float = 0.5, cost_maps: np.ndarray | None = None,
                      cost_targets: np.ndarray | None = None) -> dict[str, float]:
    """All Table-I columns for N samples.

    Args:
        pred, expert: ``[N, T, 4]`` ego-frame waypoints; bev: ``uint8 [N, C, H, W]``;
        future_occ: ``[N, T, H, W]`` 0/1 other objects at the waypoint times (ego frame of the sample).
    """
    metrics = displacement_errors(pred, expert, dt_s)
    for name, value in rate_within(collision_steps(pred, future_occ, cfg), dt_s).items():
        metrics[f"crash_rate_{name}_pct"] = value
    for name, value in rate_within(offroad_steps(pred, bev, cfg), dt_s).items():
        metrics[f"offroad_rate_{name}_pct"] = value
    if cost_maps is not None and cost_targets is not None:
        metrics["svf_diff_pct"] = svf_diff_percent(cost_maps, cost_targets)
    metrics["samples"] = float(len(pred))
    return metrics
