"""What every tandem process shares at start-up: the Zenoh and security options, the Zenoh
config they make, logging with SIGINT/SIGTERM handling, and what it waits for
(:class:`StartupWatch`, :func:`open_node`): the router, the server, the robots' states, said
every few seconds with the likely cause until it has heard from each."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence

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


# --- start-up: what a process waits for, and why ----------------------------------------------

ROUTER, SERVER = "the router", "the server"
ROBOT_STATES = ("robot 1 state", "robot 2 state")
FIRST_REPORT_S = 4.0        # the first report, then one every REPORT_PERIOD_S until satisfied
REPORT_PERIOD_S = 5.0


class StartupWatch:
    """What a starting process has not heard from yet, said on its log ``FIRST_REPORT_S``
    after start and every ``REPORT_PERIOD_S`` until it has heard from all of ``waits``
    (:data:`SERVER`, :data:`ROBOT_STATES`; :data:`ROUTER` is added for a client), with the
    likely cause when it can tell (:meth:`cause`).

    Start it before the node opens (a client's open waits for its router), :meth:`attach` the
    open node, :meth:`close` it at the end. :meth:`waiting` is what is still missing and
    :attr:`last_cause` the cause its last report named (for the console's banner:
    :func:`server.console.banner.startup_condition`).
    """

    def __init__(self, pair: str, config, identity=None, waits: Sequence[str] = (), *,
                 log: logging.Logger | None = None, first_s: float = FIRST_REPORT_S,
                 period_s: float = REPORT_PERIOD_S) -> None:
        self.pair = pair
        self.mode = json.loads(config.get_json("mode"))
        endpoints = json.loads(config.get_json("connect/endpoints"))
        self.endpoints = endpoints if isinstance(endpoints, list) else []
        self.identity = identity
        self.waits = ([ROUTER] if self.mode == "client" else []) + list(waits)
        self.log = log or logging.getLogger("tandem.startup")
        self.first_s, self.period_s = first_s, period_s
        self.last_cause = ""
        self._heard: set[str] = set()
        self._lock = threading.Lock()
        self._node = None
        self._subs: list = []
        self._alive = None
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="startup-watch", daemon=True)

    def start(self) -> StartupWatch:
        self._thread.start()
        return self

    def heard(self, what: str) -> None:
        with self._lock:
            self._heard.add(what)

    def waiting(self) -> list[str]:
        """What it has not heard from yet, in the order of ``waits``."""
        with self._lock:
            return [w for w in self.waits if w not in self._heard]

    def attach(self, node) -> None:
        """Listen on the open ``node`` for what it waits for (raw samples: any message heard
        counts, valid or not)."""
        from robots.wire import topics
        self._node = node
        self.heard(ROUTER)
        for r, what in enumerate(ROBOT_STATES, start=1):
            if what in self.waits:
                self._subs.append(node.session.declare_subscriber(
                    topics.state_key(self.pair, r), lambda _s, what=what: self.heard(what)))
        self._alive = node.liveliness(
            lambda role, up: up and role == "server" and self.heard(SERVER))

    def cause(self, waiting: Sequence[str]) -> str:
        """The likely reason for the first of ``waiting``, or "" when it cannot tell."""
        from server.net.probe import probe
        if ROUTER in waiting or self.mode == "peer":
            for ep in self.endpoints:
                found = probe(ep, self.identity)
                if found:
                    return found
            if ROUTER in waiting:
                return "the router accepts the link; its Zenoh session is not open yet"
        node = self._node
        if node is None:
            return ""
        if self.mode == "client" and not node.router_knows_me():
            return (f"pair {self.pair!r} not admitted by the router's access control (start "
                    f"the router with --pair {self.pair})")
        alive = self._alive.alive() if self._alive is not None else set()
        if SERVER in waiting:
            return f"no `tandem serve --pair {self.pair}` is connected"
        causes = []
        for r, what in enumerate(ROBOT_STATES, start=1):
            sides = sorted({f"bridge{r}", "sim"} & alive)
            if what in waiting:
                causes.append(f"robot {r}'s side ({' or '.join(sides)}) is alive but its state "
                              "does not arrive" if sides else f"no robot {r} side is connected "
                              f"(`tandem sim` or `tandem bridge --robot {r}`)")
        return "; ".join(causes)

    def report(self) -> str:
        """One line: how long it has waited, for what, and the likely cause ("" when it
        waits for nothing)."""
        waiting = self.waiting()
        if not waiting:
            return ""
        try:
            cause = self.cause(waiting)
        except Exception as exc:  # noqa: BLE001 - a probe must never stop the report
            cause = f"(could not tell why: {exc!r})"
        self.last_cause = cause
        line = f"waiting {time.monotonic() - self._t0:.0f} s for {', '.join(waiting)}"
        return line + (f": {cause}" if cause else "")

    def _run(self) -> None:
        reported = False
        delay = self.first_s
        while not self._stop.wait(delay):
            line = self.report()
            if not line:
                break
            self.log.warning(line)
            reported = True
            delay = self.period_s
        if reported and not self._stop.is_set():
            self.log.info("heard from %s after %.0f s", ", ".join(self.waits),
                          time.monotonic() - self._t0)
        self._undeclare()

    def _undeclare(self) -> None:
        with self._lock:
            subs, self._subs = self._subs, []
        for sub in subs:
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001 - the session may be closing
                pass

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._undeclare()


@contextlib.contextmanager
def open_node(args: argparse.Namespace, name: str, config, waits: Sequence[str] = (), *,
              role: str | None = None) -> Iterator[transport.Node]:
    """``transport.Node(args.pair, name, config)`` opened under a :class:`StartupWatch` of
    ``waits`` (``role``: the identity under ``--secure``, default ``name``), the watch kept as
    ``node.startup``. A client whose router never answers fails with a ValueError naming the
    likely cause."""
    import zenoh
    identity = identity_of(args, role or name)
    watch = StartupWatch(args.pair, config, identity, waits,
                         log=logging.getLogger(f"tandem.{role or name}")).start()
    try:
        node = transport.Node(args.pair, name, config).__enter__()
    except zenoh.ZError as exc:
        watch.close()
        cause = watch.cause([ROUTER]) or str(exc).split(" at ", 1)[0]
        raise ValueError(f"no Zenoh session: {cause}") from exc
    except BaseException:
        watch.close()
        raise
    try:
        watch.attach(node)
        node.startup = watch
        yield node
    finally:
        watch.close()
        node.close()
