"""``tandem sim``: the simulated pair on Zenoh behind two ordinary bridges (``server.app.sim_node``):
the kinematic simulator, or with ``--physics mujoco`` the rigid-body physics (``robots/physics``).
``--headless``: a lockstep run of the kinematic simulator that walks the pair forward under the
centralized controller (the symmetric §8.1 walk, repeated to fill ``--duration``) and prints
a summary."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

from tqdm import tqdm

from controller import scenarios
from server.app.cmd_scenario import parse_sets


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="kinematic simulator of the two NAOs and the object")
    p.add_argument("--headless", action="store_true", help="lockstep run, no transport")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="--headless: simulated seconds to walk (default 10); "
                        "otherwise stop after S wall-clock seconds (default: run until Ctrl-C)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="scenario parameter override, as for `tandem scenario`")
    p.add_argument("--json", type=Path, help="write the summary as JSON")
    p.add_argument("--no-progress", action="store_true")
    from server.app.process import add_cpus_argument, add_zenoh_arguments
    add_zenoh_arguments(p, None)
    add_cpus_argument(p)
    p.add_argument("--rate", type=float, default=None,
                   help="simulation rate in real time (Hz; default 60, physics 180)")
    p.add_argument("--physics", choices=("kinematic", "mujoco"), default="kinematic",
                   help="the kinematic simulator (robots/sim.py) or rigid-body physics in "
                        "MuJoCo (robots/physics/), both behind the same bridges")
    from server.app.cmd_serve import add_world_argument
    add_world_argument(p)     # the obstacles as bodies; later worlds come from the server
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run_sim)


def run_sim_node(args: argparse.Namespace) -> int:
    """The simulated pair on Zenoh, standing in for the two bridges, in real time."""
    from server.app.cmd_serve import world_or_exit
    from server.app.process import SERVER, describe_links, open_node, start_process, zenoh_config
    from server.app.sim_node import SimNode
    world = world_or_exit(args, "sim")
    stop = start_process(args.log_level, "tandem.sim", args.cpus)       # the robot side
    cfg = zenoh_config(args, None, "sim", robot_side=True)
    with open_node(args, "sim", cfg, (SERVER,)) as node:
        from server.app.sim_node import PHYSICS_RATE_HZ
        rate = args.rate or (PHYSICS_RATE_HZ if args.physics == "mujoco" else 60.0)
        sim = SimNode(node, rate_hz=rate, physics=args.physics, world=world)
        print(f"tandem sim: pair {args.pair!r} ({args.physics}, {rate:g} Hz), Zenoh "
              f"{describe_links(args)}", flush=True)
        sim.run(stop, args.duration)
    return 0


def headless_spec(duration_s: float, overrides: dict[str, str]) -> scenarios.ScenarioSpec:
    """The symmetric walk with as many steps as fit in ``duration_s``."""
    if not (math.isfinite(duration_s) and 1.0 <= duration_s <= 3600.0):
        raise ValueError(f"--duration must be in [1, 3600] s; got {duration_s!r}")
    spec = scenarios.apply_overrides(scenarios.scenario("symmetric"), overrides)
    g = spec.gait
    fixed = g.initial_hold_s + g.final_hold_s + 2 * g.double_support_s + g.single_support_s
    n = max(1, min(200, int((duration_s - fixed - spec.tail_s) / g.step_period_s)))
    return dataclasses.replace(spec, n_steps=n)


def run_sim(args: argparse.Namespace) -> int:
    if not args.headless:
        return run_sim_node(args)
    if args.physics != "kinematic":
        raise ValueError("--headless runs the kinematic simulator; for physics use "
                         "`tandem bench physics`")
    from server.runs.paper_run import run_paper_scenario
    spec = headless_spec(10.0 if args.duration is None else args.duration, parse_sets(args.set))
    bar = tqdm(total=1, desc="sim", unit="tick", disable=args.no_progress, leave=False)

    def progress(done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.refresh()

    result = run_paper_scenario(spec, "sim", clock=time.perf_counter, progress=progress)
    bar.close()
    m = dict(result.metrics)
    m["n_steps"] = spec.n_steps
    print(f"sim: {m['duration_s']:.1f} s walked ({spec.n_steps} steps, "
          f"{result.com_m[-1, 0, 0]:.3f} m), max|Δ| {m['max_rel_disp_m'] * 1000:.1f} mm, "
          f"min ZMP margin {m['min_zmp_margin_m'] * 1000:.1f} mm, would have fallen: "
          f"{m['would_have_fallen']}, arm-limit ticks {m['arm_limit_ticks']}, IK failures "
          f"{m['ik_failures']}, rel. pose error max {m['rel_pose_err_max_m'] * 1000:.2f} mm, "
          f"mass error {(m['mass_err_kg'] if m['mass_err_kg'] is not None else math.nan) * 1000:.0f} g, {m['realtime_factor']:.1f}× real time")
    if args.json:
        args.json.write_text(json.dumps(m, indent=1))
        print(f"wrote {args.json}")
    return 0
