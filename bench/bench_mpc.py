"""Benchmark: MPC QP solve time per cycle, default vs long horizon, side by side in one run.

Closed loop on the kinematic bicycle: a lane change at 10 m/s then a 25 m circle, replanned every 0.5 s like
VTT (12 poses every 0.5 s), one control cycle every 0.1 s. Per cycle it records the OSQP ``update + solve``
wall time (what ``ControlCommand.solve_time_s`` reports), OSQP's own ``run_time`` and the whole cycle
(resampling + matrix values + update + solve). Target: default horizon median QP solve <= 2 ms.
Prints a table and writes bench/mpc.json (with machine info).
Run: .venv/bin/python bench/bench_mpc.py [--cycles N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import osqp

from vtt_ros.control import KinematicBicycle, MpcConfig, MpcController
from vtt_ros.scene import EgoState, Trajectory

S = 1_000_000_000
TARGET_MEDIAN_MS = 2.0
CONFIGS = {"default (N=30, 3 s)": MpcConfig(), "long (N=80, 8 s)": MpcConfig(horizon_steps=80)}


def curve(t: np.ndarray) -> np.ndarray:
    """Lane change (3.5 m over 4 s from t = 2 s) at 10 m/s, then from t = 10 s a circle of 25 m."""
    v, t_turn = 10.0, 10.0
    s = np.clip((t - 2.0) / 4.0, 0.0, 1.0)
    y = 3.5 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yaw = np.arctan2(3.5 * (30 * s**2 - 60 * s**3 + 30 * s**4) / 4.0, v)
    out = np.column_stack([v * t, y, yaw, np.full_like(t, v)])
    th = v * np.maximum(t - t_turn, 0.0) / 25.0
    turn = t > t_turn
    out[turn, 0] = v * t_turn + 25.0 * np.sin(th[turn])
    out[turn, 1] = 3.5 + 25.0 * (1 - np.cos(th[turn]))
    out[turn, 2] = th[turn]
    return out


def plan(plan_time_s: float) -> Trajectory:
    t_s = 0.5 * np.arange(1, 13)
    z = curve(plan_time_s + t_s)
    return Trajectory(int(round(plan_time_s * S)), t_s, z[:, :2], z[:, 2], z[:, 3])


def bench(name: str, config: MpcConfig, cycles: int) -> dict:
    ctrl, sim = MpcController(config), KinematicBicycle()
    ego, traj = EgoState(0, 0.0, 0.3, 0.0, 10.0), None
    qp_ms, osqp_ms, cycle_ms, iterations, statuses = [], [], [], [], {}
    for i in range(cycles):
        now = i * S // 10
        if i % 5 == 0:
            traj = plan(now / S)
        t0 = time.perf_counter()
        cmd = ctrl.control(replace(ego, stamp_ns=now), traj, now)
        cycle_ms.append((time.perf_counter() - t0) * 1e3)
        info = ctrl.problem._solver.info
        qp_ms.append(cmd.solve_time_s * 1e3)
        osqp_ms.append(info.run_time * 1e3)
        iterations.append(info.iter)
        statuses[cmd.solver_status] = statuses.get(cmd.solver_status, 0) + 1
        ego = sim.step(ego, cmd.accel_mps2, cmd.steering_rad, 0.1)
    return {"config": name, "horizon_steps": config.horizon_steps, "variables": ctrl.layout.n_vars,
            "constraints": ctrl.layout.n_rows, "cycles": cycles, "setups": ctrl.setup_count,
            "qp_median_ms": float(np.median(qp_ms)), "qp_p90_ms": float(np.percentile(qp_ms, 90)),
            "qp_max_ms": float(np.max(qp_ms)), "osqp_run_median_ms": float(np.median(osqp_ms)),
            "cycle_median_ms": float(np.median(cycle_ms)), "cycle_p90_ms": float(np.percentile(cycle_ms, 90)),
            "iterations_median": float(np.median(iterations)), "statuses": statuses}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=500)
    parser.add_argument("--out", default=str(Path(__file__).with_name("mpc.json")))
    args = parser.parse_args()
    rows = [bench(name, cfg, args.cycles) for name, cfg in CONFIGS.items()]
    header = (f"{'config':<22}{'vars':>6}{'rows':>6}{'QP med ms':>11}{'QP p90 ms':>11}{'OSQP run':>10}"
              f"{'cycle med':>11}{'cycle p90':>11}{'iters':>7}")
    print(header)
    for r in rows:
        print(f"{r['config']:<22}{r['variables']:>6}{r['constraints']:>6}{r['qp_median_ms']:>11.3f}"
              f"{r['qp_p90_ms']:>11.3f}{r['osqp_run_median_ms']:>10.3f}{r['cycle_median_ms']:>11.3f}"
              f"{r['cycle_p90_ms']:>11.3f}{r['iterations_median']:>7.0f}")
    ok = rows[0]["qp_median_ms"] <= TARGET_MEDIAN_MS
    print(f"target: default median QP solve <= {TARGET_MEDIAN_MS} ms -> {'met' if ok else 'MISSED'}")
    machine = {"python": platform.python_version(), "machine": platform.machine(),
               "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
               "osqp": osqp.__version__, "numpy": np.__version__, "load_avg": list(os.getloadavg())}
    Path(args.out).write_text(json.dumps({"machine": machine, "target_median_ms": TARGET_MEDIAN_MS,
                                          "target_met": ok, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
