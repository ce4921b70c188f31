"""Revocation: `tandem keys revoke` takes one certificate's issuer out of the router's roots; a
router reloaded (SIGHUP) with the keys refuses that certificate in the TLS handshake, every
other role keeps working, and the revoked role's fresh certificate connects."""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import time
from pathlib import Path

import pytest
import zenoh
from procs import free_port, spawn, wait_for

from server.app import cmd_keys
from server.app.cmd_run import stop_processes
from server.net import keys, transport
from server.net.probe import probe

STARTUP_S = 60.0


def _pem_count(path: Path) -> int:
    return path.read_text().count("BEGIN CERTIFICATE")


def test_revoke_takes_one_certificate_out_of_the_router_roots(tmp_path: Path, capsys) -> None:
    d = tmp_path / "k"
    keys.init_keys(d, ["p", "q"])
    n = 2 * len(keys.ROLES)
    assert _pem_count(keys.router_trust(d)) == n
    assert _pem_count(d / "p" / "console.crt") == 2          # the certificate and its issuer
    serial = keys.serial_of(d / "p" / "console.crt")
    assert keys.revoke(d, pair="p", role="console") == (serial, "p/console")
    assert not (d / "p" / "console.crt").exists()            # moved aside: init issues anew
    assert (d / "p" / "console.crt.revoked").exists()
    assert set(keys.revoked(d)) == {serial}
    trust = keys.router_trust(d).read_text()
    assert _pem_count(keys.router_trust(d)) == n - 1
    assert (d / keys.ISSUERS / f"{serial}.crt").read_text() not in trust
    by_serial = keys.serial_of(d / "q" / "sim.crt")
    assert keys.revoke(d, serial=by_serial.upper()) == (by_serial, "q/sim")
    assert _pem_count(keys.router_trust(d)) == n - 2
    before = (d / keys.REVOKED).read_text()
    for bad in ({"pair": "p", "role": "console"},             # already moved aside
                {"serial": serial},                           # already revoked
                {"serial": "abc123"},                         # never issued here
                {"pair": "p"}, {}, {"pair": "p", "role": "sim", "serial": serial}):
        with pytest.raises(ValueError):
            keys.revoke(d, **bad)
    assert (d / keys.REVOKED).read_text() == before          # nothing changed
    assert [p.name for p in keys.init_keys(d, ["p", "q"])] == ["console.crt", "sim.crt"]
    assert keys.serial_of(d / "p" / "console.crt") != serial
    assert _pem_count(keys.router_trust(d)) == n
    cmd_keys.run_show(argparse.Namespace(dir=d))
    out = capsys.readouterr().out
    assert "revoked" in out and f"p/console (serial {serial})" in out
    assert "REVOKED" not in out.split("revoked ")[0]          # the fresh ones are not marked


def test_router_trust_refuses_keys_without_issuers(tmp_path: Path) -> None:
    d = tmp_path / "k"
    keys.init_keys(d, ["p"])
    shutil.rmtree(d / keys.ISSUERS)                    # as keys made before revocation
    with pytest.raises(ValueError, match="--renew"):
        keys.Identity.router(d)


def _session(ep: str, identity: keys.Identity, timeout_ms: int = 3000) -> zenoh.Session:
    cfg = transport.default_config(connect=ep, mode="client", identity=identity)
    cfg.insert_json5("connect/timeout_ms", str(timeout_ms))
    return zenoh.open(cfg)


def _refused(ep: str, identity: keys.Identity) -> bool:
    try:
        _session(ep, identity).close()
    except zenoh.ZError:
        return True
    return False


def test_a_revoked_console_cannot_connect_and_a_fresh_one_can(tmp_path: Path) -> None:
    d, pair = tmp_path / "k", "rv"
    keys.init_keys(d, [pair])
    ep = f"tls/127.0.0.1:{free_port()}"
    lost = tmp_path / "lost"                       # the stolen laptop's copy of the console key
    lost.mkdir()
    for ext in ("crt", "key"):
        shutil.copy(d / pair / f"console.{ext}", lost / f"console.{ext}")
    stolen = keys.Identity(d / "ca.crt", lost / "console.crt", lost / "console.key")
    log = tmp_path / "router.log"
    router = spawn(["router", "--secure", str(d), "--pair", pair, "--listen", ep], log)
    try:
        assert wait_for(lambda: "tandem router:" in log.read_text(), STARTUP_S, 0.05), \
            log.read_text()
        thief = _session(ep, stolen, 10_000)        # connected before the revocation
        server = _session(ep, keys.Identity.of(d, pair, "server"), 10_000)
        try:
            keys.revoke(d, pair=pair, role="console")
            router.send_signal(signal.SIGHUP)
            assert wait_for(lambda: "reloaded" in log.read_text(), 20.0, 0.05), log.read_text()
            # the reload dropped every link: the server's session comes back, the thief's not
            assert wait_for(lambda: server.info.routers_zid(), 10.0, 0.05)
            time.sleep(1.0)
            assert not thief.info.routers_zid()
        finally:
            thief.close()
            server.close()
        assert _refused(ep, stolen)
        assert probe(ep, stolen) == "TLS handshake refused: the router does not trust our " \
                                    "certificate (revoked, or another CA's)"
        keys.init_keys(d, [pair])                   # the role gets a fresh certificate
        assert _refused(ep, keys.Identity.of(d, pair, "console"))   # not trusted until reload
        router.send_signal(signal.SIGHUP)
        assert wait_for(lambda: log.read_text().count("reloaded") == 2, 20.0, 0.05)
        for role in keys.ROLES:                     # every role, the fresh console among them
            assert not _refused(ep, keys.Identity.of(d, pair, role)), role
        assert _refused(ep, stolen)
        assert json.loads((d / keys.REVOKED).read_text())
    finally:
        stop_processes([router])
