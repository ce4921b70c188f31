"""``tandem bench mpc|sim|transport|console|cut|physics|soak|plan --json F``: benchmarks that print
numbers (no assertions)."""

from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path

# bench name → module exposing add_arguments(parser) and run_bench_<name>(args) -> dict
BENCHES = {"mpc": "server.bench.mpc", "sim": "server.bench.sim",
           "transport": "server.bench.transport", "console": "server.bench.console",
           "cut": "server.bench.cut", "physics": "server.bench.physics",
           "soak": "server.bench.soak", "plan": "server.bench.plan"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (print numbers, write JSON)")
    which = p.add_subparsers(dest="bench", metavar="BENCH")
    which.required = True
    for name, module in BENCHES.items():
        b = which.add_parser(name, help=f"{name} benchmark")
        b.add_argument("--json", type=Path, help="write the results as JSON")
        b.set_defaults(func=run, bench_module=module, bench_name=name)
        try:
            importlib.import_module(module).add_arguments(b)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            b.set_defaults(func=_missing)


def _missing(args: argparse.Namespace) -> int:
    raise ValueError(f"benchmark {args.bench_name!r} is not available in this build")


def run(args: argparse.Namespace) -> int:
    mod = importlib.import_module(args.bench_module)
    report = getattr(mod, f"run_bench_{args.bench_name}")(args)
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return 0
