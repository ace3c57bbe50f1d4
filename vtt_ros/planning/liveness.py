"""The planner's side of liveness: when BEV frames stop coming, publish a stop plan instead of silence (ROS-free).

planner_node plans once per BEV frame. When bev_node dies, freezes or is starved, no frame comes and the last
plan would be all the controller has (until its own plan deadline brakes it hard). Instead, once no frame came
for ``frame_deadline_s``, :meth:`FrameWatchdog.check` returns a comfortable stop (``stop_decel_mps2``) along the
last plan's geometry, from where the ego should be now on that plan - every ``stop_period_s`` while the frames
stay away, each one continuing the previous stop (one deceleration profile, not a new stop each time). The next
real plan ends it. A clock that went back (a bag replayed again) resets the watchdog.

Time: "now on the plan" is the plan's stamp plus the node-clock time since it was published, and a stop plan is
stamped the same way, so the stop stays on the stamps' time line (the BEV's) even when that is not the node
clock's.

planner_node wiring (node clock ``now_ns``): after publishing a plan, ``watchdog.planned(result.trajectory,
now_ns)``; from a timer every ``stop_period_s``, ``stop = watchdog.check(now_ns)`` and, when not None, publish
``stop.trajectory`` on /planning/trajectory and ``stop.reason`` in /diagnostics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.geometry import ego_to_world, world_to_ego
from vtt_ros.planning.safety import safe_stop
from vtt_ros.scene import EgoState, Trajectory
from vtt_ros.units import NS_PER_S


@dataclass
class FrameLivenessConfig:
    """Deadline on BEV frames and the stop that replaces the plans while they are missing."""

    frame_deadline_s: float = 0.3  # no frame for this long (3 BEV periods at 10 Hz): publish stop plans, s; 0: off
    stop_period_s: float = 0.1  # one stop plan per this while starved (the BEV rate), s
    stop_decel_mps2: float = 2.0  # the stop's deceleration (SafetyLimits.safe_stop_decel_mps2's default), m/s^2

    def validate(self) -> None:
        if self.frame_deadline_s < 0.0:
            raise ValueError(f"frame_deadline_s must be >= 0 (0: off), got {self.frame_deadline_s}")
        for name in ("stop_period_s", "stop_decel_mps2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass
class StopPlan:
    """A stop to publish: the trajectory (map frame, stamped now) and why, for the log and /diagnostics."""

    trajectory: Trajectory
    reason: str


class FrameWatchdog:
    """``planned`` per published plan, ``check`` per timer tick (see the module docstring)."""

    def __init__(self, config: FrameLivenessConfig | None = None) -> None:
        self.config = config or FrameLivenessConfig()
        self.config.validate()
        self.reset()

    def reset(self) -> None:
        self.last_frame_ns: int | None = None
        self._basis: Trajectory | None = None  # the plan the next stop continues: last real plan or last stop
        self._basis_published_ns = 0  # node clock when the basis went out
        self._last_stop_ns: int | None = None
        self.stop_plans = 0

    def planned(self, trajectory: Trajectory, now_ns: int) -> None:
        """A real plan for a new BEV frame went out at ``now_ns`` (node clock)."""
        self.last_frame_ns, self._basis, self._last_stop_ns = now_ns, trajectory, None
        self._basis_published_ns = now_ns

    def starved_s(self, now_ns: int) -> float | None:
        """Seconds since the last real plan (None before the first)."""
        return None if self.last_frame_ns is None else (now_ns - self.last_frame_ns) / NS_PER_S

    def check(self, now_ns: int) -> StopPlan | None:
        """The stop plan to publish now, or None (frames are coming, nothing planned yet, or not due yet)."""
        starved_s = self.starved_s(now_ns)
        if starved_s is None or self._basis is None or self.config.frame_deadline_s <= 0.0:
            return None
        if starved_s < 0:  # the clock went back: the old plans belong to another timeline
            self.reset()
            return None
        cfg = self.config
        if starved_s <= cfg.frame_deadline_s:
            return None
        if self._last_stop_ns is not None and (now_ns - self._last_stop_ns) / NS_PER_S < cfg.stop_period_s * 0.9:
            return None
        stamp_ns = self._basis.stamp_ns + (now_ns - self._basis_published_ns)
        stop = stop_along(self._basis, stamp_ns, cfg.stop_decel_mps2)
        self._basis, self._last_stop_ns, self._basis_published_ns = stop, now_ns, now_ns
        self.stop_plans += 1
        return StopPlan(stop, f"no BEV frame for {starved_s:.2f} s (deadline {cfg.frame_deadline_s} s): "
                              f"publishing a stop plan")


def state_on(traj: Trajectory, t_rel_s: float) -> EgoState:
    """Where ``traj`` puts the ego ``t_rel_s`` after its stamp (linear between samples; held at the last one).

    The plan's first pose is one step after its stamp: the state at the stamp is extrapolated back from the
    first two samples (speed linearly, position along the first heading at the mean speed)."""
    t0 = float(traj.t_s[0])
    v_start = float(traj.speed_mps[0])
    if len(traj) > 1:
        slope = (traj.speed_mps[1] - traj.speed_mps[0]) / (traj.t_s[1] - traj.t_s[0])
        v_start = max(0.0, float(traj.speed_mps[0] - slope * t0))
    c, s = np.cos(traj.yaw_rad[0]), np.sin(traj.yaw_rad[0])
    start = traj.xy_m[0] - t0 * 0.5 * (v_start + traj.speed_mps[0]) * np.array([c, s])
    t = np.concatenate([[0.0], traj.t_s])
    xy = np.vstack([start, traj.xy_m])
    yaw = np.unwrap(np.concatenate([[traj.yaw_rad[0]], traj.yaw_rad]))
    speed = np.concatenate([[v_start], traj.speed_mps])
    q = float(np.clip(t_rel_s, 0.0, t[-1]))
    k = int(np.clip(np.searchsorted(t, q, side="right") - 1, 0, len(t) - 2))
    v_q = float(np.interp(q, t, speed))
    # the position within the interval by the distance the (linear) speed covers, not linearly in time:
    # exact for a constant deceleration, so a stop continued from itself keeps its stopping point
    full_m = 0.5 * (speed[k] + speed[k + 1]) * (t[k + 1] - t[k])
    part_m = 0.5 * (speed[k] + v_q) * (q - t[k])
    f = part_m / full_m if full_m > 1e-9 else (q - t[k]) / (t[k + 1] - t[k])
    x, y = xy[k] + f * (xy[k + 1] - xy[k])
    return EgoState(traj.stamp_ns + int(t_rel_s * NS_PER_S), float(x), float(y), float(np.interp(q, t, yaw)), v_q)


def stop_along(traj: Trajectory, stamp_ns: int, decel_mps2: float) -> Trajectory:
    """A stop at ``decel_mps2`` from the state ``traj`` gives for ``stamp_ns`` (on ``traj``'s time line), along
    ``traj``'s remaining geometry, sampled like ``traj`` (same count and spacing), stamped ``stamp_ns``, map."""
    ego = state_on(traj, (stamp_ns - traj.stamp_ns) / NS_PER_S)
    ahead_local = world_to_ego(traj.xy_m, ego)
    ahead = ahead_local[:, 0] > 0.0
    path = None
    if ahead.any():
        path = np.column_stack([ahead_local[ahead], traj.yaw_rad[ahead] - ego.yaw_rad, traj.speed_mps[ahead]])
    dt_s = float(traj.t_s[1] - traj.t_s[0]) if len(traj) > 1 else float(traj.t_s[0])
    plan = safe_stop(path, ego.speed_mps, dt_s, len(traj), decel_mps2)
    xy = ego_to_world(plan[:, :2], ego.x_m, ego.y_m, ego.yaw_rad)
    return Trajectory(stamp_ns, dt_s * np.arange(1, len(traj) + 1), xy, plan[:, 2] + ego.yaw_rad, plan[:, 3])
