"""``tandem bench sim``: simulator step and per-robot IK timings (median, p99, ms), a
closed-loop §8.1 walk through the simulator with its real-time factor, and both plants side by
side: one scenario through the server's pair loop over the kinematic simulator and over the
physics (real-time factors on the wall clock and on the thread's CPU time, the physics' plant
alone, the acceptance figures) and each ``tandem scenario`` command's start-up (a fresh
process's wall time less its loop's). Called by ``server.app.cmd_bench`` through
``add_arguments`` and ``run_bench_sim``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-ticks", type=int, default=600,
                        help="simulator steps to time (default 600)")
    parser.add_argument("--sim-duration", type=float, default=60.0, metavar="S",
                        help="simulated seconds of the closed-loop walk (default 60)")
    parser.add_argument("--ik-every", type=int, default=1, metavar="N",
                        help="closed loop: solve the IK every N ticks (default 1)")
    parser.add_argument("--scenario", default="slip-recover", choices=PLANT_SCENARIOS,
                        help="both plants: the pair-loop scenario (default slip-recover)")
    parser.add_argument("--repeat", type=int, default=3, metavar="N",
                        help="both plants: runs per plant, medians reported (default 3)")
    if not any(a.dest == "json" for a in parser._actions):
        parser.add_argument("--json", type=str, default=None, help="write the results as JSON")


PLANT_SCENARIOS = ("slip-recover", "slip-recover-r1", "step-error", "turn", "symmetric")
FIGURES = ("settle_s", "max_abs_rel_disp_true_m", "min_zmp_margin_m", "zmp_inside_support_ratio",
           "fell", "would_have_fallen", "mass_est_kg", "slips_detected")


def _stats_ms(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples) * 1e3
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "n": int(len(a))}


def _walking_sim():
    """A SimPair walking the symmetric plan open loop (commands from the model plant)."""
    from controller import scenarios
    from controller.model import AXES, coupled_zmp_model
    from robots.sim import SimPair, SimParams
    from robots.sim_body import BodyCommand
    spec = scenarios.scenario("symmetric")
    model = scenarios.run(spec)
    plan, _ = scenarios.walk_plan(spec)
    start = scenarios.initial_state(spec.pair)
    zmp0 = np.stack([coupled_zmp_model(spec.pair, ax).zmp(start[ax]) for ax in AXES], axis=1)
    sp = SimParams(pair=spec.pair)
    off = np.array([sp.rest_distance_m - spec.pair.distance_m, 0.0])
    sim = SimPair(sp, initial_zmp_m=zmp0 + np.vstack([0 * off, off]))
    for r in (0, 1):
        steps = [dataclasses.replace(f, x_m=f.x_m + off[0] * r) for f in plan.footsteps
                 if f.robot == r]
        sim.apply_command(r, BodyCommand(footsteps=tuple(steps)))
    return sim, model, off


def run_bench_sim(args: argparse.Namespace) -> dict:
    from robots.sim_body import BodyCommand
    from server.app.cmd_sim import headless_spec
    from server.runs.paper_run import run_paper_scenario
    ticks = int(getattr(args, "sim_ticks", 600))
    sim, model, off = _walking_sim()
    step_t, ik_t = [], []
    k_max = len(model.t_s) - 1
    for k in range(ticks):
        j = min(k, k_max)
        for r in (0, 1):
            pos = model.com_m[j, r] + (off if r == 1 else 0.0)
            sim.apply_command(r, BodyCommand(com_pos_m=pos))
        t0 = time.perf_counter()
        sim.step()
        step_t.append(time.perf_counter() - t0)
        for b in sim.bodies:
            t0 = time.perf_counter()
            b.solve_ik(sim.hand_targets(b.robot))
            ik_t.append(time.perf_counter() - t0)
    duration = float(getattr(args, "sim_duration", 60.0))
    spec = headless_spec(duration, {})
    ik_every = int(getattr(args, "ik_every", 1))
    wall0 = time.perf_counter()
    res = run_paper_scenario(spec, "sim", clock=time.perf_counter, ik_every_ticks=ik_every)
    wall = time.perf_counter() - wall0
    m = res.metrics
    out = {
        "sim_step": _stats_ms(step_t),
        "ik_per_robot": _stats_ms(ik_t),
        "closed_loop": {
            "scenario": "symmetric", "n_steps": spec.n_steps,
            "duration_s": m["duration_s"], "loop_wall_s": m["sim_wall_s"],
            "total_wall_s": wall, "realtime_factor": m["realtime_factor"],
            "realtime_factor_total": m["duration_s"] / wall,
            "meets_20x": bool(m["realtime_factor"] >= 20.0),
            "ik_every_ticks": ik_every,
            "max_rel_disp_m": m["max_rel_disp_m"], "rel_pose_err_max_m": m["rel_pose_err_max_m"],
            "would_have_fallen": m["would_have_fallen"],
        },
    }
    out["plants"] = both_plants(str(getattr(args, "scenario", "slip-recover")),
                                int(getattr(args, "repeat", 3)))
    # the figures depend on the interpreter's build (server/bench/interpreter.py)
    out["python"] = {"version": platform.python_version(),
                     "executable": os.path.realpath(sys.executable)}
    _print(out)
    return out


def _pair_spec(name: str):
    from server.runs.pair_run import PairScenario, pair_scenario
    return PairScenario("symmetric") if name == "symmetric" else pair_scenario(name)


class _LoopClocks:
    """The loop's wall clock (``time.perf_counter``) that also notes the thread's CPU time at
    its first and last reading: the loop's CPU time over the same span as its wall time."""

    def __init__(self) -> None:
        self.cpu_first_s: float | None = None
        self.cpu_last_s = 0.0

    def __call__(self) -> float:
        self.cpu_last_s = time.thread_time()
        if self.cpu_first_s is None:
            self.cpu_first_s = self.cpu_last_s
        return time.perf_counter()


def plant_run(name: str, plant: str) -> dict:
    """One ``name`` run through the pair loop over ``plant``: wall and CPU real-time factors
    of the loop (the server's tick included), the plant's own, and the acceptance figures."""
    from server.runs.pair_run import run_pair_scenario
    clocks = _LoopClocks()
    m = run_pair_scenario(_pair_spec(name), plant, clock=clocks).metrics
    cpu = clocks.cpu_last_s - (clocks.cpu_first_s or 0.0)
    row = {k: m.get(k) for k in FIGURES if k in m}
    row.update(realtime_factor=m["realtime_factor"], cpu_realtime_factor=m["duration_s"] / cpu,
               plant_realtime_factor=m.get("plant_realtime_factor"), duration_s=m["duration_s"])
    return row


def startup_s(name: str, plant: str) -> float:
    """The start-up of ``tandem scenario NAME --plant PLANT`` (s): a fresh process's wall time
    to its exit less its loop's (``sim_wall_s``), so imports, kernels and model builds."""
    import subprocess
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory(prefix="tandem_bench_sim_") as tmp:
        path = Path(tmp) / "m.json"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "server.app.cli", "scenario", name, "--plant",
                        plant, "--no-progress", "--json", str(path)], check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        return wall - float(json.loads(path.read_text())["sim_wall_s"])


def both_plants(name: str, repeat: int) -> dict:
    """Both plants side by side on ``name``: per plant the medians of ``repeat`` runs (and
    their spread) and the medians of ``repeat`` start-ups."""
    from server.runs.plants import LOCKSTEP_PLANTS
    if name not in PLANT_SCENARIOS:
        raise ValueError(f"--scenario must be one of {', '.join(PLANT_SCENARIOS)}")
    if not 1 <= repeat <= 20:
        raise ValueError("--repeat must be in [1, 20]")
    out: dict = {"scenario": name, "repeat": repeat}
    for plant in LOCKSTEP_PLANTS:
        runs = [plant_run(name, plant) for _ in range(repeat)]
        row = dict(runs[0])
        for k in ("realtime_factor", "cpu_realtime_factor", "plant_realtime_factor"):
            vals = [r[k] for r in runs if r.get(k) is not None]
            if vals:
                row[k] = float(np.median(vals))
                row[k + "_runs"] = vals
        starts = [startup_s(name, plant) for _ in range(repeat)]
        row["startup_s"], row["startup_s_runs"] = float(np.median(starts)), starts
        out[plant] = row
    return out


def _print(out: dict) -> None:
    s, ik, cl = out["sim_step"], out["ik_per_robot"], out["closed_loop"]
    print(f"simulator step {s['median_ms']:.3f} ms median ({s['p99_ms']:.3f} p99); IK per robot "
          f"{ik['median_ms']:.3f} ms ({ik['p99_ms']:.3f}); {cl['scenario']} closed loop "
          f"{cl['realtime_factor']:.1f}× real time")
    from server.runs.plants import LOCKSTEP_PLANTS
    pl = out["plants"]
    print(f"{pl['scenario']} through the pair loop, medians of {pl['repeat']} "
          f"(Python {out['python']['version']}, {out['python']['executable']}):")
    print(f"{'plant':8s} {'wall ×':>7s} {'CPU ×':>7s} {'plant ×':>8s} {'start-up s':>10s} "
          f"{'settle s':>8s} {'max|Δ| mm':>9s} {'ZMP inside':>10s} fell")
    for plant in LOCKSTEP_PLANTS:
        r = pl[plant]
        plant_x, settle = r.get("plant_realtime_factor"), r.get("settle_s")
        plant_x = "–" if plant_x is None else f"{plant_x:.1f}"
        settle = "–" if settle is None else f"{settle:.2f}"
        print(f"{plant:8s} {r['realtime_factor']:7.1f} {r['cpu_realtime_factor']:7.1f} "
              f"{plant_x:>8s} {r['startup_s']:10.2f} {settle:>8s} "
              f"{r['max_abs_rel_disp_true_m'] * 1e3:9.1f} "
              f"{r.get('zmp_inside_support_ratio', float('nan')):10.3f} "
              f"{r.get('fell', r.get('would_have_fallen'))}")


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    add_arguments(p)
    print(json.dumps(run_bench_sim(p.parse_args()), indent=1))
