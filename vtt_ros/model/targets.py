"""Training targets from an expert future trajectory in the ego frame (numpy, ROS-free, per sample).

The expert future is ``[T, 4]`` (x_m, y_m, yaw_rad, v_mps) at t = dt, 2 dt, ..., T dt in the ego frame of the
current sample (REP 103, rear axle; the current pose is (0, 0, 0) with speed ``speed0_mps``).

- ``grid_path``: the expert's cell sequence on the VI grid as (cell, action) pairs for the policy NLL.
- ``footprint_targets``: the expert's future vehicle box per step on the cost-map grid (focal-loss target).
- ``expert_controls``: (accel, curvature) that reproduce the expert's states under ``bicycle.rollout``.
- ``path_targets`` / ``cost_targets``: the small entries / the cost maps.
- ``build_targets``: all of the above as the batch entries ``compute_losses`` expects (one sample, no batch axis).
"""

from __future__ import annotations

import numpy as np

from vtt_ros.geometry import wrap_angle
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.grid import STAY_ACTION, GridGeometry, action_of


def _densify(polyline: np.ndarray, step_m: float) -> np.ndarray:
    """``[N, 2]`` -> points at most ``step_m`` apart along the same polyline (vertices kept)."""
    pieces = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step_m)))
        pieces.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(pieces)


def grid_path(expert_xy_m: np.ndarray, grid: GridGeometry, horizon: int,
              stopped: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Expert grid path from the ego cell, as the K (cell, action) pairs of the time-varying policy.

    The polyline (0, 0) -> waypoints is sampled every quarter cell into a chain of 8-connected cells (repeats
    dropped), then walked with the longest neighbour jumps (a staircase becomes diagonal moves);
    the path stops where the polyline leaves the grid and is truncated to ``horizon`` actions. With ``stopped``
    (the expert ends at rest) one STAY action marks where its path ends. Remaining steps are invalid (the
    expert's 6 s do not say where it would go next).

    Returns cells long ``[K, 2]`` (row, col where action k is taken), actions long ``[K]``, valid bool ``[K]``.
    """
    expert_xy_m = np.asarray(expert_xy_m, dtype=np.float64)
    assert expert_xy_m.ndim == 2 and expert_xy_m.shape[1] == 2, expert_xy_m.shape
    cells = np.zeros((horizon, 2), dtype=np.int64)
    actions = np.full(horizon, STAY_ACTION, dtype=np.int64)
    valid = np.zeros(horizon, dtype=bool)
    dense = _densify(np.concatenate([np.zeros((1, 2)), expert_xy_m]), grid.cell_m / 4.0)
    rows, cols = grid.ego_to_cell(dense[:, 0], dense[:, 1])
    inside = grid.inside(rows, cols)
    # cell chain of the dense samples, 8-connected (fill gaps, drop repeats)
    chain = [grid.ego_cell]
    for row, col, ok in zip(rows.tolist(), cols.tolist(), inside.tolist(), strict=True):
        if not ok:
            break
        while chain[-1] != (row, col):
            last = chain[-1]
            chain.append((last[0] + int(np.sign(row - last[0])), last[1] + int(np.sign(col - last[1]))))
    # king moves: from each cell jump to the farthest following chain cell that is still a neighbour, so a
    # staircase (up, left, up, left) becomes diagonals
    current, i, k = chain[0], 0, 0
    while i < len(chain) - 1 and k < horizon:
        j = i + 1
        while j + 1 < len(chain) and max(abs(chain[j + 1][0] - current[0]), abs(chain[j + 1][1] - current[1])) <= 1:
            j += 1
        nxt = chain[j]
        cells[k], actions[k], valid[k] = current, action_of(nxt[0] - current[0], nxt[1] - current[1]), True
        current, i, k = nxt, j, k + 1
    if stopped and k < horizon:
        cells[k], actions[k], valid[k] = current, STAY_ACTION, True
        k += 1
    cells[k:] = current
    return cells, actions, valid


def footprint_targets(expert_waypoints: np.ndarray, grid: GridGeometry, length_m: float, width_m: float,
                      rear_overhang_m: float, supersample: int = 3) -> np.ndarray:
    """float32 ``[T, H, W]``: 1 where the expert's box at step t covers any of ``supersample^2`` sample points of
    a cell (and always the cell holding the box centre), else 0.

    Only the cells within the box's circumscribed circle (plus one cell) are tested: the same points and the same
    arithmetic as testing every cell, at a fraction of the cost (the whole grid took 15 ms a sample, the cost of
    building a large training set's targets)."""
    expert_waypoints = np.asarray(expert_waypoints, dtype=np.float64)
    assert expert_waypoints.ndim == 2 and expert_waypoints.shape[1] >= 3, expert_waypoints.shape
    n_steps = expert_waypoints.shape[0]
    # sample points: sub-cell offsets in cell units, centred in each cell
    offsets = (np.arange(supersample) + 0.5) / supersample
    sub_rows = (np.arange(grid.height)[:, None] + offsets[None]).reshape(-1)  # fractional grid rows
    sub_cols = (np.arange(grid.width)[:, None] + offsets[None]).reshape(-1)
    x_m = (grid.ego_row + 0.5 - sub_rows * grid.stride_px) * grid.resolution_m  # [H * s]
    y_m = (grid.ego_col + 0.5 - sub_cols * grid.stride_px) * grid.resolution_m  # [W * s]
    x, y, yaw = expert_waypoints[:, 0], expert_waypoints[:, 1], expert_waypoints[:, 2]
    centre = length_m / 2.0 - rear_overhang_m
    cx, cy = x + centre * np.cos(yaw), y + centre * np.sin(yaw)
    covered = np.zeros((n_steps, grid.height, grid.width), dtype=bool)
    cell_m = grid.stride_px * grid.resolution_m
    reach_cells = np.hypot(length_m, width_m) / 2.0 / cell_m + 1.0
    centre_rows = (grid.ego_row + 0.5 - cx / grid.resolution_m) / grid.stride_px  # fractional, [T]
    centre_cols = (grid.ego_col + 0.5 - cy / grid.resolution_m) / grid.stride_px
    for t in range(n_steps):
        r0, r1 = (int(np.clip(np.floor(centre_rows[t] + d * reach_cells), 0, grid.height)) for d in (-1, 1))
        c0, c1 = (int(np.clip(np.floor(centre_cols[t] + d * reach_cells), 0, grid.width)) for d in (-1, 1))
        r1, c1 = min(r1 + 1, grid.height), min(c1 + 1, grid.width)
        if r0 >= r1 or c0 >= c1:
            continue  # the box is off the grid
        cos, sin = np.cos(yaw[t]), np.sin(yaw[t])
        dx = x_m[r0 * supersample:r1 * supersample, None] - cx[t]
        dy = y_m[None, c0 * supersample:c1 * supersample] - cy[t]
        lon, lat = dx * cos + dy * sin, dy * cos - dx * sin
        inside = (np.abs(lon) <= length_m / 2.0) & (np.abs(lat) <= width_m / 2.0)
        covered[t, r0:r1, c0:c1] = inside.reshape(r1 - r0, supersample, c1 - c0, supersample).any(axis=(1, 3))
    rows, cols = grid.ego_to_cell(cx, cy)
    for t in np.flatnonzero(grid.inside(rows, cols)):
        covered[t, rows[t], cols[t]] = True
    return covered.astype(np.float32)


def expert_controls(expert_waypoints: np.ndarray, speed0_mps: float, dt_s: float, max_accel_mps2: float,
                    max_curvature_1pm: float, min_speed_mps: float = 0.5) -> np.ndarray:
    """float32 ``[T, 2]`` (accel_mps2, curvature_1pm), inverse of ``bicycle.rollout`` on the speeds and yaws:
    a_t = (v_{t+1} - v_t) / dt, kappa_t = wrap(yaw_{t+1} - yaw_t) / (v_t dt) (0 below ``min_speed_mps``),
    with v_0 = speed0, yaw_0 = 0; clipped to the bounds."""
    expert_waypoints = np.asarray(expert_waypoints, dtype=np.float64)
    assert expert_waypoints.ndim == 2 and expert_waypoints.shape[1] == 4, expert_waypoints.shape
    speeds = np.concatenate([[float(speed0_mps)], expert_waypoints[:, 3]])
    yaws = np.concatenate([[0.0], expert_waypoints[:, 2]])
    accel = np.diff(speeds) / dt_s
    dyaw = wrap_angle(np.diff(yaws))
    v_prev = speeds[:-1]
    curvature = np.where(v_prev >= min_speed_mps, dyaw / (np.maximum(v_prev, min_speed_mps) * dt_s), 0.0)
    return np.stack([np.clip(accel, -max_accel_mps2, max_accel_mps2),
                     np.clip(curvature, -max_curvature_1pm, max_curvature_1pm)], axis=-1).astype(np.float32)


def path_targets(expert_waypoints: np.ndarray, speed0_mps: float, cfg: ModelConfig,
                 stop_speed_mps: float = 0.5) -> dict[str, np.ndarray]:
    """The small per-sample targets: ``expert_waypoints [T, 4]``, ``expert_controls [T, 2]``, ``grid_cells
    [K, 2]``, ``grid_actions [K]``, ``grid_valid [K]``. The grid path ends with STAY when the expert's last speed
    is below ``stop_speed_mps``."""
    expert_waypoints = np.asarray(expert_waypoints, dtype=np.float32)
    assert expert_waypoints.shape == (cfg.num_waypoints, 4), expert_waypoints.shape
    cells, actions, valid = grid_path(expert_waypoints[:, :2], cfg.vi_grid, cfg.vi_horizon,
                                      stopped=bool(expert_waypoints[-1, 3] < stop_speed_mps))
    return {
        "expert_waypoints": expert_waypoints,
        "expert_controls": expert_controls(expert_waypoints, speed0_mps, cfg.dt_s, cfg.max_accel_mps2,
                                           cfg.max_curvature_1pm),
        "grid_cells": cells,
        "grid_actions": actions,
        "grid_valid": valid,
    }


def cost_targets(expert_waypoints: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """float32 ``[T, hc, wc]``: the expert's future footprint on the cost-map grid (the focal-loss target)."""
    return footprint_targets(expert_waypoints, cfg.cost_grid, cfg.vehicle_length_m, cfg.vehicle_width_m,
                             cfg.rear_overhang_m)


def build_targets(expert_waypoints: np.ndarray, speed0_mps: float, cfg: ModelConfig,
                  stop_speed_mps: float = 0.5) -> dict[str, np.ndarray]:
    """Per-sample target entries of a training batch (stack them along a new axis 0 to batch): those of
    ``path_targets`` plus ``cost_targets [T, hc, wc]``."""
    targets = path_targets(expert_waypoints, speed0_mps, cfg, stop_speed_mps)
    targets["cost_targets"] = cost_targets(targets["expert_waypoints"], cfg)
    return targets
