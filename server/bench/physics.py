"""``tandem bench physics``: the physics (MuJoCo) and the kinematic simulator side by side on
the same scenarios, closed loop through the server's controller and two ordinary bridges
(``server.runs.physics_run``): fell, ZMP inside the support polygon, true |Δ|, settle time, the
real-time factor of the plant steps and of the whole loop (controller included), and the
physics' bare step cost. Called by ``server.app.cmd_bench``."""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from server.runs.physics_run import PHYSICS_SCENARIOS, run_physics
from server.runs.plants import LOCKSTEP_PLANTS

KEYS = ("fell", "zmp_inside_support_ratio", "max_abs_rel_disp_true_m", "min_zmp_margin_m",
        "final_abs_rel_disp_true_m", "settle_s", "realtime_factor", "loop_realtime_factor",
        "cpu_realtime_factor", "loop_cpu_realtime_factor", "ik_failures")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", action="append", choices=PHYSICS_SCENARIOS,
                        help="repeatable (default: symmetric and slip-recover)")
    parser.add_argument("--plant", action="append", choices=LOCKSTEP_PLANTS,
                        help="repeatable (default: both)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (medians)")


def physics_step_cost(seconds: float = 2.0) -> dict:
    """Wall and CPU time of the bare physics pair (both robots standing, sensors read every
    1/180 s, the robot cycle)."""
    from robots.physics.pair import PhysicsPair
    pair = PhysicsPair()
    q0 = pair.pm.pose.joints_rad
    n = int(seconds * 180)
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n):
        for i in (0, 1):
            pair.set_targets(i, q0[i], np.full(25, 0.9))
        pair.step(1.0 / 180.0)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    return {"sim_s": seconds, "wall_s": wall, "realtime_factor": seconds / wall,
            "cpu_realtime_factor": seconds / cpu, "cycle_ms": wall / n * 1e3,
            "cycle_cpu_ms": cpu / n * 1e3}


def run_bench_physics(args: argparse.Namespace) -> dict:
    scenarios = args.scenario or ["symmetric", "slip-recover"]
    plants = args.plant or list(LOCKSTEP_PLANTS)
    if not 1 <= args.repeat <= 20:
        raise ValueError("--repeat must be in [1, 20]")
    report: dict = {"physics_step": physics_step_cost()}
    ps = report["physics_step"]
    print(f"physics pair alone: {ps['realtime_factor']:.1f}× real time (CPU "
          f"{ps['cpu_realtime_factor']:.1f}×; {ps['cycle_ms']:.2f} ms wall, "
          f"{ps['cycle_cpu_ms']:.2f} ms CPU per 1/180 s cycle)")
    for name in scenarios:
        for plant in plants:
            runs = [run_physics(name, plant=plant).metrics for _ in range(args.repeat)]
            row = {}
            for k in KEYS:
                vals = [r.get(k) for r in runs]
                if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                    row[k] = float(np.median(vals))
                else:
                    row[k] = vals[0] if len(set(map(str, vals))) == 1 else vals
            report[f"{name}/{plant}"] = row
            settle = row.get("settle_s")
            print(f"{name:13s} {plant:6s} fell {row['fell']!s:5s} ZMP inside "
                  f"{row['zmp_inside_support_ratio']:.3f} (min margin "
                  f"{row['min_zmp_margin_m'] * 1e3:+.1f} mm) max|Δ| "
                  f"{row['max_abs_rel_disp_true_m'] * 1e3:.1f} mm final |Δ| "
                  f"{row['final_abs_rel_disp_true_m'] * 1e3:.1f} mm"
                  + ("" if settle is None else f" settle {settle:.2f} s" if
                     isinstance(settle, float) and math.isfinite(settle) else " settle —")
                  + f", plant {row['realtime_factor']:.1f}× / loop "
                  f"{row['loop_realtime_factor']:.1f}× real time (CPU: plant "
                  f"{row['cpu_realtime_factor']:.1f}× / loop {row['loop_cpu_realtime_factor']:.1f}×)")
    return report
