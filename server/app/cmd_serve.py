"""``tandem serve``: the 60 Hz server (central modules of Fig. 2) with the console.

By default it listens for the robot sides on tcp/127.0.0.1:7447 and serves the Viser console
on http://127.0.0.1:8080; ``--headless`` runs without the console. Stops cleanly on Ctrl-C or
SIGTERM (a few stop commands to both robots, every session closed).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import subprocess
import sys

from server.app.cmd_console import add_console_args
from server.app.process import (
    ALL_CPUS,
    ROBOT_STATES,
    add_cpus_argument,
    add_zenoh_arguments,
    describe_links,
    open_node,
    start_process,
    zenoh_config,
    zenoh_mode,
)
from server.net import transport


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the 60 Hz server (and the console unless --headless)")
    add_zenoh_arguments(p, f"tcp/127.0.0.1:{transport.DEFAULT_PORT}")
    p.add_argument("--headless", action="store_true", help="no console")
    add_cpus_argument(p)
    add_console_args(p)
    p.add_argument("--record", default=None, metavar="FILE.mcap",
                   help="record every message of the pair to this MCAP file")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--rel-source", choices=("arms", "com"), default="arms",
                   help="Δ measured from the arm encoders (eq. 21–24: real robots, the "
                        "kinematic simulator, the MuJoCo physics) or from the reported CoMs "
                        "(what only a simulator knows)")
    add_world_argument(p)
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run)


def add_world_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default=None, metavar="FILE.json",
                   help="the room (bounds and obstacles, assets/worlds/): pose goals are "
                        "planned around its obstacles and followed (docs/global-planner.md)")
    p.add_argument("--world-start", default=None, metavar="X,Y",
                   help="where the pair starts in the world file's frame (object centre, m): "
                        "the room is moved so that this point is the pair's start (default: "
                        "the file's frame is the pair's)")


def world_or_exit(args: argparse.Namespace, command: str):
    """The world of ``--world`` placed by ``--world-start`` (None without one); a bad file
    is printed with the field it names and the command exits with status 2 before anything
    starts."""
    path = getattr(args, "world", None)
    if path is None:
        return None
    from controller.world import WorldError
    from server.app.world_file import load_world
    from server.live.world_link import placed
    from server.pair.setup import Setup
    try:
        world = load_world(path)
        start = getattr(args, "world_start", None)
        if start:
            xy = [float(v) for v in start.split(",")]
            if len(xy) != 2 or not all(math.isfinite(v) for v in xy):
                raise ValueError(f"--world-start must be X,Y (two finite numbers, m); "
                                 f"got {start!r}")
            world = placed(world, (xy[0], xy[1]), Setup().start_pose[:2])
        return world
    except (WorldError, OSError, ValueError) as exc:
        print(f"tandem {command}: --world {path}: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None


def run(args: argparse.Namespace) -> int:
    from server.live.loop import ServerLoop
    world = world_or_exit(args, "serve")
    stop = start_process(args.log_level, "tandem.server", getattr(args, "cpus", None))
    cfg = zenoh_config(args, f"tcp/127.0.0.1:{transport.DEFAULT_PORT}", "server")
    with open_node(args, "server", cfg, ROBOT_STATES) as node:
        extras = start_extras(node, args)
        try:
            from server.pair.setup import Setup
            loop = ServerLoop(node, Setup(rel_source=getattr(args, "rel_source", "arms")),
                              world=world)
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
        from server.record.recorder import ZenohRecorder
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
        cmd = [sys.executable, "-m", "server.app.cli", "console", "--pair", args.pair,
               "--connect", connect, "--console-port", str(args.console_port)]
        if mode == "client":
            cmd += ["--mode", "client"] + (["--secure", args.secure] if args.secure else [])
        if args.allow_remote:
            cmd += ["--allow-remote-zenoh"]
        if args.console_host:
            cmd += ["--console-host", args.console_host]
        for origin in args.console_origin:
            cmd += ["--console-origin", origin]
        # best effort, on every CPU: a pinned server (--cpus) does not pin its console
        proc = subprocess.Popen(cmd, preexec_fn=lambda: (os.nice(10),
                                                          os.sched_setaffinity(0, ALL_CPUS)))

        def stop_console() -> None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
        closers.append(stop_console)
    return closers
