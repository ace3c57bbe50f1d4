"""Kinematic bicycle about the rear axle (``base_link``): model, Euler linearisation, RK4 simulator.

State ``z = [x_m, y_m, yaw_rad, speed_mps]`` in ``map``; input ``u = [accel_mps2, steering_rad]`` (front-wheel
angle). Continuous dynamics with wheelbase ``L``::

    x' = v cos(yaw)     y' = v sin(yaw)     yaw' = v tan(steer) / L     v' = accel

Curvature ``kappa = tan(steer) / L`` (1/m), yaw rate ``v * kappa``. ROS-free; the MPC uses the array functions,
log-sim uses :class:`KinematicBicycle.step` on :class:`~vtt_ros.scene.EgoState`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from vtt_ros.scene import EgoState, VehicleGeometry
from vtt_ros.units import NS_PER_S

NX = 4  # x, y, yaw, speed
NU = 2  # accel, steering


def curvature_from_steering(steering_rad: float | np.ndarray, wheelbase_m: float) -> float | np.ndarray:
    """Path curvature (1/m) of a front-wheel angle (rad)."""
    return np.tan(steering_rad) / wheelbase_m


def steering_from_curvature(curvature_1pm: float | np.ndarray, wheelbase_m: float) -> float | np.ndarray:
    """Front-wheel angle (rad) that drives a curvature (1/m)."""
    return np.arctan(np.asarray(curvature_1pm) * wheelbase_m)


def derivatives(states: np.ndarray, inputs: np.ndarray, wheelbase_m: float) -> np.ndarray:
    """Time derivative of the state. ``states [..., 4]``, ``inputs [..., 2]`` -> ``[..., 4]`` (SI units / s)."""
    yaw, v = states[..., 2], states[..., 3]
    accel, steer = inputs[..., 0], inputs[..., 1]
    return np.stack([v * np.cos(yaw), v * np.sin(yaw), v * np.tan(steer) / wheelbase_m, accel], axis=-1)


def euler_step(states: np.ndarray, inputs: np.ndarray, dt_s: float, wheelbase_m: float) -> np.ndarray:
    """Forward-Euler discretisation used by the MPC: ``[..., 4]``, ``[..., 2]`` -> ``[..., 4]``."""
    return states + dt_s * derivatives(states, inputs, wheelbase_m)


def linearize(states: np.ndarray, inputs: np.ndarray, dt_s: float, wheelbase_m: float) -> tuple[np.ndarray,
                                                                                             np.ndarray]:
    """Jacobians of :func:`euler_step` at ``states [K, 4]``, ``inputs [K, 2]``: ``A [K, 4, 4]``, ``B [K, 4, 2]``."""
    k = len(states)
    yaw, v, steer = states[:, 2], states[:, 3], inputs[:, 1]
    A = np.tile(np.eye(NX), (k, 1, 1))
    A[:, 0, 2] = -dt_s * v * np.sin(yaw)
    A[:, 0, 3] = dt_s * np.cos(yaw)
    A[:, 1, 2] = dt_s * v * np.cos(yaw)
    A[:, 1, 3] = dt_s * np.sin(yaw)
    A[:, 2, 3] = dt_s * np.tan(steer) / wheelbase_m
    B = np.zeros((k, NX, NU))
    B[:, 2, 1] = dt_s * v / (wheelbase_m * np.cos(steer) ** 2)
    B[:, 3, 0] = dt_s
    return A, B


def rk4_step(state: np.ndarray, inputs: np.ndarray, dt_s: float, wheelbase_m: float) -> np.ndarray:
    """One RK4 step of the continuous model, inputs held; ``[..., 4]``, ``[..., 2]`` -> ``[..., 4]``."""
    return np.stack(rk4_components(state[..., 0], state[..., 1], state[..., 2], state[..., 3], inputs[..., 0],
                                   inputs[..., 1], dt_s, wheelbase_m), axis=-1)


def rk4_components(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, v: np.ndarray, accel: np.ndarray,
                   steer: np.ndarray, dt_s: float, wheelbase_m: float) -> tuple[np.ndarray, ...]:
    """:func:`rk4_step` on the state's components (m, m, rad, m/s; inputs m/s^2, rad), each ``[...]``:
    (x, y, yaw, v) after ``dt_s``. The same arithmetic as :func:`derivatives` element by element, without
    stacking: loops over many small batches (the hybrid planner's proposal rollout) are bound by numpy's per-call
    cost."""
    def rates(yaw_now: np.ndarray, v_now: np.ndarray) -> tuple[np.ndarray, ...]:
        return v_now * np.cos(yaw_now), v_now * np.sin(yaw_now), v_now * np.tan(steer) / wheelbase_m, accel

    k1 = rates(yaw, v)
    k2 = rates(yaw + 0.5 * dt_s * k1[2], v + 0.5 * dt_s * k1[3])
    k3 = rates(yaw + 0.5 * dt_s * k2[2], v + 0.5 * dt_s * k2[3])
    k4 = rates(yaw + dt_s * k3[2], v + dt_s * k3[3])
    return tuple(z + dt_s / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                 for z, a, b, c, d in zip((x, y, yaw, v), k1, k2, k3, k4, strict=True))


class KinematicBicycle:
    """Simulator of the rear-axle bicycle: forward only (braking stops at 0 m/s), steering clipped to a limit."""

    def __init__(self, geometry: VehicleGeometry | None = None, max_steer_rad: float = 0.6,
                 substep_s: float = 0.01) -> None:
        self.wheelbase_m = (geometry or VehicleGeometry()).wheelbase_m
        self.max_steer_rad = max_steer_rad
        self.substep_s = substep_s

    def step_array(self, state: np.ndarray, accel_mps2: float, steering_rad: float, dt_s: float) -> np.ndarray:
        """Advance ``[x, y, yaw, v]`` by ``dt_s`` with constant inputs (RK4 substeps, speed kept >= 0)."""
        z = np.asarray(state, dtype=np.float64).copy()
        steer = float(np.clip(steering_rad, -self.max_steer_rad, self.max_steer_rad))
        n = max(1, math.ceil(dt_s / self.substep_s - 1e-9))
        h = dt_s / n
        for _ in range(n):
            accel = accel_mps2
            if z[3] <= 0.0 and accel < 0.0:  # stopped: the brake holds, it does not reverse
                accel, z[3] = 0.0, 0.0
            z = rk4_step(z, np.array([accel, steer]), h, self.wheelbase_m)
            z[3] = max(z[3], 0.0)
        return z

    def step(self, state: EgoState, accel_mps2: float, steering_rad: float, dt_s: float) -> EgoState:
        """Advance an EgoState by ``dt_s``; stamp + dt, yaw rate = v * tan(steer) / L at the end."""
        z = self.step_array(ego_to_array(state), accel_mps2, steering_rad, dt_s)
        steer = float(np.clip(steering_rad, -self.max_steer_rad, self.max_steer_rad))
        return replace(state, stamp_ns=state.stamp_ns + int(round(dt_s * NS_PER_S)), x_m=float(z[0]),
                       y_m=float(z[1]), yaw_rad=float(math.remainder(z[2], math.tau)), speed_mps=float(z[3]),
                       yaw_rate_radps=float(z[3] * math.tan(steer) / self.wheelbase_m))


def propagate(ego: EgoState, stamp_ns: int) -> EgoState:
    """Constant speed and yaw rate (an exact arc) from ``ego.stamp_ns`` to ``stamp_ns`` (odometry latency)."""
    dt_s = (stamp_ns - ego.stamp_ns) / NS_PER_S
    turn_rad = ego.yaw_rate_radps * dt_s
    heading = ego.yaw_rad + 0.5 * turn_rad  # the chord of an arc points along the midpoint heading
    chord = ego.speed_mps * dt_s * (math.sin(0.5 * turn_rad) / (0.5 * turn_rad) if abs(turn_rad) > 1e-9 else 1.0)
    return replace(ego, stamp_ns=stamp_ns, x_m=ego.x_m + chord * math.cos(heading),
                   y_m=ego.y_m + chord * math.sin(heading), yaw_rad=ego.yaw_rad + turn_rad)


def ego_to_array(ego: EgoState) -> np.ndarray:
    """EgoState -> ``[x_m, y_m, yaw_rad, speed_mps]``."""
    return np.array([ego.x_m, ego.y_m, ego.yaw_rad, ego.speed_mps], dtype=np.float64)
