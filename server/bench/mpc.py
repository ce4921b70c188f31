"""``tandem bench mpc``: per-tick controller time and accuracy over a whole walk with constraints
active.

Variants, both robots, both axes, on the planned-offset walk (robot 2's two steps 1 cm longer)
with the eq. 20 bound at ±3 cm (it binds for most of the walk) and the support-polygon ZMP
bounds, N = 72 unless ``--horizon`` lists others:
- ``daqp``: the shipped path (closed form when no bound binds, warm-started DAQP otherwise);
- ``daqp-every-tick``: DAQP called on every tick, even when the closed form is feasible;
- ``osqp`` / ``osqp-every-tick``: the same with ``MpcParams.solver = "osqp"``;
- ``closed-form``: the unconstrained precomputed gain (constraints off);
- ``lqr``: the §6.2.1 preview LQR;
- ``naive``: what a first implementation does: condense the QP and set OSQP up from scratch
  every tick, no scaling, no warm start (a qpsolvers-style call rebuilt per tick).

Accuracy: every tick a variant ran is re-solved by :mod:`controller.qp_reference` (the
constrained QP of the same state and references, certified by its KKT conditions), after the
timed run. ``max_u0_err`` (m/s³) is the largest |u0 − u0*| over both robots and axes;
``max_bound_violation_m`` the largest violation of the ZMP and eq. 20 bounds by the variant's
predicted trajectory. The unconstrained variants are scored against the constrained optimum too,
so what they gain in time they show in error.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import importlib.metadata
import os
import platform
import time

import numpy as np
import osqp
import scipy.sparse as sp

from controller import scenarios
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisReference, CentralizedController, ControlResult
from controller.prediction import NY, condense
from controller.qp import bound_violation_m
from controller.qp_reference import ReferenceSolver
from server.live.rate import raise_priority

TARGET_P99_RATIO = 2.5
TARGET_MAX_MS = 1.0
TARGET_VIOLATION_M = 1e-6
TARGET_U0_ERR = 1e-2


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--naive-ticks", type=int, default=60,
                   help="ticks of the naive variant to time (it is slow)")
    p.add_argument("--rel-bound-m", type=float, default=0.03)
    p.add_argument("--horizon", type=int, nargs="+", default=[72], metavar="N",
                   help="horizons N to run every variant at (cost growth with N)")


def _spec(bound: float, **mpc_changes) -> scenarios.ScenarioSpec:
    base = scenarios.scenario("planned-offset")
    changes = {"q_d": 1e-4, "constrain_rel_disp": True, "rel_disp_min_m": -bound,
               "rel_disp_max_m": bound, "constrain_zmp": True, **mpc_changes}
    mpc = base.mpc.replace(**changes)
    return dataclasses.replace(base, mpc=mpc)


def _variants(bound: float, n: int) -> dict[str, scenarios.ScenarioSpec]:
    free = {"constrain_rel_disp": False, "constrain_zmp": False}
    return {
        "daqp": _spec(bound, horizon_steps=n, solver="daqp"),
        "daqp-every-tick": _spec(bound, horizon_steps=n, solver="daqp", osqp_every_tick=True),
        "osqp": _spec(bound, horizon_steps=n, solver="osqp"),
        "osqp-every-tick": _spec(bound, horizon_steps=n, solver="osqp", osqp_every_tick=True),
        "closed-form": _spec(bound, horizon_steps=n, **free),
        "lqr": _spec(bound, horizon_steps=n, controller="lqr", **free),
    }


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(ms.max()), "ticks": int(len(ms))}


Tick = tuple[dict[str, np.ndarray], dict[str, AxisReference], ControlResult]


def _closed_loop(spec: scenarios.ScenarioSpec) -> tuple[np.ndarray, np.ndarray, list[Tick]]:
    """The walk on the ideal model, timing each ``step``: wall and process CPU ms per tick (the
    CPU time leaves out what the OS gave other processes meanwhile), and the ticks."""
    ctrl = CentralizedController(spec.pair, spec.mpc)
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    n = spec.mpc.horizon_steps
    ms, cpu, ticks = [], [], []
    for k in range(track.n_samples - 1):
        w = track.window(k, n)
        refs = {ax: AxisReference(*w[ax]) for ax in AXES}
        c0, t0 = time.process_time(), time.perf_counter()
        res = ctrl.step(state, refs)
        ms.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if not res.ok:
            raise RuntimeError(f"{spec.mpc.solver} tick {k}: {res.error}")
        ticks.append((state, refs, res))
        state = {ax: res.axes[ax].next_state for ax in AXES}
    return np.array(ms) * 1e3, np.array(cpu) * 1e3, ticks


def _timed(spec: scenarios.ScenarioSpec) -> tuple[np.ndarray, np.ndarray, list[Tick]]:
    _closed_loop(spec)                           # warm-up (imports, caches)
    gc.collect()
    gc.freeze()        # as the server does: long-lived objects out of the collector's way
    try:
        return _closed_loop(spec)
    finally:
        gc.unfreeze()


class Reference:
    """The constrained QP of any tick, solved to certified accuracy (same pair, weights, N)."""

    def __init__(self, spec: scenarios.ScenarioSpec):
        self.params = spec.mpc
        self.ctrl = CentralizedController(spec.pair, spec.mpc)
        self.solvers = {ax: ReferenceSolver(self.ctrl.axes[ax]) for ax in AXES}

    def u0(self, ax: str, state: np.ndarray, ref: AxisReference) -> np.ndarray | None:
        """u0* (2,), or None when the constrained QP has no solution from this state."""
        return self.solvers[ax].u0(state, ref)

    def violation_m(self, ax: str, zmp_m: np.ndarray, com_m: np.ndarray,
                    ref: AxisReference) -> float:
        """Bound violation of a predicted trajectory (physical ZMP and CoM, (N, 2) each)."""
        rel = None
        if ax == "x":
            rel = com_m[:, 1] - com_m[:, 0] - self.ctrl.models[ax].distance_m
        return bound_violation_m(zmp_m, rel, ref, self.params)


def _accuracy(reference: Reference, ticks: list[Tick]) -> dict[str, float]:
    """Against the reference: largest u0 error (m/s³) and bound violation (m) over every tick
    (``accuracy_ticks`` of them); a tick whose state leaves the constrained QP infeasible (only
    an unconstrained variant gets there) has no u0* and is counted instead."""
    err = viol = 0.0
    infeasible = 0
    for state, refs, res in ticks:
        for ax in AXES:
            plan = res.axes[ax]
            viol = max(viol, reference.violation_m(ax, plan.predicted_zmp_m,
                                                   plan.predicted_com_m, refs[ax]))
            u0 = reference.u0(ax, state[ax], refs[ax])
            if u0 is None:
                infeasible += 1
                continue
            err = max(err, float(np.max(np.abs(plan.jerk_m_s3 - u0))))
    return {"max_bound_violation_m": viol, "max_u0_err": err,
            "reference_infeasible_axis_ticks": infeasible, "accuracy_ticks": len(ticks)}


def _controller_extra(ticks: list[Tick], distance_m: float) -> dict:
    """Fallbacks, the most solver iterations in one tick, and the walk's largest |Δx_c| (m)."""
    rel = [abs(r.axes["x"].next_state[3] - r.axes["x"].next_state[0] - distance_m)
           for _, _, r in ticks]
    return {"fallbacks": int(sum(r.fallback for _, _, r in ticks)),
            "iterations_max": int(max(max(p.iterations for p in r.axes.values())
                                      for _, _, r in ticks)),
            "max_rel_disp_m": float(max(rel))}


def _time_naive(spec: scenarios.ScenarioSpec, ticks: int, reference: Reference) -> dict:
    """Rebuild the condensed QP and OSQP from scratch each tick (the same QP as ``daqp``); the
    walk itself is driven by the shipped controller."""
    ctrl = CentralizedController(spec.pair, spec.mpc)
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    n = spec.mpc.horizon_steps
    out, err, viol = [], 0.0, 0.0
    start = max(0, track.n_samples // 2 - ticks // 2)
    for k in range(track.n_samples - 1):
        w = track.window(k, n)
        refs = {ax: AxisReference(*w[ax]) for ax in AXES}
        if start <= k < start + ticks:
            t0 = time.perf_counter()
            sols = {}
            for ax in AXES:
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
                a, lo, hi = np.vstack(rows), np.concatenate(lo), np.concatenate(hi)
                solver = osqp.OSQP()
                solver.setup(sp.csc_matrix(np.triu(cond.h)), g, sp.csc_matrix(a), lo, hi,
                             verbose=False)
                sols[ax] = (solver.solve(raise_error=False).x, a, lo, hi)
            out.append((time.perf_counter() - t0) * 1e3)
            for ax, (x, a, lo, hi) in sols.items():
                if x is None or not np.all(np.isfinite(x)):
                    err = viol = float("inf")
                    continue
                u0 = reference.u0(ax, state[ax], refs[ax])
                if u0 is not None:
                    err = max(err, float(np.max(np.abs(x[:2] - u0))))
                ax_ = a @ x
                viol = max(viol, float(np.max(lo - ax_)), float(np.max(ax_ - hi)))
        if k >= start + ticks:
            break
        res = ctrl.step(state, refs)
        state = {ax: res.axes[ax].next_state for ax in AXES}
    return {**_stats(np.array(out)), "max_bound_violation_m": max(viol, 0.0), "max_u0_err": err,
            "accuracy_ticks": len(out)}


def _run_horizon(bound: float, n: int, naive_ticks: int) -> tuple[dict[str, dict], dict]:
    """Every variant at horizon N (``naive`` only when ``naive_ticks`` > 0), and the bench's
    own wall time (s) by phase: the reference's build, the walks (warm-up and timed, each
    building its controller), the accuracy scoring, the naive variant."""
    t0 = time.perf_counter()
    reference = Reference(_spec(bound, horizon_steps=n))
    wall = {"reference_build_s": time.perf_counter() - t0, "walks_s": 0.0, "accuracy_s": 0.0}
    out: dict[str, dict] = {}
    for name, spec in _variants(bound, n).items():
        t0 = time.perf_counter()
        ms, cpu, ticks = _timed(spec)
        t1 = time.perf_counter()
        accuracy = _accuracy(reference, ticks)
        wall["walks_s"] += t1 - t0
        wall["accuracy_s"] += time.perf_counter() - t1
        cpu_stats = {f"cpu_{k}": x for k, x in _stats(cpu).items() if k != "ticks"}
        out[name] = {**_stats(ms), **cpu_stats, **accuracy,
                     **_controller_extra(ticks, spec.pair.distance_m)}
    if naive_ticks > 0:
        t0 = time.perf_counter()
        out["naive"] = _time_naive(_spec(bound, horizon_steps=n), naive_ticks, reference)
        wall["naive_s"] = time.perf_counter() - t0
    return out, wall


def _ratios(v: dict[str, dict]) -> dict[str, float]:
    return {"daqp_over_closed_form_median": v["daqp"]["median_ms"] / v["closed-form"]["median_ms"],
            "daqp_over_closed_form_p99": v["daqp"]["p99_ms"] / v["closed-form"]["p99_ms"],
            "daqp_over_closed_form_cpu_p99":
            v["daqp"]["cpu_p99_ms"] / v["closed-form"]["cpu_p99_ms"],
            "osqp_over_daqp_median": v["osqp"]["median_ms"] / v["daqp"]["median_ms"],
            "osqp_over_daqp_p99": v["osqp"]["p99_ms"] / v["daqp"]["p99_ms"],
            **({"naive_over_daqp_median": v["naive"]["median_ms"] / v["daqp"]["median_ms"]}
               if "naive" in v else {})}


def _targets(v: dict[str, dict], ratios: dict[str, float]) -> dict[str, bool]:
    d = v["daqp"]
    return {f"daqp_p99<={TARGET_P99_RATIO:g}x_closed_form_p99":
            ratios["daqp_over_closed_form_p99"] <= TARGET_P99_RATIO,
            f"daqp_max_ms<={TARGET_MAX_MS:g}": d["max_ms"] <= TARGET_MAX_MS,
            f"daqp_max_bound_violation_m<={TARGET_VIOLATION_M:g}":
            d["max_bound_violation_m"] <= TARGET_VIOLATION_M,
            f"daqp_max_u0_err<={TARGET_U0_ERR:g}": d["max_u0_err"] <= TARGET_U0_ERR}


def _print_horizon(n: int, v: dict[str, dict]) -> None:
    print(f"N = {n}: {'variant':16s} {'median':>8s} {'p99':>8s} {'max':>8s}  {'cpu p99':>8s} "
          f"{'cpu max':>8s}  {'bound viol m':>12s} {'|u0-u0*|':>9s} {'scored':>6s}  fallbacks  "
          "(ms, m, m/s³; scored: ticks re-solved by the reference)")
    for name, s in v.items():
        cpu = (f"{s['cpu_p99_ms']:8.3f} {s['cpu_max_ms']:8.3f}" if "cpu_p99_ms" in s
               else f"{'-':>8s} {'-':>8s}")
        print(f"{'':7s}{name:16s} {s['median_ms']:8.3f} {s['p99_ms']:8.3f} {s['max_ms']:8.3f}  "
              f"{cpu}  {s['max_bound_violation_m']:12.2e} {s['max_u0_err']:9.2e} "
              f"{s['accuracy_ticks']:6d}  {s.get('fallbacks', '-')}")


def run_bench_mpc(args: argparse.Namespace) -> dict:
    horizons = list(dict.fromkeys(args.horizon))
    for n in horizons:
        if not 2 <= n <= 600:
            raise ValueError(f"--horizon values must be in [2, 600]; got {n}")
    priority = raise_priority()     # the server's control loop runs at this priority too
    print(priority)
    report: dict = {"priority": priority,
                    "machine": {"python": platform.python_version(), "osqp": osqp.__version__,
                                "daqp": importlib.metadata.version("daqp"),
                                "cpu_count": os.cpu_count()},
                    "scenario": f"planned-offset, eq. 20 bound ±{args.rel_bound_m:g} m, "
                                "ZMP bounds on",
                    "units": {"*_ms": "ms per tick (both axes)", "max_u0_err": "m/s^3",
                              "max_bound_violation_m": "m"},
                    "horizons": {}}
    main = 72 if 72 in horizons else horizons[0]
    for n in horizons:
        # naive rebuilds the O(N³) condensed QP every tick: timed at the main horizon only
        v, wall = _run_horizon(args.rel_bound_m, n, args.naive_ticks if n == main else 0)
        report["horizons"][str(n)] = {"variants": v, "ratios": _ratios(v), "bench_wall_s": wall}
        _print_horizon(n, v)
        print(f"       (bench wall {sum(wall.values()):.1f} s: "
              + ", ".join(f"{k[:-2].replace('_', ' ')} {x:.1f}" for k, x in wall.items()) + ")")
    main = str(main)
    report["horizon_steps"] = int(main)
    report["variants"] = report["horizons"][main]["variants"]
    report["ratios"] = report["horizons"][main]["ratios"]
    report["targets"] = _targets(report["variants"], report["ratios"])
    r = report["ratios"]
    print(f"N = {main}: DAQP / closed form: median ×{r['daqp_over_closed_form_median']:.2f}, "
          f"p99 ×{r['daqp_over_closed_form_p99']:.2f} (target ≤ ×{TARGET_P99_RATIO:g}), "
          f"CPU p99 ×{r['daqp_over_closed_form_cpu_p99']:.2f}; "
          f"OSQP / DAQP: median ×{r['osqp_over_daqp_median']:.2f}, "
          f"p99 ×{r['osqp_over_daqp_p99']:.2f}"
          + (f"; naive / DAQP median ×{r['naive_over_daqp_median']:.0f}"
             if "naive_over_daqp_median" in r else ""))
    if len(horizons) > 1:
        print("cost with N, median / p99 / CPU p99 ms (fallbacks):")
        for name in ("daqp", "osqp", "closed-form"):
            cells = []
            for n in horizons:
                s = report["horizons"][str(n)]["variants"][name]
                cells.append(f"N={n} {s['median_ms']:.3f}/{s['p99_ms']:.3f}/"
                             f"{s['cpu_p99_ms']:.3f} ({s['fallbacks']})")
            print(f"  {name:12s} " + "; ".join(cells))
    print("targets: " + ", ".join(f"{k} {'met' if ok else 'MISSED'}"
                                 for k, ok in report["targets"].items()))
    return report
