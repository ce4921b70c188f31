"""Zenoh transport for Tandem: configuration, key expressions and a session wrapper.

The embedded default is peer-to-peer on loopback: multicast scouting off, explicit
``tcp/127.0.0.1:PORT`` listen and connect endpoints, a short link lease (500 ms, 4 keep-alives)
so a hung (SIGSTOPped) or killed peer is noticed fast. Through a router (``tandem router``) a
process is a Zenoh client; secured (``--secure``, :mod:`server.net.keys`) it is a client on a
mutual-TLS link whose certificate the router's access control (:mod:`server.net.acl`) checks.
:class:`Node` owns one session and closes it on exit, even on exceptions (an open subscriber
keeps Python from exiting).

State topics are latest-wins (:class:`Latest`); commands go to a bounded FIFO
(:class:`CommandQueue`) that counts every overflow. Every payload is validated with
:func:`robots.wire.schemas.decode`; a rejected message is counted and logged by a
:class:`RejectCounter` and changes nothing.
"""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import zenoh

from robots.wire import schemas
from robots.wire.mailboxes import CommandQueue, Latest, RejectCounter
from robots.wire.topics import alive_key, check_pair

if TYPE_CHECKING:
    from server.net.keys import Identity

log = logging.getLogger("tandem.transport")

DEFAULT_PORT = 7447                      # the server listens here; robot sides connect to it
DEFAULT_LEASE_MS = 500
DEFAULT_KEEP_ALIVE = 4
MODES = ("peer", "client", "router")
CLIENT_CONNECT_TIMEOUT_MS = 30_000       # a client waits this long for its router at start-up
_LOOPBACK_RE = re.compile(
    r"^(tcp|udp|tls)/(127\.\d{1,3}\.\d{1,3}\.\d{1,3}|localhost|\[::1\]):\d{1,5}$")


# --- configuration ---------------------------------------------------------------------------

def _as_list(endpoints: str | Sequence[str] | None) -> list[str]:
    if endpoints is None:
        return []
    return [endpoints] if isinstance(endpoints, str) else list(endpoints)


def _check_loopback(endpoints: Sequence[str]) -> None:
    for ep in endpoints:
        if not _LOOPBACK_RE.match(ep):
            raise ValueError(f"endpoint {ep!r} is not a loopback tcp/udp/tls endpoint "
                             "(pass allow_remote=True for a real deployment)")


def default_config(listen: str | Sequence[str] | None = None,
                   connect: str | Sequence[str] | None = None,
                   config_file: str | None = None, *,
                   lease_ms: int = DEFAULT_LEASE_MS, keep_alive: int = DEFAULT_KEEP_ALIVE,
                   allow_remote: bool = False, mode: str | None = None,
                   identity: Identity | None = None) -> zenoh.Config:
    """A Zenoh config: ``config_file`` if given (then ``listen``/``connect``/``mode`` override
    it), else the embedded loopback default in ``mode`` (default ``peer``) listening on
    ``listen`` (default ``tcp/127.0.0.1:0``, an ephemeral port) and connecting to ``connect``.

    ``mode="client"``: no listening; everything goes through the router at ``connect``
    (default ``tcp/127.0.0.1:7447``, ``tls/…`` with an identity), waited for up to
    :data:`CLIENT_CONNECT_TIMEOUT_MS` at start-up and reconnected to if it restarts.
    ``identity`` (a :class:`server.net.keys.Identity`): mutual TLS with that certificate, every
    endpoint ``tls/``; only a client or a router may have one (a router's access control covers
    only the traffic through it, so a secured process must not accept direct links). Endpoints
    must be loopback unless ``allow_remote``. ``lease_ms`` is the link lease in ms.
    """
    listen_l, connect_l = _as_list(listen), _as_list(connect)
    if mode is not None and mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, not {mode!r}")
    if identity is not None and mode not in ("client", "router"):
        raise ValueError("a secured process is a Zenoh client of the router (or the router)")
    if mode == "client":
        if listen_l:
            raise ValueError("a Zenoh client does not listen: drop --listen (or use peer mode)")
        scheme = "tls" if identity is not None else "tcp"
        connect_l = connect_l or [f"{scheme}/127.0.0.1:{DEFAULT_PORT}"]
    if identity is not None:
        plain = [ep for ep in listen_l + connect_l if not ep.startswith("tls/")]
        if plain:
            raise ValueError(f"with --secure every endpoint is tls/host:port, not {plain}")
    if not allow_remote:
        _check_loopback(listen_l + connect_l)
    if config_file is not None:
        cfg = zenoh.Config.from_file(config_file)
    else:
        cfg = zenoh.Config()
        mode = mode or "peer"
        if mode != "client":
            listen_l = listen_l or ["tcp/127.0.0.1:0"]
        cfg.insert_json5("connect/retry",
                         "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}")
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
        cfg.insert_json5("transport/link/tx/keep_alive", str(int(keep_alive)))
        if mode == "client":    # wait for a router that is starting, then fail clearly
            cfg.insert_json5("connect/timeout_ms", str(CLIENT_CONNECT_TIMEOUT_MS))
            cfg.insert_json5("connect/exit_on_failure", "true")
    if mode is not None:
        cfg.insert_json5("mode", json.dumps(mode))
    if listen_l or (config_file is None and mode == "client"):
        cfg.insert_json5("listen/endpoints", json.dumps(listen_l))
    if connect_l or config_file is None:
        cfg.insert_json5("connect/endpoints", json.dumps(connect_l))
    if identity is not None:
        cfg.insert_json5("transport/link/tls", json.dumps(identity.tls_json()))
    return cfg


class Liveliness:
    """Roles currently alive under ``tandem/<pair>/alive/*`` with a log of join/leave events."""

    def __init__(self, on_change: Callable[[str, bool], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._alive: set[str] = set()
        self.events: list[tuple[float, str, bool]] = []     # (monotonic s, role, alive)
        self._on_change = on_change

    def _sample(self, sample: zenoh.Sample) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            (self._alive.add if alive else self._alive.discard)(role)
            self.events.append((time.monotonic(), role, alive))
        if self._on_change is not None:
            try:
                self._on_change(role, alive)
            except Exception:      # noqa: BLE001 - a user callback must not kill zenoh's thread
                log.exception("liveliness callback failed")

    def alive(self) -> set[str]:
        with self._lock:
            return set(self._alive)

    def is_alive(self, role: str) -> bool:
        with self._lock:
            return role in self._alive


# --- the session wrapper ---------------------------------------------------------------------

class Node:
    """One process's Zenoh session for pair ``pair`` as ``role`` (a liveliness token
    ``tandem/<pair>/alive/<role>`` is declared while open). Use as a context manager::

        with Node("p", "server", default_config(listen=...)) as node:
            cmds = node.command_queue(cmd_key("p", 1), expect_robot=1)
    """

    def __init__(self, pair: str, role: str, config: zenoh.Config | None = None, *,
                 rejects: RejectCounter | None = None) -> None:
        self.pair = check_pair(pair)
        self.role = role
        self.rejects = rejects if rejects is not None else RejectCounter()
        self._config = config if config is not None else default_config()
        self._session: zenoh.Session | None = None
        self._entities: list[Any] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self.startup: Any = None       # what its process waits for (server.app.process)
        alive_key(pair, role)          # validate the role early

    def __enter__(self) -> Node:
        self._session = zenoh.open(self._config)
        try:
            self._entities.append(
                self._session.liveliness().declare_token(alive_key(self.pair, self.role)))
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise RuntimeError("Node is not open (use it as a context manager)")
        return self._session

    def close(self) -> None:
        """Undeclare everything and close the session; never raises."""
        for ent in reversed(self._entities + list(self._publishers.values())):
            try:
                ent.undeclare()
            except Exception:      # noqa: BLE001 - closing must finish
                log.debug("undeclare failed", exc_info=True)
        self._entities.clear()
        self._publishers.clear()
        if self._session is not None:
            try:
                self._session.close()
            except Exception:      # noqa: BLE001 - zenoh's close raises ZError or others; closing must finish
                log.exception("closing the zenoh session failed")
            self._session = None

    # publishing
    def publish(self, key: str, msg: Any, *, reliable: bool = True) -> None:
        """Validate-encode ``msg`` (:func:`schemas.encode`, raises MessageRejected) and put it on
        ``key``. Reliable publishers block rather than drop under congestion (commands)."""
        self.publish_encoded(key, schemas.encode(msg), reliable=reliable)

    def publish_encoded(self, key: str, data: bytes, *, reliable: bool = True) -> None:
        """Put bytes :func:`schemas.encode` made on ``key`` (as :meth:`publish`)."""
        pub = self._publishers.get(key)
        if pub is None:
            cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
            pub = self.session.declare_publisher(
                key, congestion_control=cc, express=True,
                reliability=zenoh.Reliability.RELIABLE if reliable else
                zenoh.Reliability.BEST_EFFORT)
            self._publishers[key] = pub
        pub.put(data)

    def put_raw(self, key: str, payload: bytes) -> None:
        """Put raw bytes (tests and fuzzing: lets a caller send what ``publish`` would refuse)."""
        self.session.put(key, payload)

    # subscribing
    def subscribe(self, key: str, kind: str, callback: Callable[[Any], None], *,
                  expect_robot: int | None = None,
                  param_ranges: Mapping[str, tuple[float, float]] | None = None) -> None:
        """Call ``callback(msg)`` (on a Zenoh thread) for each message on ``key`` that validates
        as ``kind``; count and log the others in :attr:`rejects`."""
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = schemas.decode(kind, sample.payload.to_bytes(),
                                     expect_robot=expect_robot, param_ranges=param_ranges)
            except schemas.MessageRejected as exc:
                self.rejects.count(str(sample.key_expr), exc)
                return
            try:
                callback(msg)
            except Exception:      # noqa: BLE001 - never kill zenoh's callback thread
                log.exception("subscriber callback for %s failed", key)
        self._entities.append(self.session.declare_subscriber(key, on_sample))

    def latest(self, key: str, kind: str, **kw: Any) -> Latest:
        """A latest-wins mailbox fed from ``key`` (state topics)."""
        box = Latest()
        self.subscribe(key, kind, box.put, **kw)
        return box

    def command_queue(self, key: str, *, maxsize: int = 64,
                      clock: Callable[[], float] = time.monotonic, **kw: Any) -> CommandQueue:
        """A bounded FIFO of validated :class:`RobotCommand` from ``key``, stamped on receipt
        by ``clock``."""
        queue = CommandQueue(maxsize, clock)
        self.subscribe(key, "cmd", queue.put, **kw)
        return queue

    def router_knows_me(self, timeout_s: float = 1.0) -> bool:
        """Whether the router holds this node's liveliness token: a client's way to learn that
        the router's access control admitted it (a refused client's token and queries are
        dropped without a word). A second, short session with the same config asks the router
        for the token: this node's own session would answer from what it knows locally."""
        probe = zenoh.open(self._config)
        try:
            replies = probe.liveliness().get(alive_key(self.pair, self.role), timeout=timeout_s)
            return any(r.ok is not None for r in replies)
        finally:
            probe.close()

    def liveliness(self, on_change: Callable[[str, bool], None] | None = None) -> Liveliness:
        """Watch ``tandem/<pair>/alive/*``; tokens already present are reported at once."""
        watcher = Liveliness(on_change)
        self._entities.append(self.session.liveliness().declare_subscriber(
            f"tandem/{self.pair}/alive/*", watcher._sample, history=True))
        return watcher
