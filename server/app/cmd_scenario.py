"""``tandem scenario NAME``: the §8.1 simulations (Fig. 9–14), headless, with metrics and plot."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any, Callable, Iterable

from controller import scenarios

SUITES = ("goals", "walk", "door")


class _NoBar:
    """What a tqdm bar does under ``--no-progress``: nothing (and tqdm is not imported)."""

    total = n = 0

    def __init__(self, iterable: Iterable[Any] = ()) -> None:
        self._iterable = iterable

    def __iter__(self):
        return iter(self._iterable)

    def refresh(self) -> None:
        pass

    def reset(self) -> None:
        pass

    def close(self) -> None:
        pass

    def set_postfix_str(self, s: str) -> None:
        pass

    def write(self, s: str) -> None:
        print(s)


def _bar(args: argparse.Namespace, iterable: Iterable[Any] = (), **kwargs: Any) -> Any:
    """A tqdm progress bar over ``iterable`` (tqdm's arguments), or :class:`_NoBar`."""
    if args.no_progress:
        return _NoBar(iterable)
    from tqdm import tqdm
    return tqdm(iterable or None, **kwargs)


def parse_sets(items: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="run a §8.1 validation scenario headless")
    from server.runs.pair_run import PAIR_SCENARIOS
    from server.runs.plants import PLANTS
    p.add_argument("name", choices=scenarios.SCENARIOS + PAIR_SCENARIOS + SUITES,
                   help="a §8.1 scenario (the paper's runs, FSM off), a recovery scenario "
                        f"({', '.join(PAIR_SCENARIOS)}), the goal suite (goals), a velocity "
                        "walk (walk) or the demo room's door and bench (door) through the "
                        "server's own pair loop")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (e.g. q_d=1e-3, load_mass_kg=2, "
                        "constrain_rel_disp=true); for walk: vx, vy (m/s), wz (rad/s), "
                        "duration_s, tail_s; for goals: budget_s (every goal's time); "
                        "repeatable")
    p.add_argument("--goals", metavar="NAME[,NAME]",
                   help="goals: run these goals only (default: all)")
    p.add_argument("--check", action="store_true",
                   help="goals, walk: exit 1 when a target is missed")
    p.add_argument("--plant", choices=PLANTS, default="model",
                   help="what the controller drives: the ideal coupled model, the kinematic "
                        "simulator of the two NAOs (robots/sim.py), or their rigid-body physics "
                        "(MuJoCo, robots/physics; the recovery scenarios and symmetric)")
    p.add_argument("--json", type=Path, help="write the metrics as JSON")
    p.add_argument("--plot", type=Path, help="write the paper-style figure (PNG)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--compare", type=Path, metavar="JSON",
                   help="goals: with --plot, another plant's goals JSON drawn beside this run")
    p.add_argument("--from", dest="from_json", type=Path, metavar="JSON",
                   help="goals: report (table, --check, --plot) a goals JSON written before "
                        "instead of running")
    p.set_defaults(func=run_scenario)


def run_scenario(args: argparse.Namespace) -> int:
    from server.runs.pair_run import PAIR_SCENARIOS
    if args.name == "door":
        return run_door(args)
    if args.name in SUITES:
        return run_goals(args) if args.name == "goals" else run_walk(args)
    if args.goals or args.check or args.compare or args.from_json:
        raise ValueError("--goals, --check, --compare and --from are for the goals and walk "
                         "runs")
    if args.name in PAIR_SCENARIOS:
        return run_pair(args)
    if args.plant == "mujoco":
        if args.name != "symmetric":
            raise ValueError(f"--plant mujoco runs symmetric and {', '.join(PAIR_SCENARIOS)}; "
                             f"the other §8.1 scenarios need the model or sim plant")
        return run_pair(args)
    spec = scenarios.apply_overrides(scenarios.scenario(args.name), parse_sets(args.set))
    bar = _bar(args, total=1, desc=args.name, unit="tick", leave=False)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    from server.runs.paper_run import run_paper_scenario
    wall0 = time.perf_counter()
    result = run_paper_scenario(spec, args.plant, clock=time.perf_counter, progress=progress)
    wall = time.perf_counter() - wall0
    bar.close()
    m = dict(result.metrics)
    m["scenario"] = args.name
    m["plant"] = args.plant
    m["controller"] = spec.mpc.controller
    m["wall_s"] = wall   # includes building the controller and, for slips, the nominal run
    print(f"{args.name}: max|Δ| = {m['max_rel_disp_m'] * 100:.2f} cm, final |Δ| = "
          f"{m['final_rel_disp_m'] * 100:.2f} cm, ZMP error max = "
          f"{m['robot1']['zmp_err_max_m'] * 1000:.1f} / {m['robot2']['zmp_err_max_m'] * 1000:.1f} mm,"
          f" robot 2 backward = {m['robot2_backward_m'] * 1000:.1f} mm, solve median "
          f"{m.get('solve_ms_median', float('nan')):.3f} ms, fallbacks {m['fallbacks']}, "
          f"{m['realtime_factor']:.0f}× real time")
    if args.json:
        args.json.write_text(json.dumps(m, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        from server.runs.figures import plot_scenario
        bounds = (spec.mpc.rel_disp_min_m, spec.mpc.rel_disp_max_m) \
            if spec.mpc.constrain_rel_disp else None
        plot_scenario(result.t_s, result.com_m[:, :, 0], result.zmp_m[:, :, 0],
                      result.zmp_ref_m[:, :, 0], result.rel_disp_m, args.name, args.plot,
                      bounds, result.zmp_ref_planned_m[:, :, 0])
        print(f"wrote {args.plot}")
    return 0


def run_pair(args: argparse.Namespace) -> int:
    """A recovery scenario through the server's pair loop (server/pair_run.py)."""
    from server.runs import pair_run
    if args.set:
        raise ValueError(f"--set is not supported for {args.name}")
    bar = _bar(args, total=1, desc=args.name, unit="tick", leave=False)

    def progress(done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.refresh()

    spec = pair_run.PairScenario("symmetric") if args.name == "symmetric" \
        else pair_run.pair_scenario(args.name)          # symmetric: the 10-step walk, undisturbed
    res = pair_run.run_pair_scenario(spec, args.plant, progress=progress)
    bar.close()
    m = res.metrics
    settle = "never" if m["settle_s"] is None else f"{m['settle_s']:.2f} s"
    margin = m["min_zmp_margin_m"]
    print(f"{args.name} ({args.plant}): settle {settle}, max|Δ| true "
          f"{m['max_abs_rel_disp_true_m'] * 100:.2f} cm, arm-limit ticks {m['arm_limit_ticks']}, "
          f"FSM transitions {m['fsm_transitions']}, slips detected {m['slips_detected']}, "
          f"would have fallen {m['would_have_fallen']}, min ZMP margin "
          f"{'n/a' if margin is None else f'{margin * 1000:.1f} mm'}, mass est "
          f"{m['mass_est_kg']:.3f} kg, {m['realtime_factor']:.1f}× real time"
          + (f", fell {m['fell']}, ZMP inside {m['zmp_inside_support_ratio']:.3f}"
             if "fell" in m else ""))
    if args.json:
        args.json.write_text(json.dumps(m, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        pair_run.plot_recovery(res, args.plot, f"{args.name} through the {args.plant} plant")
        print(f"wrote {args.plot}")
    return 0


def _tick_bar(bar: Any) -> "Callable[[int, int], None]":
    def progress(done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.refresh()
    return progress


def run_goals(args: argparse.Namespace) -> int:
    """``tandem scenario goals``: the goal suite through the server's pair loop."""
    from server.runs import goal_report, goal_suite
    if args.from_json:
        report = json.loads(args.from_json.read_text())
        if "goals" not in report:
            raise ValueError(f"{args.from_json} is not a goals report (no 'goals' key)")
        print(goal_report.goal_table(report["goals"]))
        print(goal_report.summary_text(report["summary"]))
        again = argparse.Namespace(**{**vars(args), "json": None})     # it is written
        return _write(again, report, goal_report.figure_runs(report, args.compare), "goals")
    goals = goal_suite.with_sets(goal_suite.select_goals(args.goals), parse_sets(args.set))
    results = []
    outer = _bar(args, goals, desc=f"goals ({args.plant})", unit="goal")
    inner = _bar(args, total=1, desc="ticks", unit="tick", leave=False)
    wall0 = time.perf_counter()
    for g in outer:
        outer.set_postfix_str(g.name)
        inner.reset()
        r = goal_suite.run_goal(g, args.plant, progress=_tick_bar(inner))
        results.append(r)
        outer.write(goal_report.goal_line(r))
    inner.close()
    wall = time.perf_counter() - wall0
    report = goal_report.suite_report(results, args.plant, wall)
    print(goal_report.goal_table(results))
    print(goal_report.summary_text(report["summary"]))
    return _write(args, report, goal_report.figure_runs(report, args.compare), "goals")


def run_walk(args: argparse.Namespace) -> int:
    """``tandem scenario walk --set vx=… --set vy=… --set wz=… --set duration_s=…``."""
    from server.runs import goal_report, walk_run
    walk = walk_run.Walk.from_sets(parse_sets(args.set))
    bar = _bar(args, total=1, desc=walk.name, unit="tick", leave=False)
    wall0 = time.perf_counter()
    r = walk_run.run_walk(walk, args.plant, progress=_tick_bar(bar))
    bar.close()
    report = goal_report.walk_report(r, args.plant, time.perf_counter() - wall0)
    print(goal_report.walk_text(r, report["summary"]))
    return _write(args, report, None, "walk")


def run_door(args: argparse.Namespace) -> int:
    """``tandem scenario door --plant sim|mujoco``: through the demo room's door and around
    its bench, the path planned and followed as live (server/runs/door_run.py)."""
    from server.runs.door_run import TARGETS
    from server.runs.door_run import run_door as door
    if args.set or args.goals or args.compare or args.from_json or args.plot:
        raise ValueError("door takes --plant, --json and --check only")
    bar = _bar(args, total=1, desc=f"door ({args.plant})", unit="tick", leave=False)
    r = door(args.plant, progress=_tick_bar(bar))
    bar.close()
    path = (f"path {r['path_length_m']:.2f} m, {r['path_turn_rad']:.2f} rad, {r['waypoints']} "
            f"waypoints, planned in {r['plan_time_s']:.3f} s, clearance "
            f"{r['path_min_clearance_m']:.3f} m" if r["path_found"] else
            f"no path: {r['path_reason']}")
    print(f"door ({args.plant}): reached {r['reached']} (centre {r['centre_err_m'] * 100:.2f} cm, "
          f"yaw {r['yaw_err_rad']:.3f} rad), fell {r['fell']}, min true clearance "
          f"{r['min_true_clearance_m']:.3f} m (target ≥ {TARGETS['min_true_clearance_m']}), "
          f"{r['duration_s']:.1f} s; {path}; replans {r['replans']}; targets met "
          f"{r['targets_met']}")
    if args.json:
        args.json.write_text(json.dumps(r, indent=1))
        print(f"wrote {args.json}")
    return 1 if args.check and not r["targets_met"] else 0


def _write(args: argparse.Namespace, report: dict, compare: dict | None, kind: str) -> int:
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        from server.runs.figures import plot_goal_suite, plot_walk
        if kind == "goals":
            plot_goal_suite(report, args.plot, compare)
        else:
            plot_walk(report, args.plot)
        print(f"wrote {args.plot}")
    return 1 if args.check and not report["summary"]["all_met"] else 0
