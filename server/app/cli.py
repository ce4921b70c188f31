"""The ``tandem`` command line.

Each sub-command lives in its own module exposing ``register(subparsers)``, which adds its
parser and sets ``func`` (a callable taking the parsed args and returning an exit code).
Modules are imported lazily by name so one command's heavy imports never slow another.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys

# Single-threaded BLAS, set before any command imports numpy: the controller's products are
# small (≤ 10⁵ entries), where OpenBLAS's worker threads only add wake-up latency and contend
# with the other processes on a 2-core machine (`tandem bench mpc`; figures in
# docs/benchmarks.md). An explicit OPENBLAS_NUM_THREADS still wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# module path → registers one or more sub-commands
COMMAND_MODULES = (
    "server.app.cmd_analyze",
    "server.app.cmd_scenario",
    "server.app.cmd_sweep",
    "server.app.cmd_bench",
    "server.app.cmd_run",
    "server.app.cmd_serve",
    "server.app.cmd_bridge",
    "server.app.cmd_console",
    "server.app.cmd_sim",
    "server.app.cmd_record",
    "server.app.cmd_replay",
    "server.app.cmd_demos",
    "server.app.cmd_router",
    "server.app.cmd_keys",
    "server.app.cmd_plan",
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every sub-command, or only of ``command`` when one module is named
    ``cmd_<command>`` (so that ``tandem sim`` never imports what ``tandem scenario`` needs)."""
    parser = argparse.ArgumentParser(
        prog="tandem",
        description="Two NAO humanoids carrying one object: controller, simulator, console.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    only = f"server.app.cmd_{command}"
    for name in (only,) if only in COMMAND_MODULES else COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:          # bad parameters: a clear message, no traceback
        print(f"tandem {args.command}: error: {exc}", file=sys.stderr)
        return 2


def entry() -> None:
    """The ``tandem`` executable: :func:`main`, then exit without the interpreter's last
    garbage collections over every object the command made (``gc.freeze``: a fifth to a third
    of a short command's start-up and exit; docs/performance.md)."""
    code = main()
    sys.stdout.flush()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()
