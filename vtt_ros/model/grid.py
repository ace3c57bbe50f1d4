"""Coarse grids over the ego-centric BEV and the 9-action grid MDP (ROS-free, numpy + torch).

BEV convention (``vtt_ros.bev.config.BevConfig``): pixel (r, c) centre is at ego-frame
x = (ego_row - r) * resolution_m (forward), y = (ego_col - c) * resolution_m (left). In continuous pixel-edge
coordinates (u, v) (pixel r spans u in [r, r+1)), the ego rear axle sits at (ego_row + 0.5, ego_col + 0.5).

A grid with stride s pixels has cell (i, j) spanning u in [i s, (i+1) s): cell = floor(u / s). Every coarse grid of
the model (tokens, value iteration, cost maps, auxiliary raster) is one ``GridGeometry`` with its own stride.

Actions: index a in 0..8 moves by (drow, dcol) = (a // 3 - 1, a % 3 - 1); a = 4 (STAY_ACTION) is stay / end.
This is the row-major order of a 3x3 kernel, so ``F.unfold`` / ``F.fold`` with a 3x3 kernel implement the
transitions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

NUM_ACTIONS = 9
STAY_ACTION = 4
ACTION_OFFSETS = tuple((a // 3 - 1, a % 3 - 1) for a in range(NUM_ACTIONS))  # (drow, dcol); up = -1 row = ahead


def action_of(drow: int, dcol: int) -> int:
    """Action index of a move by (drow, dcol), each in {-1, 0, 1}."""
    if abs(drow) > 1 or abs(dcol) > 1:
        raise ValueError(f"not a neighbour move: ({drow}, {dcol})")
    return (drow + 1) * 3 + (dcol + 1)


@dataclass(frozen=True)
class GridGeometry:
    """A ``height x width`` grid over the BEV, ``stride_px`` BEV pixels per cell (may be fractional)."""

    height: int
    width: int
    stride_px: float
    resolution_m: float  # of the BEV pixels
    ego_row: int  # BEV ego pixel
    ego_col: int

    @property
    def cell_m(self) -> float:
        return self.stride_px * self.resolution_m

    @property
    def ego_cell(self) -> tuple[int, int]:
        """(row, col) of the cell holding the ego rear axle."""
        row, col = self.ego_to_cell(np.zeros(1), np.zeros(1))
        return int(row[0]), int(col[0])

    def ego_to_fractional(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous grid coordinates (row, col) in cell units (cell (i, j) spans [i, i+1) x [j, j+1))."""
        u = self.ego_row + 0.5 - np.asarray(x_m, dtype=np.float64) / self.resolution_m
        v = self.ego_col + 0.5 - np.asarray(y_m, dtype=np.float64) / self.resolution_m
        return u / self.stride_px, v / self.stride_px

    def ego_to_cell(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integer cell (row, col) of ego-frame points; may be outside the grid (check with ``inside``)."""
        row, col = self.ego_to_fractional(x_m, y_m)
        return np.floor(row).astype(np.int64), np.floor(col).astype(np.int64)

    def inside(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)

    def cell_centres_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Ego-frame (x_m [H], y_m [W]) of the cell centres: x depends on the row only, y on the column only."""
        u = (np.arange(self.height) + 0.5) * self.stride_px
        v = (np.arange(self.width) + 0.5) * self.stride_px
        return (self.ego_row + 0.5 - u) * self.resolution_m, (self.ego_col + 0.5 - v) * self.resolution_m

    def cell_centres_torch(self, device: torch.device | None = None,
                           dtype: torch.dtype = torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
        """Like ``cell_centres_m`` as tensors: x_m [H], y_m [W]."""
        x_m, y_m = self.cell_centres_m()
        return torch.as_tensor(x_m, dtype=dtype, device=device), torch.as_tensor(y_m, dtype=dtype, device=device)
