"""``tandem bench sim``: simulator step and per-robot IK timings (median, p99, ms), and a
closed-loop §8.1 walk through the simulator with its real-time factor. Called by
``server.app.cmd_bench`` through ``add_arguments`` and ``run_bench_sim``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-ticks", type=int, default=600,
                        help="simulator steps to time (default 600)")
    parser.add_argument("--sim-duration", type=float, default=60.0, metavar="S",
                        help="simulated seconds of the closed-loop walk (default 60)")
    parser.add_argument("--ik-every", type=int, default=1, metavar="N",
                        help="closed loop: solve the IK every N ticks (default 1)")
    if not any(a.dest == "json" for a in parser._actions):
        parser.add_argument("--json", type=str, default=None, help="write the results as JSON")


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
    path = getattr(args, "json", None)
    if path:
        with open(path, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    add_arguments(p)
    print(json.dumps(run_bench_sim(p.parse_args()), indent=1))
