"""``tandem run``: the main job of ``make run`` — the server with its console and the simulated
pair (``--physics mujoco``: the rigid-body one), on loopback, no robot needed. Prints the
console URL; Ctrl-C stops everything."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Iterable

from server.net import transport


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="server + console + simulated pair (what `make run` starts)")
    p.add_argument("--pair", default="default")
    p.add_argument("--port", type=int, default=transport.DEFAULT_PORT,
                   help="Zenoh port of the server on 127.0.0.1")
    p.add_argument("--console-port", type=int, default=8080)
    p.add_argument("--record", default=None, metavar="FILE.mcap")
    p.add_argument("--duration", type=float, default=None, metavar="S")
    p.add_argument("--physics", choices=("kinematic", "mujoco"), default="kinematic",
                   help="the simulated pair: kinematic simulator or MuJoCo rigid-body physics")
    p.add_argument("--secure", default=None, metavar="DIR",
                   help="also start a secured `tandem router` on 127.0.0.1:--port; every process "
                        "its client with DIR's certificates (mutual TLS, access control)")
    p.add_argument("--cpus", default=None, metavar="LIST",
                   help="the server loop and the simulated pair on these CPUs only (e.g. 0; the "
                        "console and your browser keep every CPU): see `tandem serve --help`")
    from server.app.cmd_serve import add_world_argument
    add_world_argument(p)
    p.add_argument("--log-level", default="WARNING")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server.app import cmd_serve
    from server.app.process import parse_cpus
    cmd_serve.world_or_exit(args, "run")     # a bad file stops here, before anything starts
    world = (["--world", args.world] if args.world else []) + \
        (["--world-start", args.world_start] if args.world and args.world_start else [])
    cpus = []
    if args.cpus is not None:
        parse_cpus(args.cpus)          # a bad list stops here, before anything starts
        cpus = ["--cpus", args.cpus]
    endpoint = f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{args.port}"
    secure = ["--secure", args.secure] if args.secure else []
    helpers = []
    if args.secure:             # the router: the others are its clients (they wait for it)
        helpers.append(_start(["router", "--listen", endpoint, "--pair", args.pair, *secure,
                               "--log-level", args.log_level], "secured router"))
    helpers.append(_start(["sim", "--pair", args.pair, "--connect", endpoint, *secure,
                           "--log-level", args.log_level, "--physics", args.physics, *cpus,
                           *world],
                          f"simulated pair ({args.physics})"))
    serve_args = argparse.Namespace(
        pair=args.pair, zenoh_config=None, listen=None if args.secure else [endpoint],
        connect=[endpoint] if args.secure else None, allow_remote=False, mode=None,
        secure=args.secure, headless=False, console_host=None, console_origin=[],
        console_port=args.console_port, record=args.record, duration=args.duration,
        log_level=args.log_level, rel_source="arms", cpus=args.cpus, world=args.world,
        world_start=args.world_start)
    try:
        return cmd_serve.run(serve_args)
    finally:
        stop_processes(reversed(helpers), timeout_s=5.0)
        print("tandem run: stopped", flush=True)


def stop_processes(procs: Iterable[subprocess.Popen], timeout_s: float = 10.0) -> None:
    """SIGCONT and SIGTERM each process (a stopped one too), then wait up to ``timeout_s``
    each; SIGKILL those still running."""
    procs = list(procs)
    for proc in procs:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGCONT)
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def _start(tandem_args: list[str], what: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "server.app.cli", *tandem_args],
                            start_new_session=True)
    print(f"tandem run: {what} started (pid {proc.pid})", flush=True)
    return proc
