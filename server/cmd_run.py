"""``tandem run``: the main job of ``make run``."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the main job (what `make run` starts)")
    p.add_argument("--out", type=Path, default=Path("out"), help="folder for outputs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server import cmd_scenario
    args.out.mkdir(parents=True, exist_ok=True)
    ns = argparse.Namespace(name="planned-offset", set=None, plant="model", no_progress=False,
                            json=args.out / "planned-offset.json",
                            plot=args.out / "planned-offset.png")
    return cmd_scenario.run_scenario(ns)
