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
                   help=f"Zenoh endpoint to listen on (default {listen_default or 'ephemeral'}; "
                        "none as a client)")
    p.add_argument("--connect", action="append", default=None,
                   help="Zenoh endpoint to connect to (a router or the server)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow non-loopback Zenoh endpoints (a real deployment)")
    add_secure_arguments(p)


def add_secure_arguments(p: argparse.ArgumentParser) -> None:
    """``--mode`` and ``--secure DIR`` (every process that opens a Zenoh session)."""
    p.add_argument("--mode", choices=("peer", "client"), default=None,
                   help="Zenoh mode: peer (default) or client of a `tandem router` at --connect")
    p.add_argument("--secure", default=None, metavar="DIR",
                   help="mutual TLS with this role's certificate in DIR (`tandem keys init`): a "
                        "client of a secured `tandem router`, endpoints tls/host:port")


def zenoh_mode(args: argparse.Namespace) -> str:
    """``client`` when secured or asked for, else ``peer``."""
    if args.secure and args.mode == "peer":
        raise ValueError("--secure runs as a client of the router; drop --mode peer")
    return "client" if args.secure else (args.mode or "peer")


def identity_of(args: argparse.Namespace, role: str):
    """``role``'s :class:`server.keys.Identity` in ``args.pair`` under ``--secure``, or None."""
    from server.keys import Identity
    return Identity.of(args.secure, args.pair, role) if args.secure else None


def zenoh_config(args: argparse.Namespace, listen_default: str | None, role: str, *,
                 robot_side: bool = False):
    """The Zenoh config of a process with ``add_zenoh_arguments`` options, as ``role`` (its
    identity under ``--secure``, one of :data:`server.keys.ROLES`). A ``robot_side`` peer
    connects to the server at tcp/127.0.0.1:7447 unless told otherwise (sets ``args.connect``)."""
    mode = zenoh_mode(args)
    if robot_side and mode == "peer":
        args.connect = args.connect or [f"tcp/127.0.0.1:{transport.DEFAULT_PORT}"]
    listen = args.listen or ([listen_default] if listen_default and mode == "peer" else None)
    return transport.default_config(listen=listen, connect=args.connect,
                                    config_file=args.zenoh_config, allow_remote=args.allow_remote,
                                    mode=mode, identity=identity_of(args, role))


def describe_links(args: argparse.Namespace, listen_default: str | None = None) -> str:
    """Where a process's Zenoh session listens and connects, for its start-up line."""
    if zenoh_mode(args) == "client":
        secured = f", secured by {args.secure}" if args.secure else ""
        return f"client of {', '.join(args.connect or ['the local router'])}{secured}"
    listen = args.listen or ([listen_default] if listen_default else [])
    parts = ([f"on {', '.join(listen)}"] if listen else []) + (
        [f"connecting to {', '.join(args.connect)}"] if args.connect else [])
    return ", ".join(parts) or "on an ephemeral port"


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
    p.add_argument("--rel-source", choices=("arms", "com"), default="arms",
                   help="Δ measured from the arm encoders (eq. 21–24: real robots, the "
                        "kinematic simulator, the MuJoCo physics) or from the reported CoMs "
                        "(what only a simulator knows)")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server.loop import ServerLoop
    stop = start_process(args.log_level, "tandem.server")
    cfg = zenoh_config(args, f"tcp/127.0.0.1:{transport.DEFAULT_PORT}", "server")
    with transport.Node(args.pair, "server", cfg) as node:
        extras = start_extras(node, args)
        try:
            from server.pair_controller import Setup
            loop = ServerLoop(node, Setup(rel_source=getattr(args, "rel_source", "arms")))
            print(f"tandem serve: pair {args.pair!r}, Zenoh "
                  f"{describe_links(args, f'tcp/127.0.0.1:{transport.DEFAULT_PORT}')}", flush=True)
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
        mode = zenoh_mode(args)
        if mode == "client":      # the console joins the same router
            connect = (args.connect or [
                f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{transport.DEFAULT_PORT}"])[0]
        else:
            connect = (args.listen or [f"tcp/127.0.0.1:{transport.DEFAULT_PORT}"])[0]
        cmd = [sys.executable, "-m", "server.cli", "console", "--pair", args.pair,
               "--connect", connect, "--console-port", str(args.console_port)]
        if mode == "client":
            cmd += ["--mode", "client"] + (["--secure", args.secure] if args.secure else [])
        if args.allow_remote:
            cmd += ["--allow-remote-zenoh"]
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
