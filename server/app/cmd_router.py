"""``tandem router``: Zenoh in router mode, the meeting point of a deployment's processes.

Plain: ``tandem router [--listen tcp/127.0.0.1:7447]``, the others connect with ``--connect``.
Secured: ``tandem router --secure DIR --pair P [--pair Q …] --listen tls/HOST:7447``: mutual TLS
with DIR's router certificate, client certificates required (those DIR issued and did not
revoke: :func:`server.net.keys.router_trust`), and the access control of
:mod:`server.net.acl` for the listed pairs (default deny). SIGHUP reloads DIR: the router
closes its session (every link drops; clients reconnect within about a second, a revoked one
is refused) and opens it again.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
import time

from server.net import transport


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("router", help="a Zenoh router for several processes, machines and pairs",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--listen", action="append", default=None,
                   help=f"endpoint to listen on (repeatable; default tcp/127.0.0.1:"
                        f"{transport.DEFAULT_PORT}, tls/… with --secure)")
    p.add_argument("--secure", default=None, metavar="DIR",
                   help="mutual TLS and access control with the keys in DIR (`tandem keys init`)")
    p.add_argument("--pair", action="append", default=None,
                   help="with --secure: a pair the access control admits (repeatable; "
                        "default 'default')")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow non-loopback endpoints (a real deployment)")
    p.add_argument("--print-acl", action="store_true",
                   help="print the generated access_control block as JSON and exit")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run)


def router_config(args: argparse.Namespace):
    """The router's Zenoh config from the parsed options."""
    from server.net import acl, keys
    pairs = args.pair or ["default"]
    access = acl.access_control(pairs) if args.secure else None
    identity = keys.Identity.router(args.secure) if args.secure else None
    scheme = "tls" if identity else "tcp"
    listen = args.listen or [f"{scheme}/127.0.0.1:{transport.DEFAULT_PORT}"]
    cfg = transport.default_config(listen=listen, mode="router", identity=identity,
                                   allow_remote=args.allow_remote)
    if access is not None:
        cfg.insert_json5("access_control", json.dumps(access))
    return cfg, listen, access


def run(args: argparse.Namespace) -> int:
    from server.app.process import start_process
    if args.pair and not args.secure:
        raise ValueError("--pair only matters with --secure (a plain router serves any pair)")
    cfg, listen, access = router_config(args)
    if args.print_acl:
        print(json.dumps(access, indent=1))
        return 0
    stop = start_process(args.log_level, "tandem.router")
    log = logging.getLogger("tandem.router")
    reload = threading.Event()
    signal.signal(signal.SIGHUP, lambda *_: reload.set())
    import zenoh
    session = zenoh.open(cfg)
    try:
        what = f"access control for pairs {', '.join(args.pair or ['default'])}" if access \
            else "no authentication"
        print(f"tandem router: {session.zid()} on {', '.join(listen)} ({what})", flush=True)
        end = None if args.duration is None else time.monotonic() + args.duration
        while not stop.wait(0.2):
            if end is not None and time.monotonic() >= end:
                break
            if reload.is_set():
                reload.clear()
                session = _reload(args, session, log)
    finally:
        session.close()
        log.info("router closed")
    return 0


def _reload(args: argparse.Namespace, session, log: logging.Logger):
    """Close ``session`` and open it again from DIR as it is now (SIGHUP); on a bad DIR keep
    the old session's config (it is reopened) and say why."""
    import zenoh
    try:
        cfg = router_config(args)[0]
    except ValueError as exc:
        log.error("reload refused, keeping the running configuration: %s", exc)
        return session
    session.close()
    for attempt in range(50):                 # the listening port is freed asynchronously
        try:
            session = zenoh.open(cfg)
            break
        except zenoh.ZError:
            if attempt == 49:
                raise
            time.sleep(0.1)
    print(f"tandem router: reloaded {args.secure or 'the plain configuration'} "
          f"({session.zid()})", flush=True)
    return session
