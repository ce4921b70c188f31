"""``tandem serve``: the 60 Hz server (central modules of Fig. 2) with the console.

By default it listens for the robot sides on tcp/127.0.0.1:7447 and serves the Viser console
on http://127.0.0.1:8080; ``--headless`` runs without the console. Stops cleanly on Ctrl-C or
SIGTERM (a few stop commands to both robots, every session closed).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import threading

from server import transport
from server.cmd_console import add_console_args


def add_zenoh_arguments(p: argparse.ArgumentParser, listen_default: str | None) -> None:
    p.add_argument("--pair", default="default", help="pair name in the key expressions")
    p.add_argument("--zenoh-config", default=None, help="a Zenoh JSON5 config file")
    p.add_argument("--listen", action="append", default=None,
                   help=f"Zenoh endpoint to listen on (default {listen_default or 'ephemeral'})")
    p.add_argument("--connect", action="append", default=None,
                   help="Zenoh endpoint to connect to (a router or the server)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow non-loopback Zenoh endpoints (a real deployment)")


def zenoh_config(args: argparse.Namespace, listen_default: str | None):
    listen = args.listen or ([listen_default] if listen_default else None)
    return transport.default_config(listen=listen, connect=args.connect,
                                    config_file=args.zenoh_config,
                                    allow_remote=args.allow_remote)


def install_stop_handlers(stop: threading.Event) -> None:
    def handler(signum, frame):  # noqa: ARG001
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def start_process(log_level: str, logger: str) -> threading.Event:
    """What every long-running tandem process does first: logging at ``log_level``, an event
    set by SIGINT/SIGTERM (returned), and a raised priority (reported on ``logger``)."""
    from server.rate import raise_priority
    logging.basicConfig(level=log_level.upper(),
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    stop = threading.Event()
    install_stop_handlers(stop)
    logging.getLogger(logger).info(raise_priority())
    return stop


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the 60 Hz server (and the console unless --headless)")
    add_zenoh_arguments(p, f"tcp/127.0.0.1:{transport.DEFAULT_PORT}")
    p.add_argument("--headless", action="store_true", help="no console")
    add_console_args(p)
    p.add_argument("--record", default=None, metavar="FILE.mcap",
                   help="record every message of the pair to this MCAP file")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server.loop import ServerLoop
    stop = start_process(args.log_level, "tandem.server")
    cfg = zenoh_config(args, f"tcp/127.0.0.1:{transport.DEFAULT_PORT}")
    with transport.Node(args.pair, "server", cfg) as node:
        extras = start_extras(node, args)
        try:
            loop = ServerLoop(node)
            print(f"tandem serve: pair {args.pair!r}, Zenoh on "
                  f"{', '.join(args.listen or [f'tcp/127.0.0.1:{transport.DEFAULT_PORT}'])}",
                  flush=True)
            loop.run(stop, args.duration)
        finally:
            for close in reversed(extras):
                try:
                    close()
                except Exception:   # noqa: BLE001 - closing must finish
                    logging.getLogger("tandem.server").exception("closing failed")
    return 0


def start_extras(node: transport.Node, args: argparse.Namespace) -> list:
    """Recorder and console, if asked for; returns their close functions.

    The console runs as its own process (`tandem console`, a client of this server's Zenoh
    stream, at a lower CPU priority): its drawing then never holds this loop's interpreter."""
    closers = []
    if args.record:
        from server.recorder import ZenohRecorder
        rec = ZenohRecorder(node, args.pair, args.record)
        closers.append(rec.close)
        print(f"recording to {args.record}", flush=True)
    if not args.headless:
        listen = (args.listen or [f"tcp/127.0.0.1:{transport.DEFAULT_PORT}"])[0]
        cmd = [sys.executable, "-m", "server.cli", "console", "--pair", args.pair,
               "--connect", listen, "--console-port", str(args.console_port)]
        if args.console_host:
            cmd += ["--console-host", args.console_host]
        for origin in args.console_origin:
            cmd += ["--console-origin", origin]
        proc = subprocess.Popen(cmd, preexec_fn=lambda: os.nice(10))

        def stop_console() -> None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
        closers.append(stop_console)
    return closers
