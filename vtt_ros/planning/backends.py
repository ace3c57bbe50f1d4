"""Planner backends: anything that maps (BEV, states) to a 6 s ego-frame plan, optionally with cost maps.

The VTT network is one backend (:mod:`vtt_ros.planning.vtt_backend`); the constant-velocity baseline is another,
scored by the same harness.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from vtt_ros.bev.config import BevConfig
from vtt_ros.planning.inputs import check_model_inputs, geometry_fields


@dataclass
class BackendOutput:
    """One plan in the ego frame of the input raster.

    trajectory_ego: ``[T, 4]`` (x m, y m, yaw rad, v m/s) at ``dt_s * (k + 1)``.
    cost_maps: ``[T, h, w]`` in 0..1 on the coarse grid (BEV layout: row 0 ahead), or None.
    route_svf: ``[h, w]`` state-visitation frequency summed over the horizon, or None.
    grid_stride_px: BEV pixels per cost-map cell (the cost-map resolution is ``stride * bev resolution``).
    svf_stride_px: BEV pixels per cell of ``route_svf`` (the value-iteration grid).
    timings_ms: per-stage processing time.
    details: backend facts for /diagnostics (e.g. which soft-VI implementation ran).
    """

    trajectory_ego: np.ndarray
    cost_maps: np.ndarray | None = None
    route_svf: np.ndarray | None = None
    grid_stride_px: float = 1.0
    svf_stride_px: float = 1.0
    timings_ms: dict[str, float] = field(default_factory=dict)
    details: dict[str, str] = field(default_factory=dict)


def check_same_geometry(trained: BevConfig, node: BevConfig, what: str) -> None:
    """Raise ValueError listing every BEV geometry field where a model (``what``) and the node disagree, or
    naming a channel the model reads that the node does not draw (the channels are picked by name, so the node
    may draw more: :mod:`vtt_ros.planning.inputs`)."""
    mine, theirs = geometry_fields(trained), geometry_fields(node)
    diff = {k: (mine[k], theirs[k]) for k in mine if mine[k] != theirs[k]}
    if diff:
        raise ValueError(f"{what} expects another BEV geometry: "
                         + ", ".join(f"{k}: trained {a}, node {b}" for k, (a, b) in diff.items()))
    check_model_inputs(trained, node, what)


class PlannerBackend(Protocol):
    """What planner_node needs from a planner."""

    name: str

    def infer(self, bev: np.ndarray, states: np.ndarray) -> BackendOutput:
        """``bev`` uint8 ``[C, H, W]`` (the model's channels), ``states`` float32 ``[S]`` (the model's states, or a
        STATE_NAMES prefix holding them: :func:`vtt_ros.planning.inputs.select_states`) -> a plan."""
        ...


class ConstantVelocityBackend:
    """Baseline: keep the current speed and heading for the whole horizon."""

    name = "constant_velocity"

    def __init__(self, steps: int = 12, dt_s: float = 0.5) -> None:
        self.steps, self.dt_s = steps, dt_s

    def infer(self, bev: np.ndarray, states: np.ndarray) -> BackendOutput:
        v0 = max(0.0, float(states[0]))
        t = self.dt_s * np.arange(1, self.steps + 1)
        traj = np.stack([v0 * t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, v0)], axis=1)
        return BackendOutput(traj)
