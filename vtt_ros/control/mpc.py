"""Linear time-varying MPC on the kinematic bicycle, solved with OSQP; ROS-free.

Per cycle the reference (``reference.resample``) gives states ``zr_k`` (k = 0..N) and inputs ``ur_k``
(k = 0..N-1) on the grid ``now + k * dt``. The QP variables are the deviations from it,
``x = [dz_0 .. dz_N (4 each), du_0 .. du_{N-1} (2 each)]`` with ``dz = z - zr``, ``du = u - ur``, and

- dynamics, linearised along the reference (Euler): ``dz_{k+1} = A_k dz_k + B_k du_k + r_k`` with the residual
  ``r_k = f(zr_k, ur_k) - zr_{k+1}``, and ``dz_0 = z_measured - zr_0``;
- boxes ``-max_decel <= accel <= max_accel``, ``|steer| <= max_steer`` (absolute values, so ``l, u`` shift by
  ``ur``), steering rate ``|steer_k - steer_{k-1}| <= max_rate * dt`` (``steer_{-1}`` = last command; the first
  step allows ``max_rate * min(time since it, dt)``);
- cost ``sum_k w_lon e_lon^2 + w_lat e_lat^2 + w_yaw dyaw^2 + w_v dv^2`` (k = 1..N, the last one times
  ``terminal_factor``; ``e_lon, e_lat`` = position error in the reference's heading frame), plus
  ``w_a da^2 + w_steer dsteer^2 + w_rate (steering rate)^2``.

The matrices ``P`` (upper triangle) and ``A`` are built once per horizon length with a fixed sparsity pattern;
each cycle only their values and ``q, l, u`` change through ``OSQP.update(Px=, Ax=, q=, l=, u=)``, and the
previous primal/dual solution, shifted by the elapsed steps, is the warm start. A failed solve reuses the
previous solution shifted to now for up to ``fallback_max_s``, then brakes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import osqp
import scipy.sparse as sp

from vtt_ros.control.bicycle import (
    NU,
    NX,
    curvature_from_steering,
    ego_to_array,
    euler_step,
    linearize,
    propagate,
)
from vtt_ros.control.command import CommandMode, ControlCommand
from vtt_ros.control.reference import NS_PER_S, Reference, resample
from vtt_ros.scene import EgoState, Trajectory

USABLE_STATUSES = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
MAX_PROPAGATION_S = 0.5  # odometry older than this is not extrapolated (the node brakes on stale odometry)
NO_TIME_LIMIT_S = 1e10  # OSQP's own default: it rejects 0
OSQP_RHO = 0.5  # initial ADMM step; 0.5 needed the fewest iterations on the closed-loop tests (default 0.1)
_A_OFFDIAG = ((0, 2), (0, 3), (1, 2), (1, 3), (2, 3))  # (row, col) of the state Jacobian off the diagonal


@dataclass
class MpcConfig:
    """Horizon, weights, limits and solver settings (the controller_node parameters without prefixes)."""

    horizon_steps: int = 30
    dt_s: float = 0.1
    wheelbase_m: float = 2.8
    weight_lateral: float = 20.0
    weight_longitudinal: float = 2.0
    weight_yaw: float = 20.0
    weight_speed: float = 2.0
    weight_accel: float = 0.5
    weight_steer: float = 2.0
    weight_steer_rate: float = 5.0
    terminal_factor: float = 3.0
    max_accel_mps2: float = 2.0
    max_decel_mps2: float = 6.0
    max_steer_rad: float = 0.6
    max_steer_rate_radps: float = 0.6
    brake_decel_mps2: float = 3.0
    fallback_max_s: float = 0.5
    max_iter: int = 400
    eps: float = 1e-4  # OSQP eps_abs = eps_rel
    time_limit_s: float = 0.02  # OSQP time_limit (0 = none)

    def validate(self) -> None:
        """Raise ValueError with a reason when the values are inconsistent."""
        if self.horizon_steps < 2:
            raise ValueError(f"horizon_steps must be >= 2, got {self.horizon_steps}")
        if self.horizon_steps * self.dt_s > 20.0:
            raise ValueError(f"horizon_steps * dt_s = {self.horizon_steps * self.dt_s:.1f} s exceeds 20 s")
        positive = ("dt_s", "wheelbase_m", "max_accel_mps2", "max_decel_mps2", "max_steer_rad",
                    "max_steer_rate_radps", "brake_decel_mps2", "eps", "terminal_factor")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("weight_lateral", "weight_longitudinal", "weight_yaw", "weight_speed", "weight_accel",
                     "weight_steer", "weight_steer_rate", "fallback_max_s", "time_limit_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.weight_accel + self.weight_steer + self.weight_steer_rate <= 0.0:
            raise ValueError("at least one input weight (accel, steer, steer_rate) must be > 0")
        if self.brake_decel_mps2 > self.max_decel_mps2:
            raise ValueError(f"brake_decel_mps2 {self.brake_decel_mps2} exceeds max_decel_mps2 "
                             f"{self.max_decel_mps2}")
        if self.max_steer_rad >= math.pi / 2:
            raise ValueError(f"max_steer_rad must be < pi/2, got {self.max_steer_rad}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {self.max_iter}")


class _Layout:
    """Variable / constraint indices for horizon N: states first, then inputs; rows: dynamics, boxes, rates."""

    def __init__(self, n: int) -> None:
        self.N = n
        self.n_state_vars = NX * (n + 1)
        self.n_vars = self.n_state_vars + NU * n
        self.n_eq = NX * (n + 1)
        self.box_row0 = self.n_eq
        self.rate_row0 = self.n_eq + NU * n
        self.n_rows = self.rate_row0 + n

    def z(self, k: np.ndarray | int, i: int) -> np.ndarray:
        return NX * np.asarray(k) + i

    def u(self, k: np.ndarray | int, j: int) -> np.ndarray:
        return self.n_state_vars + NU * np.asarray(k) + j


class _Pattern:
    """A fixed sparsity pattern: entries in our own order, and the permutation into OSQP's CSC data order."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> None:
        order = np.arange(1, len(rows) + 1, dtype=np.float64)  # distinct non-zeros mark each entry
        csc = sp.coo_matrix((order, (rows, cols)), shape=shape).tocsc()
        csc.sort_indices()
        if csc.nnz != len(rows):
            raise AssertionError("duplicate entries in a sparsity pattern")
        self.perm = csc.data.astype(np.int64) - 1  # csc.data[p] = values[perm[p]]
        self.indices, self.indptr, self.shape = csc.indices.copy(), csc.indptr.copy(), shape

    def csc_data(self, values: np.ndarray) -> np.ndarray:
        return values[self.perm]

    def matrix(self, values: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((self.csc_data(values), self.indices, self.indptr), shape=self.shape)


@dataclass
class _Previous:
    """The last usable solution (absolute inputs [N, 2], states [N+1, 4]) for warm start and fallback."""

    stamp_ns: int
    inputs: np.ndarray
    states: np.ndarray
    x: np.ndarray
    y: np.ndarray


class MpcController:
    """LTV-MPC tracking a Trajectory. One OSQP problem per horizon length, updated in place every cycle."""

    def __init__(self, config: MpcConfig | None = None) -> None:
        self.config = config or MpcConfig()
        self.config.validate()
        self.setup_count = 0  # how many times an OSQP problem was built (1 unless the horizon changed)
        self.problem: osqp.OSQP | None = None
        self._build(self.config.horizon_steps)
        self.reset()

    # -- configuration -------------------------------------------------------------------------------------
    def configure(self, config: MpcConfig) -> None:
        """Apply new values; only a new horizon rebuilds the problem, the rest takes effect next cycle."""
        config.validate()
        old, self.config = self.config, config
        if config.horizon_steps != old.horizon_steps:
            self._build(config.horizon_steps)
            self._previous = None
        elif (config.max_iter, config.eps, config.time_limit_s) != (old.max_iter, old.eps, old.time_limit_s):
            self.problem.update_settings(**self._settings())

    def reset(self) -> None:
        """Forget the previous solution and the last steering command (e.g. after a long stop)."""
        self._previous: _Previous | None = None
        self._last_steer_rad = 0.0
        self._last_stamp_ns: int | None = None
        self._last_speed_mps: float | None = None  # target speed of the last command (the brake ramps from it)

    def _settings(self) -> dict:
        c = self.config
        return {"verbose": False, "warm_starting": True, "rho": OSQP_RHO, "polishing": False, "eps_abs": c.eps,
                "eps_rel": c.eps, "max_iter": int(c.max_iter),
                "time_limit": float(c.time_limit_s) if c.time_limit_s > 0 else NO_TIME_LIMIT_S}

    def _build(self, n: int) -> None:
        self.layout = lay = _Layout(n)
        self._p_pattern = _Pattern(*self._p_entries(lay), (lay.n_vars, lay.n_vars))
        self._a_pattern = _Pattern(*self._a_entries(lay), (lay.n_rows, lay.n_vars))
        ref = _straight_reference(n, self.config.dt_s)  # any reference: the values are replaced every cycle
        px, q = self._cost_values(ref, 0.0)
        ax, lower, upper = self._constraint_values(ref, np.zeros(NX), 0.0, self.config.dt_s)
        self.problem = osqp.OSQP()
        self.problem.setup(self._p_pattern.matrix(px), q, self._a_pattern.matrix(ax), lower, upper,
                           **self._settings())
        self.setup_count += 1

    @staticmethod
    def _p_entries(lay: _Layout) -> tuple[np.ndarray, np.ndarray]:
        k = np.arange(1, lay.N + 1)
        j = np.arange(lay.N)
        pairs = [(lay.z(k, 0), lay.z(k, 0)), (lay.z(k, 0), lay.z(k, 1)), (lay.z(k, 1), lay.z(k, 1)),
                 (lay.z(k, 2), lay.z(k, 2)), (lay.z(k, 3), lay.z(k, 3)),
                 (lay.u(j, 0), lay.u(j, 0)), (lay.u(j, 1), lay.u(j, 1)), (lay.u(j[:-1], 1), lay.u(j[1:], 1))]
        return np.concatenate([r for r, _ in pairs]), np.concatenate([c for _, c in pairs])

    @staticmethod
    def _a_entries(lay: _Layout) -> tuple[np.ndarray, np.ndarray]:
        n = lay.N
        k_all, k = np.arange(n + 1), np.arange(n)
        rows, cols = [], []
        for i in range(NX):  # dz_k on the left of every dynamics row
            rows.append(NX * k_all + i)
            cols.append(lay.z(k_all, i))
        for i in range(NX):  # -diag(A_k)
            rows.append(NX * (k + 1) + i)
            cols.append(lay.z(k, i))
        for i, j in _A_OFFDIAG:  # -A_k off the diagonal
            rows.append(NX * (k + 1) + i)
            cols.append(lay.z(k, j))
        rows += [NX * (k + 1) + 2, NX * (k + 1) + 3]  # -B_k: steering -> yaw, accel -> speed
        cols += [lay.u(k, 1), lay.u(k, 0)]
        for j in range(NU):  # input boxes
            rows.append(lay.box_row0 + NU * k + j)
            cols.append(lay.u(k, j))
        rows += [lay.rate_row0 + k, lay.rate_row0 + k[1:]]  # steering rate: steer_k - steer_{k-1}
        cols += [lay.u(k, 1), lay.u(k[1:] - 1, 1)]
        return np.concatenate(rows), np.concatenate(cols)

    # -- per-cycle values (same order as the entries above) ----------------------------------------------
    def _cost_values(self, ref: Reference, last_steer_rad: float) -> tuple[np.ndarray, np.ndarray]:
        c, lay = self.config, self.layout
        n = lay.N
        stage = np.ones(n)
        stage[-1] = c.terminal_factor
        yaw = ref.states[1:, 2]
        cos, sin = np.cos(yaw), np.sin(yaw)
        p_xx = c.weight_longitudinal * cos**2 + c.weight_lateral * sin**2
        p_xy = (c.weight_longitudinal - c.weight_lateral) * cos * sin
        p_yy = c.weight_longitudinal * sin**2 + c.weight_lateral * cos**2
        w_rate = c.weight_steer_rate / c.dt_s**2
        rate_diag = np.full(n, 2.0 * w_rate)
        rate_diag[-1] = w_rate
        px = 2.0 * np.concatenate([stage * p_xx, stage * p_xy, stage * p_yy, stage * c.weight_yaw,
                                   stage * c.weight_speed, np.full(n, c.weight_accel),
                                   c.weight_steer + rate_diag, np.full(n - 1, -w_rate)])
        steer_ref = ref.inputs[:, 1]
        d = np.diff(np.concatenate([[last_steer_rad], steer_ref]))  # reference steering change per step
        q = np.zeros(lay.n_vars)
        q[lay.u(np.arange(n), 1)] += 2.0 * w_rate * d
        q[lay.u(np.arange(n - 1), 1)] -= 2.0 * w_rate * d[1:]
        return px, q

    def _constraint_values(self, ref: Reference, dz0: np.ndarray, last_steer_rad: float,
                           first_rate_dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, lay = self.config, self.layout
        n = lay.N
        zr, ur = ref.states, ref.inputs
        A, B = linearize(zr[:-1], ur, c.dt_s, c.wheelbase_m)
        residual = euler_step(zr[:-1], ur, c.dt_s, c.wheelbase_m) - zr[1:]  # [N, 4]
        ax = np.concatenate([np.ones(NX * (n + 1)), -A[:, np.arange(NX), np.arange(NX)].T.reshape(-1),
                             *[-A[:, i, j] for i, j in _A_OFFDIAG], -B[:, 2, 1], -B[:, 3, 0],
                             np.ones(NU * n), np.ones(n), -np.ones(n - 1)])
        eq = np.concatenate([dz0, residual.reshape(-1)])
        box_lo = np.column_stack([np.full(n, -c.max_decel_mps2), np.full(n, -c.max_steer_rad)]) - ur
        box_hi = np.column_stack([np.full(n, c.max_accel_mps2), np.full(n, c.max_steer_rad)]) - ur
        d = np.diff(np.concatenate([[last_steer_rad], ur[:, 1]]))
        rate = np.full(n, c.max_steer_rate_radps * c.dt_s)
        rate[0] = c.max_steer_rate_radps * first_rate_dt_s
        lower = np.concatenate([eq, box_lo.reshape(-1), -rate - d])
        upper = np.concatenate([eq, box_hi.reshape(-1), rate - d])
        return ax, lower, upper

    # -- control ------------------------------------------------------------------------------------------
    def control(self, ego: EgoState, trajectory: Trajectory, now_ns: int) -> ControlCommand:
        """Resample ``trajectory`` to the grid starting at ``now_ns`` and solve (or fall back / brake).

        ``ego`` is first propagated from its stamp to ``now_ns`` at constant speed and yaw rate (odometry
        latency), at most ``MAX_PROPAGATION_S``.
        """
        c = self.config
        if ego.is_finite() and 0 < now_ns - ego.stamp_ns <= MAX_PROPAGATION_S * NS_PER_S:
            ego = propagate(ego, now_ns)
        ref = resample(trajectory, now_ns, c.dt_s, c.horizon_steps, c.wheelbase_m, c.max_steer_rad)
        return self.solve(ego, ref, now_ns)

    def solve(self, ego: EgoState, ref: Reference, now_ns: int) -> ControlCommand:
        """One MPC cycle for the measured ``ego`` against ``ref`` (grid starting at ``now_ns``)."""
        if ref.horizon_steps != self.layout.N:
            raise ValueError(f"reference has {ref.horizon_steps} steps, the controller {self.layout.N}")
        if not ego.is_finite():
            return self.brake(ego, now_ns, "odometry is not finite")
        t0 = time.perf_counter()
        elapsed_s = self._elapsed_s(now_ns)
        first_rate_dt = self.config.dt_s if elapsed_s is None else min(max(elapsed_s, 0.0), self.config.dt_s)
        z0 = ego_to_array(ego)
        z0[2] = ref.states[0, 2] + math.remainder(z0[2] - ref.states[0, 2], math.tau)  # nearest yaw branch
        px, q = self._cost_values(ref, self._last_steer_rad)
        ax, lower, upper = self._constraint_values(ref, z0 - ref.states[0], self._last_steer_rad, first_rate_dt)
        self.problem.update(Px=self._p_pattern.csc_data(px), Ax=self._a_pattern.csc_data(ax), q=q, l=lower,
                            u=upper)
        self._warm_start(now_ns)
        result = self.problem.solve(raise_error=False)
        solve_time_s = time.perf_counter() - t0
        status = osqp.SolverStatus(result.info.status_val)
        if status not in USABLE_STATUSES or not np.all(np.isfinite(result.x)):
            return self._fallback(ego, now_ns, f"OSQP {status.name}", solve_time_s)
        return self._accept(ego, ref, now_ns, result, status, solve_time_s)

    def _elapsed_s(self, now_ns: int) -> float | None:
        return None if self._last_stamp_ns is None else (now_ns - self._last_stamp_ns) / NS_PER_S

    def _accept(self, ego: EgoState, ref: Reference, now_ns: int, result: object, status: osqp.SolverStatus,
                solve_time_s: float) -> ControlCommand:
        lay = self.layout
        x = np.asarray(result.x)
        states = ref.states + x[: lay.n_state_vars].reshape(lay.N + 1, NX)
        inputs = ref.inputs + x[lay.n_state_vars:].reshape(lay.N, NU)
        self._previous = _Previous(now_ns, inputs, states, x.copy(), np.asarray(result.y).copy())
        cmd = self._command(now_ns, inputs[0], float(states[1, 3]), CommandMode.TRACK)
        return replace(cmd, solver_status=status.name, solve_time_s=solve_time_s, predicted_states=states)

    def _command(self, now_ns: int, inputs: np.ndarray, speed_mps: float, mode: CommandMode,
                 reason: str = "") -> ControlCommand:
        """Clip ``[accel, steer]`` to the limits (incl. the rate since the last command) and record it."""
        c = self.config
        elapsed_s = self._elapsed_s(now_ns)
        rate_dt = c.dt_s if elapsed_s is None else min(max(elapsed_s, 0.0), c.dt_s)
        step = c.max_steer_rate_radps * rate_dt
        accel = float(np.clip(inputs[0], -c.max_decel_mps2, c.max_accel_mps2))
        steer = float(np.clip(inputs[1], self._last_steer_rad - step, self._last_steer_rad + step))
        steer = float(np.clip(steer, -c.max_steer_rad, c.max_steer_rad))
        curvature = float(curvature_from_steering(steer, c.wheelbase_m))
        speed = max(speed_mps, 0.0)
        self._last_steer_rad, self._last_stamp_ns, self._last_speed_mps = steer, now_ns, speed
        return ControlCommand(now_ns, accel, steer, curvature, speed, speed * curvature, mode, reason=reason)

    def _warm_start(self, now_ns: int) -> None:
        prev = self._previous
        if prev is None:
            return
        shift = int(math.floor((now_ns - prev.stamp_ns) / NS_PER_S / self.config.dt_s + 0.5))
        if shift <= 0:
            self.problem.warm_start(x=prev.x, y=prev.y)
            return
        lay = self.layout
        x = np.concatenate([_shift_blocks(prev.x[: lay.n_state_vars], NX, shift),
                            _shift_blocks(prev.x[lay.n_state_vars:], NU, shift)])
        y = np.concatenate([_shift_blocks(prev.y[: lay.box_row0], NX, shift),
                            _shift_blocks(prev.y[lay.box_row0: lay.rate_row0], NU, shift),
                            _shift_blocks(prev.y[lay.rate_row0:], 1, shift)])
        self.problem.warm_start(x=x, y=y)

    def _fallback(self, ego: EgoState, now_ns: int, reason: str, solve_time_s: float) -> ControlCommand:
        """Previous solution shifted to ``now_ns`` while it is young enough; otherwise brake."""
        prev, c = self._previous, self.config
        age_s = None if prev is None else (now_ns - prev.stamp_ns) / NS_PER_S
        k = None if age_s is None else int(math.floor(age_s / c.dt_s + 1e-9))
        if age_s is None or age_s < 0 or age_s > c.fallback_max_s or k >= len(prev.inputs):
            cmd = self.brake(ego, now_ns, f"{reason}; no usable previous solution")
        else:
            cmd = self._command(now_ns, prev.inputs[k], float(prev.states[k + 1, 3]), CommandMode.FALLBACK,
                                f"{reason}; previous solution shifted by {k} steps")
            cmd = replace(cmd, predicted_states=prev.states[k:])
        return replace(cmd, solver_status=reason.split(";")[0], solve_time_s=solve_time_s)

    def brake(self, ego: EgoState | None, now_ns: int, reason: str) -> ControlCommand:
        """Brake to a stop at ``brake_decel_mps2``, steering held (no reversing).

        The target speed ramps down from the last command's at ``brake_decel_mps2`` (so ``cmd_twist`` tells the
        same story as the acceleration even when the odometry is frozen or unknown), or from the measured speed
        when that is lower; 0 when neither is known."""
        c = self.config
        targets = []
        if ego is not None and math.isfinite(ego.speed_mps):
            targets.append(ego.speed_mps - c.brake_decel_mps2 * c.dt_s)
        elapsed_s = self._elapsed_s(now_ns)
        if self._last_speed_mps is not None and elapsed_s is not None:
            targets.append(self._last_speed_mps - c.brake_decel_mps2 * max(elapsed_s, 0.0))
        target = max(0.0, min(targets, default=0.0))
        return self._command(now_ns, np.array([-c.brake_decel_mps2, self._last_steer_rad]), target,
                             CommandMode.BRAKE, reason)


def _shift_blocks(values: np.ndarray, block: int, shift: int) -> np.ndarray:
    """Drop the first ``shift`` blocks of size ``block`` and repeat the last block at the end."""
    blocks = values.reshape(-1, block)
    shift = min(shift, len(blocks) - 1)
    return np.concatenate([blocks[shift:], np.repeat(blocks[-1:], shift, axis=0)]).reshape(-1)


def _straight_reference(n: int, dt_s: float, speed_mps: float = 5.0) -> Reference:
    """A straight constant-speed reference (only used to give the first setup valid numbers)."""
    t = np.arange(n + 1) * dt_s
    states = np.column_stack([speed_mps * t, np.zeros(n + 1), np.zeros(n + 1), np.full(n + 1, speed_mps)])
    return Reference(t, states, np.zeros((n, NU)), 0.0)
