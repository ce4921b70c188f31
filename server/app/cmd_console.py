"""``tandem console``: the operator console alone, connecting to a running server's Zenoh.

    tandem console --pair P --connect tcp/127.0.0.1:7447 [--console-port 8080]
                   [--console-host ADDR --console-origin https://proxy.example]
                   [--mode client | --secure DIR --connect tls/ROUTER:7447]

One console shows one pair (``--pair``); run one console per pair to watch several.
"""

from __future__ import annotations

import argparse
import logging
import os
import secrets
import signal
import threading

from server.console import security
from server.net import transport


def add_console_args(parser: argparse.ArgumentParser) -> None:
    """The console's web options (shared with ``tandem serve``)."""
    parser.add_argument("--console-port", type=int, default=8080,
                        help="web console port (default 8080; 0 picks a free one)")
    parser.add_argument("--console-host", default=None, metavar="ADDR",
                        help="listen on ADDR instead of 127.0.0.1 (no authentication: put an "
                             "authenticating reverse proxy in front; advice is printed)")
    parser.add_argument("--console-origin", action="append", default=[], metavar="URL",
                        help="also accept WebSockets from pages served at URL (the proxy's "
                             "public origin); repeatable")


def console_host(args: argparse.Namespace) -> tuple[str, bool]:
    """(host, allow_remote) from the parsed options; prints the proxy advice when remote."""
    if args.console_host is None:
        return "127.0.0.1", False
    if not security.is_loopback(args.console_host):
        print(security.PROXY_ADVICE.format(port=args.console_port or 8080), flush=True)
    return args.console_host, True


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("console", help="run the web console against a running server",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pair", required=True, help="pair name")
    p.add_argument("--connect", default=None,
                   help=f"the server's (or router's) Zenoh endpoint (default "
                        f"tcp/127.0.0.1:{transport.DEFAULT_PORT}, tls/… with --secure)")
    p.add_argument("--zenoh-config", default=None, help="Zenoh JSON5 config file")
    p.add_argument("--allow-remote-zenoh", action="store_true",
                   help="allow a non-loopback Zenoh endpoint")
    p.add_argument("--no-sim-controls", action="store_true",
                   help="hide the simulation panel (real robots)")
    add_console_args(p)
    from server.app.process import add_secure_arguments
    add_secure_arguments(p)
    p.set_defaults(func=run)


CONSOLE_NICENESS = 10


def lower_priority(niceness: int = CONSOLE_NICENESS) -> int:
    """Run this process at (at least) ``niceness``, absolute: `tandem serve` starts the console
    from its raised priority (nice −10), so a relative ``nice(10)`` only brought it back to 0,
    level with everything else. Called before any thread starts (Linux niceness is per thread
    and inherited by the threads created later). Returns the niceness now."""
    current = os.getpriority(os.PRIO_PROCESS, 0)
    if current < niceness:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
    return os.getpriority(os.PRIO_PROCESS, 0)


def run(args: argparse.Namespace) -> int:
    lower_priority()
    from robots.nao_pair import nao_pair
    from server.console import Console

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    host, remote = console_host(args)
    from server.app.process import ROBOT_STATES, SERVER, identity_of, open_node, zenoh_mode
    mode = zenoh_mode(args)
    connect = args.connect or (None if mode == "client" else
                               f"tcp/127.0.0.1:{transport.DEFAULT_PORT}")
    cfg = transport.default_config(
        connect=connect, config_file=args.zenoh_config, allow_remote=args.allow_remote_zenoh,
        mode=mode, identity=identity_of(args, "console"))
    role = f"console-{secrets.token_hex(3)}"
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with open_node(args, role, cfg, (SERVER, *ROBOT_STATES), role="console") as node:
        with Console(node, args.pair, host, args.console_port, allow_remote=remote,
                     extra_origins=args.console_origin,
                     simulation=not args.no_sim_controls,
                     distance_m=nao_pair().distance_m) as console:
            print(f"console: {console.url}  (pair {args.pair}, operator {role}; Ctrl-C stops)",
                  flush=True)
            import gc
            gc.collect()
            gc.freeze()     # URDF meshes and viser: keep them out of full collections
            try:
                while not stop.wait(0.5):
                    pass
            except KeyboardInterrupt:
                pass
            console.announce_stopped()
    return 0
