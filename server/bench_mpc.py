"""``tandem bench mpc``: per-tick controller time over a whole walk with constraints active.

Variants, all N = 72, both robots, both axes, on the planned-offset walk (robot 2's two steps
1 cm longer) with the eq. 20 bound at ±3 cm (it binds for most of the walk) and the
support-polygon ZMP bounds:
- ``osqp``: the shipped path (closed form when no bound binds, warm-started OSQP otherwise);
- ``osqp-every-tick``: OSQP called on every tick, even when the closed form is feasible;
- ``closed-form``: the unconstrained precomputed gain (constraints off);
- ``lqr``: the §6.2.1 preview LQR;
- ``naive``: what a first implementation does: condense the QP and set OSQP up from scratch
  every tick, no scaling, no warm start (a qpsolvers-style call rebuilt per tick).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import platform
import time

import numpy as np
import osqp
import scipy.sparse as sp

from controller import scenarios
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisReference, CentralizedController
from controller.prediction import NY, condense


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--naive-ticks", type=int, default=60,
                   help="ticks of the naive variant to time (it is slow)")
    p.add_argument("--rel-bound-m", type=float, default=0.03)


def _spec(bound: float, **mpc_changes) -> scenarios.ScenarioSpec:
    base = scenarios.scenario("planned-offset")
    mpc = base.mpc.replace(q_d=1e-4, constrain_rel_disp=True, rel_disp_min_m=-bound,
                           rel_disp_max_m=bound, constrain_zmp=True, **mpc_changes)
    return dataclasses.replace(base, mpc=mpc)


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(ms.max()), "ticks": int(len(ms))}


def _time_controller(spec: scenarios.ScenarioSpec) -> tuple[np.ndarray, dict]:
    res = scenarios.run(spec, clock=time.perf_counter)
    extra = {"fallbacks": res.metrics["fallbacks"], "iterations_max": res.metrics["iterations_max"],
             "max_rel_disp_m": res.metrics["max_rel_disp_m"]}
    return res.solve_s * 1e3, extra


def _time_naive(spec: scenarios.ScenarioSpec, ticks: int) -> np.ndarray:
    """Rebuild the condensed QP and OSQP from scratch each tick (the same QP as ``osqp``)."""
    ctrl = CentralizedController(spec.pair, spec.mpc)     # only for references and models
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    n = spec.mpc.horizon_steps
    out = []
    start = max(0, track.n_samples // 2 - ticks // 2)
    for k in range(start, min(start + ticks, track.n_samples - 1)):
        w = track.window(k, n)
        t0 = time.perf_counter()
        for a, ax in enumerate(AXES):
            model = coupled_zmp_model(spec.pair, ax)
            cond = condense(model, spec.mpc)
            yref = np.empty((n, NY))
            yref[:, :2] = w[ax][0] - model.offset
            yref[:, 2] = model.distance_m
            g = cond.f_x @ state[ax] + cond.f_r @ yref.reshape(-1)
            idx = np.concatenate([np.arange(j * NY, j * NY + 2) for j in range(n)])
            rows = [cond.yu[idx]]
            free = cond.yx @ state[ax]
            lo = [(w[ax][1] - model.offset).reshape(-1) - free[idx]]
            hi = [(w[ax][2] - model.offset).reshape(-1) - free[idx]]
            if ax == "x":
                ridx = np.arange(2, n * NY, NY)
                rows.append(cond.yu[ridx])
                lo.append(spec.mpc.rel_disp_min_m + model.distance_m - free[ridx])
                hi.append(spec.mpc.rel_disp_max_m + model.distance_m - free[ridx])
            solver = osqp.OSQP()
            solver.setup(sp.csc_matrix(np.triu(cond.h)), g, sp.csc_matrix(np.vstack(rows)),
                         np.concatenate(lo), np.concatenate(hi), verbose=False)
            solver.solve(raise_error=False)
        out.append((time.perf_counter() - t0) * 1e3)
        res = ctrl.step(state, {ax: AxisReference(*w[ax]) for ax in AXES})
        state = {ax: res.axes[ax].next_state for ax in AXES}
    return np.array(out)


def run_bench_mpc(args: argparse.Namespace) -> dict:
    report: dict = {"machine": {"python": platform.python_version(), "osqp": osqp.__version__,
                                "cpu_count": __import__("os").cpu_count()},
                    "scenario": "planned-offset, eq. 20 bound ±%g m, ZMP bounds on" % args.rel_bound_m,
                    "horizon_steps": 72, "variants": {}}
    variants = {
        "osqp": _spec(args.rel_bound_m),
        "osqp-every-tick": _spec(args.rel_bound_m, osqp_every_tick=True),
        "closed-form": dataclasses.replace(
            _spec(args.rel_bound_m), mpc=_spec(args.rel_bound_m).mpc.replace(
                constrain_rel_disp=False, constrain_zmp=False)),
        "lqr": dataclasses.replace(
            _spec(args.rel_bound_m), mpc=_spec(args.rel_bound_m).mpc.replace(
                controller="lqr", constrain_rel_disp=False, constrain_zmp=False)),
    }
    for name, spec in variants.items():
        _time_controller(spec)                       # warm-up (imports, caches)
        gc.collect()
        gc.freeze()        # as the server does: long-lived objects out of the collector's way
        ms, extra = _time_controller(spec)
        gc.unfreeze()
        report["variants"][name] = {**_stats(ms), **extra}
    report["variants"]["naive"] = _stats(_time_naive(_spec(args.rel_bound_m), args.naive_ticks))
    v = report["variants"]
    report["ratio_osqp_over_closed_form_median"] = v["osqp"]["median_ms"] / v["closed-form"]["median_ms"]
    report["ratio_osqp_over_closed_form_p99"] = v["osqp"]["p99_ms"] / v["closed-form"]["p99_ms"]
    report["ratio_naive_over_osqp_median"] = v["naive"]["median_ms"] / v["osqp"]["median_ms"]
    report["targets"] = {"osqp_p99_ms<=1": v["osqp"]["p99_ms"] <= 1.0,
                         "osqp_max_ms<=2": v["osqp"]["max_ms"] <= 2.0,
                         "stretch_osqp_p99_ms<=0.33": v["osqp"]["p99_ms"] <= 0.33}
    for name, s in v.items():
        print(f"{name:16s} median {s['median_ms']:7.3f} ms  p99 {s['p99_ms']:7.3f} ms  "
              f"max {s['max_ms']:7.3f} ms  ({s['ticks']} ticks)")
    print(f"OSQP / closed form: median ×{report['ratio_osqp_over_closed_form_median']:.2f}, "
          f"p99 ×{report['ratio_osqp_over_closed_form_p99']:.2f}; naive / OSQP median "
          f"×{report['ratio_naive_over_osqp_median']:.0f}")
    return report
