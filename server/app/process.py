"""What every tandem process shares at start-up: the Zenoh and security options, the Zenoh
config they make, and logging with SIGINT/SIGTERM handling."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading

from server.net import transport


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
    """``role``'s :class:`server.net.keys.Identity` in ``args.pair`` under ``--secure``, or None."""
    from server.net.keys import Identity
    return Identity.of(args.secure, args.pair, role) if args.secure else None


def zenoh_config(args: argparse.Namespace, listen_default: str | None, role: str, *,
                 robot_side: bool = False):
    """The Zenoh config of a process with ``add_zenoh_arguments`` options, as ``role`` (its
    identity under ``--secure``, one of :data:`server.net.keys.ROLES`). A ``robot_side`` peer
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


# The CPUs this process may use as started, before any ``--cpus``: what a child that should not
# inherit a pinned parent's affinity (the console of `tandem serve`) gets back.
ALL_CPUS = frozenset(os.sched_getaffinity(0))


def add_cpus_argument(p: argparse.ArgumentParser) -> None:
    """``--cpus LIST`` for a real-time process (server loop, simulator, bridge)."""
    p.add_argument("--cpus", default=None, metavar="LIST",
                   help="run on these CPUs only, e.g. 0 or 0-2,4 (Linux affinity; default all). "
                        "On a small VM keep the real-time processes off the CPU a browser uses: "
                        "a browser's fresh-memory page faults stall its whole virtual CPU")


def parse_cpus(spec: str) -> frozenset[int]:
    """The CPU set of a ``--cpus`` list ("0", "0-2,4"); ValueError naming what is wrong, and
    which CPUs there are, for a malformed list or a CPU this process may not use."""
    cpus: set[int] = set()
    try:
        for part in spec.split(","):
            lo, _, hi = part.strip().partition("-")
            first, last = int(lo), int(hi) if hi else int(lo)
            if first < 0 or last < first:
                raise ValueError
            cpus.update(range(first, last + 1))
    except ValueError:
        raise ValueError(f"--cpus {spec!r}: expected CPU numbers and ranges such as 0 or "
                         f"0-2,4") from None
    missing = cpus - ALL_CPUS
    if missing:
        raise ValueError(f"--cpus {spec!r}: no CPU {sorted(missing)} here (available: "
                         f"{_cpu_list(ALL_CPUS)})")
    return frozenset(cpus)


def _cpu_list(cpus) -> str:
    return ",".join(str(c) for c in sorted(cpus))


def pin_cpus(cpus: frozenset[int]) -> str:
    """Every thread of this process (and the threads and children it makes later) on
    ``cpus``; returns what happened, for the log."""
    for tid in (int(t) for t in os.listdir("/proc/self/task")):
        try:
            os.sched_setaffinity(tid, cpus)
        except ProcessLookupError:         # a thread that ended meanwhile
            pass
    return f"running on CPU {_cpu_list(cpus)}"


def install_stop_handlers(stop: threading.Event) -> None:
    def handler(signum, frame):  # noqa: ARG001
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def start_process(log_level: str, logger: str, cpus: str | None = None) -> threading.Event:
    """What every long-running tandem process does first: logging at ``log_level``, an event
    set by SIGINT/SIGTERM (returned), a raised priority and, with ``cpus`` (a ``--cpus``
    list, checked first: a bad one raises ValueError and changes nothing), the CPUs it runs on
    (both reported on ``logger``)."""
    from server.live.rate import raise_priority
    pinned = parse_cpus(cpus) if cpus is not None else None
    logging.basicConfig(level=log_level.upper(),
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    stop = threading.Event()
    install_stop_handlers(stop)
    log = logging.getLogger(logger)
    log.info(raise_priority())
    if pinned is not None:
        log.info(pin_cpus(pinned))
    return stop
