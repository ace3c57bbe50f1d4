"""Comfort of a closed-loop episode: longitudinal acceleration / jerk, lateral acceleration, yaw rate (ROS-free)."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from vtt_ros.metrics.episode import ClosedLoopConfig, Track


def calculate_comfort(track: Track, end: int, cfg: ClosedLoopConfig) -> dict[str, Any]:
    """Maxima of |a_lon|, |jerk_lon|, |a_lat| = v * yaw rate, |yaw rate| from the poses up to step ``end``.

    The speed is the rear axle's path speed (sign from the heading), so heading noise does not leak into it. The
    velocity comes from a cubic, its derivatives and the yaw rate from a quadratic Savitzky-Golay fit over
    ``comfort_window_steps`` samples (as nuPlan): exact for constant jerk, also at the ends. The step is taken as
    uniform (the median step).
    """
    names = ("max_abs_lon_accel_mps2", "max_abs_lon_jerk_mps3", "max_abs_lat_accel_mps2", "max_abs_yaw_rate_radps")
    if end < 2:
        return {**dict.fromkeys(names, 0.0), "comfortable": True}
    t, xy, yaw = track.t_s[:end + 1], track.xy[:end + 1], track.yaw[:end + 1]
    window = min(cfg.comfort_window_steps | 1, len(t) if len(t) % 2 else len(t) - 1)
    dt_s = float(np.median(np.diff(t)))

    def derivative(values: np.ndarray, order: int, poly: int) -> np.ndarray:
        return savgol_filter(values, window, min(poly, window - 1), deriv=order, delta=dt_s, mode="interp")

    vx, vy = derivative(xy[:, 0], 1, 3), derivative(xy[:, 1], 1, 3)
    forward = np.where(vx * np.cos(yaw) + vy * np.sin(yaw) >= 0, 1.0, -1.0)  # speed is signed by the heading
    v_lon = forward * np.hypot(vx, vy)
    a_lon, jerk = derivative(v_lon, 1, 2), derivative(v_lon, 2, 2)
    yaw_rate = derivative(yaw, 1, 2)
    a_lat = v_lon * yaw_rate
    comfortable = bool(a_lon.max() <= cfg.max_lon_accel_mps2 and a_lon.min() >= cfg.min_lon_accel_mps2
                       and np.abs(a_lat).max() <= cfg.max_abs_lat_accel_mps2
                       and np.abs(jerk).max() <= cfg.max_abs_lon_jerk_mps3
                       and np.abs(yaw_rate).max() <= cfg.max_abs_yaw_rate_radps)
    values = (np.abs(a_lon).max(), np.abs(jerk).max(), np.abs(a_lat).max(), np.abs(yaw_rate).max())
    return {**{n: float(v) for n, v in zip(names, values, strict=True)}, "comfortable": comfortable}
