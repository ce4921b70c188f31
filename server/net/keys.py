"""Identities for a secured deployment: one CA, a router certificate and a certificate + key per
role and pair, all X.509 (EC P-256) made with the ``cryptography`` library.

Layout of a keys directory (``tandem keys init DIR --pair P``)::

    DIR/ca.crt                 the CA every process trusts (public)
    DIR/ca.key                 the CA's private key: only needed to issue certificates
    DIR/router.crt, .key       the router's (TLS server) certificate, SAN = the --host names
    DIR/<pair>/<role>.crt, .key  one per role of ROLES, common name ``<pair>/<role>``

    DIR/issuers/<serial>.crt   each role certificate's own one-use issuer (public)
    DIR/revoked.json           the revoked certificates: serial → common name, time

The common name is the identity Zenoh's access control matches (``cert_common_names``); the
pair in it scopes every role to its own pair. Role certificates are for TLS clients only
(extended key usage clientAuth, no subject alternative name), so none can pose as the router.

**Revocation.** Zenoh's TLS (rustls, no CRL option in zenoh 1.10) checks a client's
certificate only against the router's trust anchors. So each role certificate is signed by an
issuer of its own: a CA certificate made for it alone and signed by the CA, whose private key
is dropped once the certificate is signed. The role's ``.crt`` holds the certificate and its
issuer, and the issuer's public certificate is also kept under ``DIR/issuers/``. The router
trusts exactly the issuers of the certificates not revoked (:func:`router_trust`), not the CA
itself. Revoking a certificate (:func:`revoke`) takes its issuer out of that set, and a router
started or reloaded with DIR then refuses it in the TLS handshake. Clients still trust the CA,
which signed the router's certificate directly.
"""

from __future__ import annotations

import dataclasses
import datetime
import ipaddress
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROLES = ("server", "bridge-1", "bridge-2", "sim", "console", "recorder")
ROUTER = "router"
CA_CERT, CA_KEY = "ca.crt", "ca.key"
ISSUERS, REVOKED, ROUTER_TRUST = "issuers", "revoked.json", "router-trust.pem"
DEFAULT_HOSTS = ("127.0.0.1", "localhost")
CA_DAYS = 5 * 365
CERT_DAYS = 365


def common_name(pair: str, role: str) -> str:
    """The identity of ``role`` in ``pair``: its certificate's common name ``<pair>/<role>``."""
    from robots.wire.topics import check_pair
    if role not in ROLES:
        raise ValueError(f"role {role!r} is not one of {', '.join(ROLES)}")
    return f"{check_pair(pair)}/{role}"


@dataclasses.dataclass(frozen=True)
class Identity:
    """The files one process needs for mutual TLS: the CA to trust, its certificate, its key."""
    ca: Path
    cert: Path
    key: Path

    @classmethod
    def of(cls, keys_dir: str | Path, pair: str, role: str) -> Identity:
        """``role``'s identity in ``pair`` under ``keys_dir``; ValueError if a file is missing
        or the certificate is another identity's (another pair's, say: the router's access
        control would refuse everything it does, without a word)."""
        d = Path(keys_dir)
        wanted = common_name(pair, role)
        ident = cls(d / CA_CERT, d / pair / f"{role}.crt", d / pair / f"{role}.key").checked()
        cn = subject_of(ident.cert)
        if cn != wanted:
            other = "another pair" if cn.split("/")[-1] == role else "another identity"
            raise ValueError(f"{ident.cert} is the certificate of {cn!r}, not {wanted!r}: a "
                             f"certificate for {other} (issue this one with `tandem keys init "
                             f"{d} --pair {pair}`)")
        return ident

    @classmethod
    def router(cls, keys_dir: str | Path) -> Identity:
        """The router's identity: its certificate, and as the roots it checks clients
        against, :func:`router_trust` (the issuers of the certificates not revoked)."""
        d = Path(keys_dir)
        cls(d / CA_CERT, d / f"{ROUTER}.crt", d / f"{ROUTER}.key").checked()
        return cls(router_trust(d), d / f"{ROUTER}.crt", d / f"{ROUTER}.key")

    def checked(self) -> Identity:
        for path in (self.ca, self.cert, self.key):
            if not path.is_file():
                raise ValueError(f"{path} is missing (create it with `tandem keys init`)")
        return self

    def tls_json(self) -> dict[str, Any]:
        """Zenoh's ``transport/link/tls`` block: mutual TLS, this identity both ways."""
        return {"root_ca_certificate": str(self.ca), "enable_mtls": True,
                "listen_certificate": str(self.cert), "listen_private_key": str(self.key),
                "connect_certificate": str(self.cert), "connect_private_key": str(self.key),
                "verify_name_on_connect": True, "close_link_on_expiration": True}


# --- issuing (imports cryptography only here) ------------------------------------------------

def _now() -> datetime.datetime:
    return datetime.datetime.now(datetime.timezone.utc)


def _write(path: Path, key: Any, cert: Any, chain: Sequence[Any] = ()) -> None:
    from cryptography.hazmat.primitives import serialization
    path.parent.mkdir(parents=True, exist_ok=True)
    key_path = path.with_suffix(".key")
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                  serialization.NoEncryption()))
    path.with_suffix(".crt").write_bytes(b"".join(
        c.public_bytes(serialization.Encoding.PEM) for c in (cert, *chain)))


def _load_ca(keys_dir: Path) -> tuple[Any, Any]:
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    key = serialization.load_pem_private_key((keys_dir / CA_KEY).read_bytes(), password=None)
    return key, x509.load_pem_x509_certificate((keys_dir / CA_CERT).read_bytes())


def _ca_certificate(name: str, key: Any, issuer: Any | None, signer_key: Any,
                    start: datetime.datetime, end: datetime.datetime, path_length: int) -> Any:
    """A CA certificate for ``key`` named ``name``: self-signed when ``issuer`` is None (the
    CA), else issued by ``issuer`` with ``signer_key`` (a one-use issuer)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    builder = (x509.CertificateBuilder().subject_name(subject)
               .issuer_name(subject if issuer is None else issuer.subject)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(start).not_valid_after(end)
               .add_extension(x509.BasicConstraints(ca=True, path_length=path_length),
                              critical=True)
               .add_extension(x509.KeyUsage(digital_signature=issuer is None,
                                            key_cert_sign=True, crl_sign=issuer is None,
                                            content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False,
                                            encipher_only=False, decipher_only=False),
                              critical=True)
               .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                              critical=False))
    if issuer is not None:
        builder = builder.add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
            signer_key.public_key()), critical=False)
    return builder.sign(signer_key, hashes.SHA256())


def _make_ca(keys_dir: Path, name: str) -> tuple[Any, Any]:
    from cryptography.hazmat.primitives.asymmetric import ec
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    # path length 1: the CA signs the router's certificate and each role's one-use issuer
    cert = _ca_certificate(name, key, None, key, now - datetime.timedelta(minutes=5),
                           now + datetime.timedelta(days=CA_DAYS), path_length=1)
    _write(keys_dir / CA_CERT, key, cert)
    return key, cert


def _issuer(keys_dir: Path, serial: int, start: datetime.datetime,
            end: datetime.datetime) -> tuple[Any, Any]:
    """A one-use issuer (CA certificate and key) for the client certificate ``serial``,
    signed by the CA and kept (public part only) as ``DIR/issuers/<serial>.crt``."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    ca_key, ca_cert = _load_ca(keys_dir)
    key = ec.generate_private_key(ec.SECP256R1())
    cert = _ca_certificate(f"tandem issuer {serial:x}", key, ca_cert, ca_key, start, end,
                           path_length=0)
    out = keys_dir / ISSUERS / f"{serial:x}.crt"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return key, cert


def issue(keys_dir: str | Path, path: str | Path, cn: str, *, hosts: Sequence[str] = (),
          days: float = CERT_DAYS, not_before: datetime.datetime | None = None) -> Path:
    """Issue ``path``.crt/.key for common name ``cn``, valid from ``not_before`` (default
    5 min ago) for ``days``. With ``hosts`` (IP addresses or DNS names) it is a TLS server
    certificate for them (the router), signed by ``keys_dir``'s CA; else a client one, signed
    by an issuer of its own (the module docstring), its ``.crt`` holding both."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    d = Path(keys_dir)
    ca_key, ca_cert = _load_ca(d)
    key = ec.generate_private_key(ec.SECP256R1())
    start = not_before or _now() - datetime.timedelta(minutes=5)
    end = start + datetime.timedelta(days=days)
    serial = x509.random_serial_number()
    signer_key, signer = (ca_key, ca_cert) if hosts else _issuer(d, serial, start, end)
    builder = (x509.CertificateBuilder()
               .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)]))
               .issuer_name(signer.subject).public_key(key.public_key())
               .serial_number(serial)
               .not_valid_before(start).not_valid_after(end)
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
                   signer_key.public_key()), critical=False))
    if hosts:
        sans: list[x509.GeneralName] = []
        for h in hosts:
            try:
                sans.append(x509.IPAddress(ipaddress.ip_address(h)))
            except ValueError:
                sans.append(x509.DNSName(h))
        builder = builder.add_extension(x509.SubjectAlternativeName(sans), critical=False)
    usage = ExtendedKeyUsageOID.SERVER_AUTH if hosts else ExtendedKeyUsageOID.CLIENT_AUTH
    builder = builder.add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
    out = Path(path)
    _write(out, key, builder.sign(signer_key, hashes.SHA256()),
           chain=() if hosts else (signer,))
    return out.with_suffix(".crt")


def init_keys(keys_dir: str | Path, pairs: Sequence[str] = ("default",), *,
              hosts: Sequence[str] = DEFAULT_HOSTS, days: float = CERT_DAYS,
              renew: bool = False) -> list[Path]:
    """Create ``keys_dir``'s CA (unless it exists), the router's certificate for ``hosts`` and
    every role's certificate for each of ``pairs``. Existing certificates are kept unless
    ``renew`` (then re-issued by the same CA). Returns the certificates written."""
    from robots.wire.topics import check_pair
    d = Path(keys_dir)
    for pair in pairs:
        check_pair(pair)
    if not hosts:
        raise ValueError("the router needs at least one host name or address (--host)")
    d.mkdir(parents=True, exist_ok=True)
    if (d / CA_CERT).exists() != (d / CA_KEY).exists():
        raise ValueError(f"{d} has only one of {CA_CERT}, {CA_KEY}: cannot issue certificates")
    if not (d / CA_KEY).exists():
        _make_ca(d, "tandem-ca")
    wanted = [(d / ROUTER, ROUTER, tuple(hosts))]
    wanted += [(d / p / role, common_name(p, role), ()) for p in pairs for role in ROLES]
    written = []
    for path, cn, h in wanted:
        if renew or not path.with_suffix(".crt").exists():
            written.append(issue(d, path, cn, hosts=h, days=days))
    return written


# --- revocation ------------------------------------------------------------------------------

def serial_of(cert_path: str | Path) -> str:
    """The serial number (hex) of the (first) certificate at ``cert_path``."""
    from cryptography import x509
    return f"{x509.load_pem_x509_certificate(Path(cert_path).read_bytes()).serial_number:x}"


def revoked(keys_dir: str | Path) -> dict[str, dict[str, str]]:
    """``DIR/revoked.json``: serial (hex) → ``{"cn", "revoked_at"}``; {} when none."""
    path = Path(keys_dir) / REVOKED
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must map serials to records")
    return data


def revoke(keys_dir: str | Path, *, pair: str | None = None, role: str | None = None,
           serial: str | None = None) -> tuple[str, str]:
    """Revoke one client certificate: ``pair``'s ``role`` (its current ``.crt``) or the one
    with ``serial`` (hex, from ``tandem keys show``). Records it in ``DIR/revoked.json``; the
    role's files, when they are that certificate, move aside to ``.crt.revoked``/``.key.revoked``
    so that ``tandem keys init`` issues a fresh one. Returns ``(serial, common name)``;
    ValueError (nothing changed) for an unknown or already revoked certificate."""
    d = Path(keys_dir)
    if (pair is None) == (serial is None) or (pair is None) != (role is None):
        raise ValueError("revoke either --pair P ROLE or --serial HEX")
    if pair is not None:
        cn = common_name(pair, role)
        crt = d / pair / f"{role}.crt"
        if not crt.is_file():
            raise ValueError(f"{crt} is missing: nothing to revoke")
        serial = serial_of(crt)
    else:
        serial = serial.lower().removeprefix("0x")
        if not (d / ISSUERS / f"{serial}.crt").is_file():
            raise ValueError(f"no certificate with serial {serial} was issued from {d} "
                             f"(`tandem keys show {d}` lists them)")
        crt = next((c for c in sorted(d.glob("*/*.crt")) if serial_of(c) == serial), None)
        cn = subject_of(crt) if crt is not None else f"serial {serial}"
    if not (d / ISSUERS / f"{serial}.crt").is_file():
        raise ValueError(f"{crt} has no issuer of its own under {d / ISSUERS} (made before "
                         "revocation existed): re-issue every certificate with `tandem keys "
                         "init --renew`")
    done = revoked(d)
    if serial in done:
        raise ValueError(f"{cn} (serial {serial}) is already revoked")
    done[serial] = {"cn": cn, "revoked_at": _now().isoformat(timespec="seconds")}
    (d / REVOKED).write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
    if crt is not None:
        for path in (crt, crt.with_suffix(".key")):
            path.replace(path.with_name(path.name + ".revoked"))
    return serial, cn


def router_trust(keys_dir: str | Path) -> Path:
    """Write ``DIR/router-trust.pem``, the issuers of every client certificate not revoked:
    the roots a router checks clients against. ValueError when there are none (keys made
    before revocation existed: re-issue them with ``tandem keys init --renew``)."""
    from cryptography import x509
    d = Path(keys_dir)
    gone = revoked(d)
    kept = [p for p in sorted((d / ISSUERS).glob("*.crt")) if p.stem not in gone]
    if not kept:
        raise ValueError(f"{d} has no client certificate the router could trust (none issued, "
                         "all revoked, or made before revocation existed: `tandem keys init "
                         f"{d} --pair P --renew`)")
    for p in kept:                 # each must parse: a broken file must not pass silently
        x509.load_pem_x509_certificate(p.read_bytes())
    out = d / ROUTER_TRUST
    out.write_bytes(b"".join(p.read_bytes() for p in kept))
    return out


def subject_of(cert_path: str | Path) -> str:
    """The common name of the certificate at ``cert_path``; ValueError if it is not one."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID
    try:
        c = x509.load_pem_x509_certificate(Path(cert_path).read_bytes())
        return str(c.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value)
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{cert_path} is not a PEM certificate with a common name") from exc


def describe(cert_path: str | Path) -> str:
    """One line: common name, validity and issuer of a certificate."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID
    c = x509.load_pem_x509_certificate(Path(cert_path).read_bytes())
    cn = c.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    issuer = c.issuer.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    left = (c.not_valid_after_utc - _now()).days
    return (f"{cn} (serial {c.serial_number:x}): valid {c.not_valid_before_utc:%Y-%m-%d} to "
            f"{c.not_valid_after_utc:%Y-%m-%d} ({left} days left), issued by {issuer}")
