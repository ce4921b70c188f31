"""Who may talk to the console: loopback binding, a same-origin WebSocket check, no share tunnel.

viser's own defaults are the opposite of what a robot console needs: it listens on 0.0.0.0 without
authentication, accepts a WebSocket from any web page (so a page open in the operator's browser
could drive the robots), and offers a public share tunnel. Here:

* :func:`check_bind_host` refuses a non-loopback address unless the caller passed the explicit
  flag, and :data:`PROXY_ADVICE` says how to put an authenticating reverse proxy in front.
* :func:`origin_guard` wraps the one call where viser creates its server
  (``websockets.asyncio.server.serve`` as seen from ``viser.infra._infra``) so that the server
  started inside the ``with`` block refuses, before the handshake, every WebSocket upgrade whose
  ``Origin`` is not the console's own origin (or whose ``Host`` is not the console's own host:
  DNS rebinding) with HTTP 403; HTTP responses also get anti-framing headers, and the page gets
  :attr:`OriginPolicy.page_head` (the frame cap of :mod:`frame_cap`).
* :func:`disable_share` hides the share button and makes a client's share request a no-op.
"""

from __future__ import annotations

import http
import ipaddress
import logging
import threading
import types
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

from server.console import frame_cap

log = logging.getLogger("tandem.console.security")

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
PROXY_ADVICE = """\
The console has no authentication of its own. To reach it from another machine, keep it on
127.0.0.1 and put an authenticating reverse proxy in front, for example with Caddy:

    caddy reverse-proxy --from https://console.example.org --to 127.0.0.1:{port}
    (with a basic_auth or forward_auth block in the Caddyfile)

or an SSH tunnel per operator:  ssh -L {port}:127.0.0.1:{port} robot-host
and pass the public origin with --console-origin https://console.example.org so the
console accepts WebSockets from pages served there."""
SECURITY_HEADERS = {
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host in ("localhost", "[::1]"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind_host(host: str, allow_remote: bool) -> None:
    """Raise ValueError for a non-loopback bind address unless ``allow_remote`` was given."""
    if not is_loopback(host) and not allow_remote:
        raise ValueError(f"console host {host!r} is not loopback; pass --console-host explicitly "
                         "(and read the reverse-proxy advice it prints)")


def _host_port(origin: str) -> str | None:
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return None
    return parts.netloc.lower()


@dataclass
class OriginPolicy:
    """Which ``Origin`` and ``Host`` headers the console accepts.

    ``bind_host`` is where the console listens; ``extra_origins`` are public origins of a reverse
    proxy in front (``https://console.example.org``). The port is the socket's own port, read per
    connection, so ``port=0`` works. ``refused`` counts refused upgrades.
    """

    bind_host: str = "127.0.0.1"
    extra_origins: tuple[str, ...] = ()
    page_head: str = ""          # markup put at the start of the page's <head> (frame_cap)
    refused: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def hosts(self, port: int) -> set[str]:
        names = set(LOOPBACK_NAMES)
        if self.bind_host not in ("0.0.0.0", "::", ""):
            names.add(f"[{self.bind_host}]" if ":" in self.bind_host else self.bind_host)
        out = {f"{n}:{port}" for n in names}
        out.update(h for h in (_host_port(o) for o in self.extra_origins) if h)
        return out

    def origins(self, port: int) -> set[str]:
        out = {f"http://{h}" for h in self.hosts(port)}
        out.update(o.rstrip("/").lower() for o in self.extra_origins)
        return out

    def allows(self, origin: str | None, host: str | None, port: int) -> bool:
        """Same origin: ``Host`` is one of ours and ``Origin`` is one of ours (a missing Origin,
        which no browser omits on a WebSocket, is refused too)."""
        if not origin or not host:
            return False
        return host.lower() in self.hosts(port) and origin.rstrip("/").lower() in self.origins(port)

    def count_refusal(self) -> None:
        with self._lock:
            self.refused += 1


_pending_lock = threading.Lock()
_pending: OriginPolicy | None = None
_installed = False


def _guarded_process_request(policy: OriginPolicy, inner: Callable[..., Any] | None
                             ) -> Callable[..., Any]:
    def process_request(connection: Any, request: Any) -> Any:
        port = int(connection.local_address[1])
        upgrade = request.headers.get("Upgrade", "").lower() == "websocket"
        host = request.headers.get("Host")
        if upgrade:
            origin = request.headers.get("Origin")
            if not policy.allows(origin, host, port):
                policy.count_refusal()
                log.warning("refused WebSocket from Origin %r (Host %r)", origin, host)
                return connection.respond(http.HTTPStatus.FORBIDDEN,
                                          "cross-origin WebSocket refused\n")
            return None
        if host is None or host.lower() not in policy.hosts(port):
            return connection.respond(http.HTTPStatus.FORBIDDEN, "unknown Host\n")
        response = inner(connection, request) if inner is not None else None
        if response is not None and policy.page_head and response.status_code == 200 and \
                response.headers.get("Content-Type", "").startswith("text/html"):
            gz = response.headers.get("Content-Encoding") == "gzip"
            response.body = frame_cap.inject(response.body, policy.page_head, gz)
            del response.headers["Content-Length"]
            response.headers["Content-Length"] = str(len(response.body))
        if response is not None:
            for key, value in SECURITY_HEADERS.items():
                response.headers[key] = value
        return response
    return process_request


class _Proxy(types.SimpleNamespace):
    """A module stand-in: the given overrides, everything else from ``_target``."""

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["_target"], name)


def _install() -> None:
    """Replace the ``websockets`` name inside ``viser.infra._infra`` by a proxy whose
    ``asyncio.server.serve`` adds the pending policy (once per process; idempotent)."""
    global _installed
    if _installed:
        return
    import websockets
    import websockets.asyncio.server as ws_server
    from viser.infra import _infra

    real_serve = ws_server.serve

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        policy = _pending
        if policy is not None:
            process_request = _guarded_process_request(policy, process_request)
        return real_serve(handler, *args, process_request=process_request, **kwargs)

    server_proxy = _Proxy(_target=ws_server, serve=serve)
    asyncio_proxy = _Proxy(_target=websockets.asyncio, server=server_proxy)
    if not hasattr(_infra, "websockets") or not hasattr(_infra.websockets.asyncio.server, "serve"):
        raise RuntimeError("viser.infra._infra no longer calls websockets.asyncio.server.serve; "
                           "the console's origin check cannot be installed")
    _infra.websockets = _Proxy(_target=websockets, asyncio=asyncio_proxy)
    _installed = True


@contextmanager
def origin_guard(policy: OriginPolicy) -> Iterator[OriginPolicy]:
    """Every viser server *started* inside this block enforces ``policy`` (viser starts its
    server, and calls ``serve``, inside ``ViserServer.__init__``)."""
    global _pending
    with _pending_lock:
        _install()
        _pending = policy
        try:
            yield policy
        finally:
            _pending = None


def disable_share(server: Any) -> None:
    """Hide viser's share button and ignore share-tunnel requests sent by any client."""
    server.gui.configure_theme(show_share_button=False)

    def refuse(*_: Any, **__: Any) -> None:
        log.warning("refused a share-URL request (the console never opens a public tunnel)")
        return None
    server.request_share_url = refuse


def describe(host: str, port: int, extra_origins: Iterable[str] = ()) -> str:
    """One line for the log: where the console listens and which origins it accepts."""
    extra = ", ".join(extra_origins)
    return f"console on http://{host}:{port} (WebSocket origin check on{'; also ' + extra if extra else ''})"
