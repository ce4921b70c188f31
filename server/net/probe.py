"""Why a Zenoh endpoint does not answer: the likely cause, found by hand.

Zenoh retries a failed link quietly, so a process that waits for its router or its server
cannot ask Zenoh why. :func:`probe` asks the network instead. It opens a TCP connection to the
endpoint and, for ``tls/``, makes the TLS handshake with the process's own identity. Python's
:mod:`ssl` then reports what the router refused (or what we refused of the router) where Zenoh
only retries. It sends no Zenoh message: the router sees a link that closes before its Zenoh
handshake.
"""

from __future__ import annotations

import socket
import ssl
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from server.net.keys import Identity

# the TLS alerts a router sends about a client's certificate, as Python's ssl names them
_ALERTS = {
    "CERTIFICATE_REVOKED": "the router refused our certificate: it is revoked",
    "CERTIFICATE_EXPIRED": "the router refused our certificate: it has expired",
    # a revoked certificate's issuer is no longer among the router's roots (server.net.keys)
    "UNKNOWN_CA": "the router does not trust our certificate (revoked, or another CA's)",
    # rustls's answer to a certificate whose issuer has our CA's name but not its key
    "DECRYPT_ERROR": "the router does not trust our certificate (another CA's)",
    "CERTIFICATE_REQUIRED": "the router requires a client certificate",
    "BAD_CERTIFICATE": "the router refused our certificate",
    "UNSUPPORTED_CERTIFICATE": "the router refused our certificate (unsupported)",
    "ACCESS_DENIED": "the router refused our certificate (access denied)",
}


def split_endpoint(endpoint: str) -> tuple[str, str, int]:
    """``(protocol, host, port)`` of ``proto/host:port``; ValueError if it is not one."""
    proto, sep, rest = endpoint.partition("/")
    host, colon, port = rest.rpartition(":")
    if not (sep and colon and host and port.isdigit()):
        raise ValueError(f"endpoint {endpoint!r} is not proto/host:port")
    return proto, host.strip("[]"), int(port)


def probe(endpoint: str, identity: Identity | None = None, timeout_s: float = 2.0) -> str:
    """The likely reason ``endpoint`` does not take a Zenoh link, or "" when it answers as
    it should: TCP accepted and, for ``tls/`` with ``identity``, a TLS handshake both sides
    accepted. UDP endpoints are not probed ("")."""
    proto, host, port = split_endpoint(endpoint)
    if proto not in ("tcp", "tls"):
        return ""
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except ConnectionRefusedError:
        return f"nothing listening at {endpoint}"
    except socket.timeout:
        return f"no answer from {endpoint} (a wrong address, or a firewall)"
    except OSError as exc:
        return f"cannot reach {endpoint}: {exc.strerror or exc}"
    with sock:
        if proto == "tcp" or identity is None:
            return ""
        return _tls(sock, host, endpoint, identity, timeout_s)


def _tls(sock: socket.socket, host: str, endpoint: str, identity: Identity,
         timeout_s: float) -> str:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.load_verify_locations(cafile=str(identity.ca))
    ctx.load_cert_chain(str(identity.cert), str(identity.key))
    try:
        with ctx.wrap_socket(sock, server_hostname=host) as tls:
            # TLS 1.3: the router checks our certificate after our Finished, so its refusal
            # arrives as an alert on the first read; a silent router (it waits for Zenoh's
            # first message) accepted it
            tls.settimeout(min(timeout_s, 0.5))
            try:
                tls.recv(1)
            except (socket.timeout, TimeoutError):
                return ""
    except ssl.SSLCertVerificationError as exc:
        return (f"TLS handshake refused: the router's certificate at {endpoint} is not "
                f"trusted ({exc.verify_message}; is it from the same `tandem keys init` "
                "directory?)")
    except ssl.SSLError as exc:
        reason = str(exc.reason or exc)
        for alert, why in _ALERTS.items():
            if alert in reason:
                if alert == "UNKNOWN_CA" and _revoked_here(identity):
                    why = "the router refused our certificate: it is revoked"
                return f"TLS handshake refused: {why}"
        if "WRONG_VERSION_NUMBER" in reason or "RECORD_LAYER" in reason:
            return f"TLS handshake refused: {endpoint} does not speak TLS (a plain router?)"
        return f"TLS handshake refused at {endpoint}: {reason}"
    except (ConnectionResetError, BrokenPipeError, EOFError):
        return f"TLS handshake refused: {endpoint} closed the connection"
    except (socket.timeout, TimeoutError):
        return (f"TLS handshake with {endpoint} timed out (a plain `tandem router`, without "
                "--secure?)")
    return ""


def _revoked_here(identity: Identity) -> bool:
    """Whether the keys directory ``identity`` came from lists its certificate as revoked."""
    from server.net import keys
    try:
        return keys.serial_of(identity.cert) in keys.revoked(identity.cert.parent.parent)
    except (OSError, ValueError):
        return False
