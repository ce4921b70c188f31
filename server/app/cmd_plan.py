"""``tandem plan --world FILE --from X,Y,YAW --to X,Y,YAW [--json F] [--plot F.png]``: the
global path of the pair's footprint through a world (controller.global_planner).

Prints and writes ``found``, ``path`` (object-centre poses [x m, y m, yaw rad]), ``length_m``,
``turn_rad``, ``plan_time_s``, ``min_clearance_m`` and ``reason`` (when no path exists), plus
``first_path_s``, ``walk_time_s`` and ``expansions``. Exit 0 with a path, 1 without one, 2 on
bad input (a clear message naming the field).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from server.app.world_file import DEMO_ROOM


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan the pair's path through a world file (global planner)")
    p.add_argument("--world", type=Path, default=DEMO_ROOM,
                   help="the world file (JSON; default: assets/worlds/demo_room.json)")
    p.add_argument("--from", dest="start", required=True, metavar="X,Y,YAW",
                   help="the object centre's start pose (m, m, rad)")
    p.add_argument("--to", dest="goal", required=True, metavar="X,Y,YAW",
                   help="the goal pose (m, m, rad)")
    p.add_argument("--json", type=Path, help="write the plan as JSON")
    p.add_argument("--plot", type=Path, help="draw room, obstacles, path and footprints (PNG)")
    p.add_argument("--budget", type=float, default=None, metavar="S",
                   help="anytime improvement budget (s; default the planner's)")
    p.add_argument("--clearance", type=float, default=None, metavar="M",
                   help="clearance kept to obstacles and walls (m; default the server's)")
    p.set_defaults(func=run)


def parse_pose(text: str, flag: str) -> tuple[float, float, float]:
    """``X,Y,YAW`` (m, m, rad) as three finite numbers; ValueError naming ``flag``."""
    parts = [s.strip() for s in str(text).split(",")]
    if len(parts) != 3:
        raise ValueError(f"{flag} expects X,Y,YAW (m, m, rad); got {text!r}")
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        raise ValueError(f"{flag} expects three numbers X,Y,YAW; got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{flag} must be finite; got {text!r}")
    return values                                    # type: ignore[return-value]


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from controller.global_planner import plan_path, plan_to_json
    from server.app.world_file import load_world
    from server.pair.path_following import follow_params
    from server.pair.setup import Setup

    start, goal = parse_pose(args.start, "--from"), parse_pose(args.goal, "--to")
    world = load_world(args.world)
    params = follow_params(Setup())          # what `tandem serve --world` plans with
    if args.clearance is not None:
        params = replace(params, clearance_m=args.clearance)
    plan = plan_path(world, start, goal, params, time_budget_s=args.budget)
    report = plan_to_json(plan)
    text = json.dumps(report, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
        print(f"wrote {args.json}")
    if args.plot:
        plot_plan(world, plan, params, args.plot)
        print(f"wrote {args.plot}")
    return 0 if plan.found else 1


def plot_plan(world, plan, params, path: Path, every_s: float = 9.0) -> None:
    """Draw the room (bounds, obstacles by name), the object centre's walked path, its
    waypoints and the footprint (robots and object) every ``every_s`` of walking (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from controller.footprint import pair_footprint
    from controller.global_planner_walk import path_walk

    (x0, y0), (x1, y1) = world.bounds
    fig, ax = plt.subplots(figsize=(7.5, 7.5 * (y1 - y0) / (x1 - x0) + 0.6))
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=2, color="k"))
    for ob in world.obstacles:
        pts = np.array(ob.polygon)
        ax.fill(pts[:, 0], pts[:, 1], color="0.55", zorder=2)
        c = pts.mean(axis=0)
        ax.text(c[0], c[1], ob.name, ha="center", va="center", fontsize=7, zorder=7,
                bbox={"boxstyle": "round,pad=0.15", "fc": "w", "ec": "none", "alpha": 0.8})
    if plan.found:
        walk = path_walk(plan.path, params.planner)
        colours = ("tab:blue", "tab:orange", "tab:green")
        every = max(1, int(round(every_s / params.step_period_s)))
        for k in range(0, len(walk), every):          # along the walk: outlines
            for n, poly in enumerate(pair_footprint(tuple(walk[k]), params.footprint)):
                closed = np.vstack([poly, poly[:1]])
                ax.plot(closed[:, 0], closed[:, 1], lw=0.5, zorder=4, color=colours[n],
                        alpha=0.6)
        for pose in plan.path:                         # at the waypoints: filled
            for n, poly in enumerate(pair_footprint(tuple(pose), params.footprint)):
                ax.fill(poly[:, 0], poly[:, 1], zorder=4, alpha=0.45, fc=colours[n],
                        ec=colours[n])
        for n, what in enumerate(("robot 1", "robot 2", "object")):
            ax.fill([], [], alpha=0.45, fc=colours[n],
                    label=f"{what} (filled at the waypoints, outlined every {every_s:g} s)")
        ax.plot(walk[:, 0], walk[:, 1], "-", color="tab:red", lw=1.5, zorder=5,
                label="object centre (as walked)")
        way = np.array(plan.path)
        ax.plot(way[:, 0], way[:, 1], "o", color="tab:red", ms=3, zorder=6, label="waypoints")
        title = (f"{len(plan.path)} waypoints, {plan.length_m:.2f} m, turn {plan.turn_rad:.2f} rad, "
                 f"walk {plan.walk_time_s:.0f} s; planned in {plan.plan_time_s:.2f} s "
                 f"(first {plan.first_path_s:.2f} s); min clearance {plan.min_clearance_m:.3f} m")
        ax.legend(loc="lower left", fontsize=7)
    else:
        title = f"no path: {plan.reason}"
    ax.set_title(title, fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(x0 - 0.1, x1 + 0.1)
    ax.set_ylim(y0 - 0.1, y1 + 0.1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
