"""``tandem bench plan``: the global planner's time over random start/goal pairs (fixed seed)
in the default demo room and a cluttered room, and replanning after a moved obstacle.

Starts and goals are drawn uniformly (x, y in the bounds, any heading) until the pair's
footprint keeps the planner's clearance there. Per room: the first path's time, the final
time (anytime budget spent or nothing left to improve), the found ratio, the walking time of
the paths and the share of it the anytime improvement saved over the first path.
Replanning: from the pose a third of the way along each path found in the demo room, with
the bench moved by a random offset (up to ±0.4 m, the pose still clear of it), to the same
goal. Numbers only (median, p95, max); issue 21 item 5's targets: first path median
≤ 0.2 s, replanning median ≤ 0.1 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.global_planner import GlobalPlannerParams, plan_path
from controller.global_planner_check import FootprintChecker
from controller.global_planner_walk import path_walk
from controller.world import Obstacle, World
from server.app.world_file import CLUTTERED_ROOM, DEMO_ROOM, load_world


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pairs", type=int, default=20, help="start/goal pairs per room")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", type=float, default=None, metavar="S",
                   help="anytime budget per plan (s; default the planner's)")
    p.add_argument("--moved", default="bench", help="the demo room's obstacle that moves")


def _params() -> GlobalPlannerParams:
    """What the server plans with (server.pair.path_following.follow_params)."""
    from server.pair.path_following import follow_params
    from server.pair.setup import Setup
    return follow_params(Setup())


def random_pose(world: World, checker: FootprintChecker, rng: np.random.Generator,
                tries: int = 10_000) -> tuple[float, float, float]:
    """A pose drawn uniformly whose footprint keeps the checker's clearance."""
    (x0, y0), (x1, y1) = world.bounds
    for _ in range(tries):
        pose = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)),
                float(rng.uniform(-np.pi, np.pi)))
        if checker.valid(np.array([pose]))[0]:
            return pose
    raise ValueError("no clear pose found in the room")


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0, "median": None, "p95": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max())}


def _line(name: str, s: dict) -> str:
    if not s["n"]:
        return f"  {name:<26} (none)"
    return (f"  {name:<26} median {s['median']:.3f}  p95 {s['p95']:.3f}  max {s['max']:.3f}"
            f"  (n {s['n']})")


def bench_room(world: World, params: GlobalPlannerParams, pairs: int, rng: np.random.Generator,
               budget: float | None) -> tuple[dict, list[tuple]]:
    """Plan ``pairs`` random start/goal pairs; the summary and the (start, goal, plan) runs."""
    checker = FootprintChecker(world, params.footprint, params.clearance_m + params.margin_m)
    runs, first, final, walk, gain = [], [], [], [], []
    for _ in range(pairs):
        start, goal = random_pose(world, checker, rng), random_pose(world, checker, rng)
        plan = plan_path(world, start, goal, params, time_budget_s=budget)
        runs.append((start, goal, plan))
        if plan.found:
            first.append(plan.first_path_s)
            walk.append(plan.walk_time_s)
            gain.append(1.0 - plan.walk_time_s / plan.first_walk_time_s)
        final.append(plan.plan_time_s)
    found = sum(1 for *_, p in runs if p.found)
    reasons = sorted({p.reason for *_, p in runs if not p.found})
    return ({"found_ratio": found / max(1, pairs), "first_path_s": _stats(first),
             "final_s": _stats(final), "walk_time_s": _stats(walk),
             "walk_time_saved_ratio": _stats(gain), "no_path_reasons": reasons},
            runs)


def bench_replan(world: World, params: GlobalPlannerParams, runs: list[tuple], moved: str,
                 rng: np.random.Generator, budget: float | None) -> dict:
    """Replan from a third of the way along each found path with ``moved`` shifted."""
    base = world.obstacle(moved)
    first, final, found, n = [], [], 0, 0
    for start, goal, plan in runs:
        if not plan.found:
            continue
        walk = path_walk(plan.path, params.planner)
        pose = tuple(map(float, walk[len(walk) // 3]))
        for _ in range(50):
            off = rng.uniform(-0.4, 0.4, 2)
            shifted = World(world.bounds, world.obstacles).with_obstacle(
                Obstacle(moved, tuple((x + off[0], y + off[1]) for x, y in base.polygon)))
            ck = FootprintChecker(shifted, params.footprint, params.clearance_m)
            if ck.valid(np.array([pose, goal])).all():
                break
        else:
            continue
        t0 = time.perf_counter()
        re = plan_path(shifted, pose, goal, params, time_budget_s=budget)
        final.append(time.perf_counter() - t0)
        n += 1
        if re.found:
            found += 1
            first.append(re.first_path_s)
    return {"found_ratio": found / max(1, n), "first_path_s": _stats(first),
            "final_s": _stats(final)}


def run_bench_plan(args: argparse.Namespace) -> dict:
    if args.pairs < 1:
        raise ValueError(f"--pairs must be at least 1; got {args.pairs}")
    params = _params()
    rng = np.random.default_rng(args.seed)
    report: dict = {"pairs": args.pairs, "seed": args.seed, "clearance_m": params.clearance_m,
                    "time_budget_s": params.time_budget_s if args.budget is None else args.budget}
    demo = load_world(DEMO_ROOM)
    warm = plan_path(demo, (1.0, 2.0, 0.0), (5.3, 2.0, 0.0), params, time_budget_s=0.0)
    report["warm_up_s"] = warm.plan_time_s
    print(f"tandem bench plan: {args.pairs} random start/goal pairs per room, seed {args.seed}; "
          f"times in s (first-call warm-up {warm.plan_time_s:.3f} s, not counted)")
    demo_runs = []
    for name, path in (("demo_room", DEMO_ROOM), ("cluttered_room", CLUTTERED_ROOM)):
        world = load_world(path)
        summary, runs = bench_room(world, params, args.pairs, rng, args.budget)
        report[name] = summary
        demo_runs = runs if name == "demo_room" else demo_runs
        print(f"{name}: found {summary['found_ratio']:.0%}"
              + (f" (no path: {'; '.join(summary['no_path_reasons'])})"
                 if summary["no_path_reasons"] else ""))
        for key in ("first_path_s", "final_s", "walk_time_s", "walk_time_saved_ratio"):
            print(_line(key, summary[key]))
    rep = bench_replan(demo, params, demo_runs, args.moved, rng, args.budget)
    report["replan_moved_obstacle"] = rep
    print(f"replanning in demo_room after moving {args.moved!r}: found {rep['found_ratio']:.0%}")
    for key in ("first_path_s", "final_s"):
        print(_line(key, rep[key]))
    return report
