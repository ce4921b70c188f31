"""``tandem sweep SCENARIO``: a recovery scenario over a grid or a Latin-hypercube sample of
tunables and disturbances, in parallel (local processes or a Dask cluster), resumable."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm


def register(sub: argparse._SubParsersAction) -> None:
    from server.runs.plants import PLANTS
    from server.runs.sweep_space import PARAMETERS, SETTLE_TARGET_S
    p = sub.add_parser(
        "sweep", help="run a recovery scenario over a grid or a sample of parameters",
        description="Parameters: " + ", ".join(PARAMETERS) + ". Each run ends as a line of the "
        "runs file (--runs); an interrupted sweep run again with the same arguments runs only "
        "the runs missing there.")
    p.add_argument("scenario", help="a recovery scenario of `tandem scenario` (slip-recover, "
                   "slip-recover-r1, step-error, turn, …) or symmetric (the walk undisturbed)")
    p.add_argument("--plant", choices=PLANTS, default="sim")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="vary NAME over N evenly spaced values (repeatable: every combination)")
    p.add_argument("--sample", action="append", default=[], metavar="NAME=LO:HI",
                   help="vary NAME over [LO, HI] by Latin-hypercube sampling (with --samples)")
    p.add_argument("--samples", type=int, default=0, metavar="N",
                   help="how many Latin-hypercube points")
    p.add_argument("--seed", type=int, default=0, help="the sample's and the runs' seed")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter every run sets (e.g. n_steps=4)")
    p.add_argument("--repeat", type=int, default=1, help="runs per point (each its own seed)")
    p.add_argument("--settle-target", type=float, default=SETTLE_TARGET_S, metavar="S",
                   help=f"a run whose settle_s is over S (or never) fails (default "
                        f"{SETTLE_TARGET_S:g} s)")
    p.add_argument("--workers", type=int, default=0,
                   help="local worker processes (default: one per core)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:port) instead")
    p.add_argument("--runs", type=Path, metavar="FILE",
                   help="the runs file, JSON lines (default: the --json file with .runs.jsonl)")
    p.add_argument("--json", type=Path, help="write the summary as JSON at the end")
    p.add_argument("--plot", type=Path, help="write the heat maps (PNG)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run_sweep)


def _runs_path(args: argparse.Namespace) -> Path:
    if args.runs:
        return args.runs
    if args.json:
        return args.json.with_suffix(".runs.jsonl")
    raise ValueError("give --json FILE (the runs go beside it) or --runs FILE")


def build(args: argparse.Namespace):
    """The :class:`~server.runs.sweep_exec.Sweep` the arguments define (ValueError if bad)."""
    from server.runs.sweep_exec import Sweep
    from server.runs.sweep_space import parse_fixed, parse_grid, parse_sample
    axes = tuple([parse_grid(g) for g in args.grid] + [parse_sample(s) for s in args.sample])
    if not axes:
        raise ValueError("give at least one --grid or --sample")
    if args.workers < 0:
        raise ValueError(f"--workers must be ≥ 0; got {args.workers}")
    if not args.settle_target > 0:
        raise ValueError(f"--settle-target must be > 0 s; got {args.settle_target}")
    fixed = tuple(parse_fixed(s) for s in args.set)
    return Sweep(args.scenario, args.plant, axes, fixed, args.samples, args.seed, args.repeat,
                 args.settle_target)


def run_sweep(args: argparse.Namespace) -> int:
    from server.runs import sweep_exec, sweep_summary
    sweep = build(args)
    jobs = sweep.jobs()
    path = _runs_path(args)
    header = sweep.header()
    done = sweep_exec.read_runs(path, header)
    todo = sweep_exec.pending(jobs, done)
    where = f"the Dask cluster at {args.cluster}" if args.cluster else "this machine"
    print(f"sweep {sweep.scenario} ({sweep.plant}): {len(jobs)} runs, {len(done)} in {path} "
          f"already, {len(todo)} to run on {where}", file=sys.stderr)
    sweep_exec.start_file(path, header)
    tqdm.monitor_interval = 0          # no monitor thread: the local workers are forked
    bar = tqdm(total=len(todo), desc="runs", unit="run", disable=args.no_progress,
               file=sys.stderr, smoothing=0.1)
    ok = [sum(r["success"] for r in done.values())]

    def on_run(rec: dict) -> None:
        ok[0] += rec["success"]
        bar.update(1)
        bar.set_postfix_str(f"{ok[0]} succeeded")
    wall0 = time.perf_counter()
    new = sweep_exec.execute(todo, path, args.workers, args.cluster, on_run)
    bar.close()
    wall = time.perf_counter() - wall0
    runs = list(done.values()) + list(new)
    summary = sweep_summary.summarize(header, runs, len(jobs))
    summary.update({"resumed_runs": len(done), "ran": len(new), "wall_s": wall})
    if any(a.name == "k_eq" for a in sweep.axes):
        summary["k_eq_critical_n_per_m"] = _k_eq_critical(sweep)
    print(f"{summary['succeeded']}/{summary['runs']} runs succeeded; failed: "
          + ", ".join(f"{k} {v}" for k, v in summary["failed_by"].items())
          + f"; {len(new)} run now in {wall:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        from server.runs.sweep_figures import plot_sweep
        plot_sweep(summary, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _k_eq_critical(sweep) -> float:
    """The model's K_eq* (a1 + a2 = 1, the pole at z = 1 of Fig. 5) for the sweep's set-up."""
    from controller.stability import stability_report
    from server.runs.sweep_run import prepare
    _, setup, _ = prepare(sweep.scenario, sweep.plant, dict(sweep.fixed))
    return float(stability_report(setup.pair, setup.mpc).k_eq_critical_n_per_m)
