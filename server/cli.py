"""The ``tandem`` command line.

Each sub-command lives in its own module exposing ``register(subparsers)``, which adds its
parser and sets ``func`` (a callable taking the parsed args and returning an exit code).
Modules are imported lazily by name so one command's heavy imports never slow another.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# module path → registers one or more sub-commands
COMMAND_MODULES = (
    "server.cmd_analyze",
    "server.cmd_scenario",
    "server.cmd_bench",
    "server.cmd_run",
    "server.cmd_serve",
    "server.cmd_bridge",
    "server.cmd_console",
    "server.cmd_sim",
    "server.cmd_record",
    "server.cmd_replay",
    "server.cmd_demos",
    "server.cmd_router",
    "server.cmd_keys",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tandem",
        description="Two NAO humanoids carrying one object: controller, simulator, console.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:          # bad parameters: a clear message, no traceback
        print(f"tandem {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
