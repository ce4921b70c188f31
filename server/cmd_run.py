"""``tandem run``: the main job of ``make run`` — the server with its console and the simulated
pair (``--physics mujoco``: the rigid-body one), on loopback, no robot needed. Prints the
console URL; Ctrl-C stops everything."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys

from server import transport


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
    p.add_argument("--log-level", default="WARNING")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server import cmd_serve
    endpoint = f"tcp/127.0.0.1:{args.port}"
    sim_cmd = [sys.executable, "-m", "server.cli", "sim", "--pair", args.pair,
               "--connect", endpoint, "--log-level", args.log_level, "--physics", args.physics]
    sim = subprocess.Popen(sim_cmd, start_new_session=True)
    print(f"tandem run: simulated pair ({args.physics}) started (pid {sim.pid})", flush=True)
    serve_args = argparse.Namespace(
        pair=args.pair, zenoh_config=None, listen=[endpoint], connect=None, allow_remote=False,
        headless=False, console_host=None, console_origin=[], console_port=args.console_port,
        record=args.record, duration=args.duration, log_level=args.log_level)
    try:
        return cmd_serve.run(serve_args)
    finally:
        try:
            os.killpg(sim.pid, signal.SIGTERM)
            sim.wait(timeout=5)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            sim.kill()
        print("tandem run: stopped", flush=True)
