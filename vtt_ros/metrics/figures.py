"""Evaluation figures (matplotlib, Agg backend, ROS-free): one planning frame, per-scenario DS bars, an episode map.

Every function saves a PNG and returns its path.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

from vtt_ros.bev.config import BevConfig  # noqa: E402
from vtt_ros.bev.render import render_rgb  # noqa: E402
from vtt_ros.geometry import ego_to_pixel  # noqa: E402
from vtt_ros.metrics.closed_loop import ClosedLoopEpisode, EpisodeMetrics  # noqa: E402
from vtt_ros.metrics.report import scenario_rows  # noqa: E402

PLAN_STYLE = {"color": "cyan", "marker": "o", "markersize": 3, "linewidth": 1.5, "label": "plan"}
EXPERT_STYLE = {"color": "orange", "marker": "x", "markersize": 3, "linewidth": 1.5, "label": "expert future"}


@dataclass
class Candidates:
    """The hybrid planner's proposals of one frame, as the frame figure draws them: ``trajectories [P, T, >=2]``
    (ego frame, m), ``total [P]`` scores (0..1), ``winner`` the index of the selected one."""

    trajectories: np.ndarray
    total: np.ndarray
    winner: int


class PlanOutput(Protocol):
    """What ``frame_figure`` draws of a plan: the fields of ``vtt_ros.planning.backends.BackendOutput`` (named
    here, not imported: the metrics sit below the planning layer)."""

    trajectory_ego: np.ndarray
    cost_maps: np.ndarray | None
    route_svf: np.ndarray | None
    grid_stride_px: float
    svf_stride_px: float


def frame_figure(path: Path, raster: np.ndarray, cfg: BevConfig, output: PlanOutput | None = None,
                 expert_ego: np.ndarray | None = None, title: str = "", dpi: int = 100,
                 candidates: Candidates | None = None) -> Path:
    """BEV, max over the cost maps and the route SVF, each with the plan and the expert future; the cost maps
    one by one underneath. With ``candidates`` the BEV panel also shows every hybrid proposal coloured by its
    total score (dark: low, bright: high) and the winner wide.

    Args:
        raster: ``uint8 [C, H, W]`` BEV; output: the backend's plan (``trajectory_ego [T, 4]``), cost maps
        ``[T, h, w]`` and route SVF ``[h', w']`` (either may be None); expert_ego: ``[T, >=2]`` ego-frame
        expert waypoints (m); candidates: ``trajectories [P, T, >=2]`` ego frame (m), ``total [P]``, ``winner``.
    """
    costs = None if output is None else output.cost_maps
    plan = None if output is None else output.trajectory_ego
    n_maps = 0 if costs is None else len(costs)
    fig = plt.figure(figsize=(12, 5.5 if n_maps else 4.5))
    columns = max(n_maps, 3)
    # one narrow extra column holds the thumbnails' colour bar
    grid = fig.add_gridspec(2 if n_maps else 1, columns + 1, height_ratios=[4, 1] if n_maps else [1],
                            width_ratios=[1.0] * columns + [0.08])
    span = max(n_maps, 3) // 3
    top = [fig.add_subplot(grid[0, k * span:(k + 1) * span]) for k in range(3)]
    rgb = render_rgb(raster, cfg)
    top[0].imshow(rgb)
    top[0].set_title("BEV")
    _draw_grid(top[1], None if costs is None else costs.max(axis=0), output.grid_stride_px if output else 1, cfg,
               "cost maps (max over t)", rgb)
    _draw_grid(top[2], None if output is None else output.route_svf, output.svf_stride_px if output else 1, cfg,
               "route SVF", rgb)
    if candidates is not None:
        _draw_candidates(top[0], candidates, cfg)
    for ax in top:
        _draw_paths(ax, plan, expert_ego, cfg)
        ax.set_xlim(-0.5, cfg.width_px - 0.5)
        ax.set_ylim(cfg.height_px - 0.5, -0.5)
        ax.set_xticks([])
        ax.set_yticks([])
    if plan is not None or expert_ego is not None:
        top[0].legend(loc="lower left", fontsize=7)
    thumbnails = []
    for k in range(n_maps):
        ax = fig.add_subplot(grid[1, k])
        image = _draw_grid(ax, costs[k], output.grid_stride_px, cfg, f"{0.5 * (k + 1):g} s", None, fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
        thumbnails.append(ax)
    if thumbnails and image is not None:  # one colour bar for the row: every thumbnail shares the 0..1 scale
        bar = fig.colorbar(image, cax=fig.add_subplot(grid[1, columns]))
        bar.set_label("cost (0..1)", fontsize=7)
        bar.ax.tick_params(labelsize=6)
    if title:
        fig.suptitle(title)
    return _save(fig, path, dpi)


def _draw_grid(ax: Axes, values: np.ndarray | None, stride_px: float, cfg: BevConfig, title: str,
               underlay: np.ndarray | None, fontsize: int = 10) -> object | None:
    """A coarse BEV-layout grid ``[h, w]`` (``stride_px`` BEV pixels per cell) over the BEV extent, on the fixed
    0..1 scale of the cost maps and the SVF (so that colours compare across panels); returns the image."""
    if underlay is not None:
        ax.imshow(underlay, alpha=0.35)
    image = None
    if values is not None:
        h, w = values.shape
        extent = (-0.5, w * stride_px - 0.5, h * stride_px - 0.5, -0.5)
        image = ax.imshow(values, cmap="magma", extent=extent, alpha=0.8 if underlay is not None else 1.0,
                          interpolation="nearest", vmin=0.0, vmax=1.0)
    else:
        ax.text(0.5, 0.5, "n/a", transform=ax.transAxes, ha="center", va="center", color="gray")
    ax.set_title(title, fontsize=fontsize)
    return image


def _draw_candidates(ax: Axes, candidates: Candidates, cfg: BevConfig) -> None:
    """Each proposal a thin line coloured by its total score on 0..1 (viridis), the winner wide in red."""
    colours = plt.get_cmap("viridis")
    trajs = np.asarray(candidates.trajectories)
    for k in np.argsort(candidates.total):  # best drawn last, on top
        if k == candidates.winner:
            continue
        pix = ego_to_pixel(np.vstack([[0.0, 0.0], trajs[k, :, :2]]), cfg)
        ax.plot(pix[:, 0], pix[:, 1], color=colours(float(np.clip(candidates.total[k], 0.0, 1.0))),
                linewidth=0.7, alpha=0.8)
    pix = ego_to_pixel(np.vstack([[0.0, 0.0], trajs[candidates.winner, :, :2]]), cfg)
    ax.plot(pix[:, 0], pix[:, 1], color="red", linewidth=2.5, alpha=0.9,
            label=f"hybrid winner ({len(trajs)} proposals)")


def _draw_paths(ax: Axes, plan: np.ndarray | None, expert: np.ndarray | None, cfg: BevConfig) -> None:
    for traj, style in ((expert, EXPERT_STYLE), (plan, PLAN_STYLE)):
        if traj is not None and len(traj):
            pix = ego_to_pixel(np.vstack([[0.0, 0.0], np.asarray(traj)[:, :2]]), cfg)
            ax.plot(pix[:, 0], pix[:, 1], **style)


def scenario_bars(path: Path, scored: Mapping[str, Mapping[str, Any]], key: str = "driving_score_pct",
                  ylabel: str = "driving score (%)", dpi: int = 100) -> Path:
    """Grouped bars of one summary ``key`` per scenario type (and overall), one colour per planner."""
    header, rows = scenario_rows(scored, key)
    groups = header[1:]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(groups) + 2), 4))
    width = 0.8 / max(len(rows), 1)
    x = np.arange(len(groups))
    for k, row in enumerate(rows):
        values = np.array([np.nan if v is None else v for v in row[1:]], dtype=float)
        ax.bar(x + (k - (len(rows) - 1) / 2) * width, np.nan_to_num(values), width, label=row[0])
    ax.set_xticks(x, [g.replace("_", " ") for g in groups], rotation=20)
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 105 if key.endswith("_pct") else None)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path, dpi)


def episode_figure(path: Path, episode: ClosedLoopEpisode, metrics: EpisodeMetrics | None = None,
                   margin_m: float = 20.0, dpi: int = 100) -> Path:
    """Top view in ``map`` over the route and the driven path: drivable area, lanes, route, the rear-axle path (solid
    up to the end of the route, dotted after), collisions and red lights."""
    xy = np.array([[e.x_m, e.y_m] for e in episode.ego])
    t = np.array([e.stamp_ns for e in episode.ego]) * 1e-9
    t -= t[0]
    end = len(xy) if metrics is None else int(np.searchsorted(t, metrics.end_time_s + 1e-9))
    fig, ax = plt.subplots(figsize=(6, 6))
    for poly in episode.lane_map.drivable_areas:
        ax.add_patch(PolygonPatch(poly.ring, closed=True, color="0.85", zorder=0))
    for lane in episode.lane_map.lanes:
        ax.plot(*lane.centerline.T, color="0.6", linewidth=0.6, zorder=1)
    ax.plot(*episode.route.points.T, color="magenta", linewidth=2, alpha=0.5, label="route", zorder=2)
    ax.plot(*xy[:end].T, color="tab:blue", linewidth=1.5, label="ego (counted)", zorder=3)
    ax.plot(*xy[0], marker="o", markersize=8, color="tab:green", linestyle="none", label="start", zorder=4)
    _direction_arrows(ax, xy[:end])
    if end < len(xy):
        ax.plot(*xy[end - 1:].T, color="tab:blue", linewidth=1, linestyle=":", label="after the end", zorder=3)
    if metrics is not None:
        _mark_events(ax, xy, t, metrics)
        ax.set_title(f"{episode.name}: {metrics.status}, RC {100 * metrics.route_completion:.0f} %")
    both = np.vstack([xy, episode.route.points])
    centre = 0.5 * (both.min(axis=0) + both.max(axis=0))
    half = 0.5 * float(np.max(both.max(axis=0) - both.min(axis=0))) + margin_m  # a square view
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path, dpi)


def _direction_arrows(ax: Axes, xy: np.ndarray, every_m: float = 15.0) -> None:
    """Arrows along the driven path every ``every_m`` of travel, pointing the way it was driven."""
    if len(xy) < 2:
        return
    step = np.hypot(*np.diff(xy, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    picks = [int(np.searchsorted(arc, s)) for s in np.arange(every_m / 2, arc[-1], every_m)]
    picks = [k for k in picks if 0 < k < len(xy) and step[k - 1] > 1e-6]
    if picks:
        base, tip = xy[[k - 1 for k in picks]], xy[picks]
        direction = (tip - base) / np.hypot(*(tip - base).T)[:, None]
        ax.quiver(base[:, 0], base[:, 1], direction[:, 0], direction[:, 1], color="tab:blue", angles="xy",
                  scale_units="xy", scale=0.25, width=0.004, zorder=4)


def _mark_events(ax: Axes, xy: np.ndarray, t: np.ndarray, metrics: EpisodeMetrics) -> None:
    for events, marker, color, label in ((metrics.collision_events, "X", "red", "collision"),
                                         (metrics.red_light_events, "s", "darkred", "red light")):
        if events:
            idx = np.clip(np.searchsorted(t, [e.time_s for e in events]), 0, len(xy) - 1)
            ax.scatter(*xy[idx].T, marker=marker, color=color, s=60, label=label, zorder=4)


def _save(fig: plt.Figure, path: Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format="png")
    plt.close(fig)
    return path
