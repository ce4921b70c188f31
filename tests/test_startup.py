"""Start-up says what it waits for, and why: each cause the processes detect, shown by real
processes on 127.0.0.1 against a real secured router (and the probe, in process)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh
from procs import ROOT, TANDEM, free_port, spawn, wait_for

from server.app.cmd_run import stop_processes
from server.net import acl, keys, transport
from server.net.probe import probe

STARTUP_S = 60.0            # a loaded 2-core VM takes ~10 s to import a tandem process


@pytest.fixture
def keydirs(tmp_path: Path) -> dict[str, Path]:
    """``k``: a CA with pairs a and b; ``f``: another CA's certificates for pair a, trusting
    k's CA (so it accepts the router but the router refuses them); ``x``: pair b's directory
    holding pair a's recorder certificate."""
    keys.init_keys(tmp_path / "k", ["a", "b"])
    keys.init_keys(tmp_path / "f", ["a"])
    shutil.copy(tmp_path / "k" / "ca.crt", tmp_path / "f" / "ca.crt")
    keys.init_keys(tmp_path / "x", ["b"])
    for ext in ("crt", "key"):
        shutil.copy(tmp_path / "k" / "a" / f"recorder.{ext}", tmp_path / "x" / "b" / f"recorder.{ext}")
    return {name: tmp_path / name for name in ("k", "f", "x")}


def _reports(text: str) -> list[tuple[int, str]]:
    """``(seconds, rest)`` of each "waiting N s for …" line of a process's log."""
    return [(int(m.group(1)), m.group(2)) for m in
            re.finditer(r"WARNING waiting (\d+) s for (.*)", text)]


def test_each_process_says_what_it_waits_for_and_the_likely_cause(keydirs, tmp_path) -> None:
    k, f, x = (str(keydirs[n]) for n in ("k", "f", "x"))
    ep, nobody = f"tls/127.0.0.1:{free_port()}", f"tls/127.0.0.1:{free_port()}"
    logs = {name: tmp_path / f"{name}.log" for name in
            ("router", "not-admitted", "tls", "nothing", "serve")}
    procs = {"router": spawn(["router", "--secure", k, "--pair", "a", "--listen", ep],
                             logs["router"])}
    try:
        assert wait_for(lambda: "tandem router:" in logs["router"].read_text(), STARTUP_S, 0.05)
        procs["not-admitted"] = spawn(["sim", "--pair", "b", "--connect", ep, "--secure", k],
                                      logs["not-admitted"])
        procs["tls"] = spawn(["record", str(tmp_path / "r.mcap"), "--pair", "a", "--connect", ep,
                              "--secure", f, "--quiet"], logs["tls"])
        procs["nothing"] = spawn(["sim", "--pair", "a", "--connect", nobody, "--secure", k],
                                 logs["nothing"])
        procs["serve"] = spawn(["serve", "--headless", "--pair", "a", "--connect", ep,
                                "--secure", k], logs["serve"])
        other = subprocess.Popen([*TANDEM, "record", str(tmp_path / "x.mcap"), "--pair", "b",
                                  "--connect", ep, "--secure", x], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, cwd=ROOT)
        wanted = {"not-admitted": ("the server", "pair 'b' not admitted by the router's access "
                                                 "control (start the router with --pair b)"),
                  "tls": ("the router, the server, robot 1 state, robot 2 state",
                          "TLS handshake refused: the router does not trust our certificate"),
                  "nothing": ("the router, the server", f"nothing listening at {nobody}"),
                  "serve": ("robot 1 state, robot 2 state", "no robot 1 side is connected")}
        # a second report, 5 s after the first, from each
        assert wait_for(lambda: all(len(_reports(logs[n].read_text())) >= 2 for n in wanted),
                        STARTUP_S, 0.2), {n: logs[n].read_text()[-800:] for n in wanted}
        _, other_err = other.communicate(timeout=STARTUP_S)
    finally:
        for name in ("tls", "nothing"):     # blocked in Zenoh's open: SIGTERM waits for it
            if name in procs:
                procs[name].kill()
        stop_processes(procs.values())
    for name, (what, cause) in wanted.items():
        (t1, first), (t2, second) = _reports(logs[name].read_text())[:2]
        assert t1 <= 5 and 4 <= t2 - t1 <= 6, (name, t1, t2)
        assert first.startswith(f"{what}: {cause}"), (name, first)
        assert second == first, (name, second)
    assert other.returncode == 2, other_err
    assert "certificate for another pair" in other_err and "'a/recorder'" in other_err, other_err


def test_probe_names_what_refused_the_link(keydirs) -> None:
    k, f = keydirs["k"], keydirs["f"]
    ep, plain = f"tls/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    cfg = transport.default_config(listen=ep, mode="router", identity=keys.Identity.router(k))
    cfg.insert_json5("access_control", json.dumps(acl.access_control(["a"])))
    router, plain_router = zenoh.open(cfg), zenoh.open(
        transport.default_config(listen=plain, mode="router"))
    try:
        ours = keys.Identity.of(k, "a", "sim")
        assert probe(ep, ours) == ""
        assert probe(plain) == ""
        assert "the router does not trust our certificate" in probe(
            ep, keys.Identity.of(f, "a", "sim"))
        foreign_ca = keys.Identity(f / "a" / "sim.crt", ours.cert, ours.key)   # not k's CA
        assert "the router's certificate at" in probe(ep, foreign_ca)
        assert probe(f"tls/127.0.0.1:{free_port()}", ours).startswith("nothing listening at")
        assert "without --secure" in probe(plain.replace("tcp/", "tls/"), ours, timeout_s=0.5)
    finally:
        router.close()
        plain_router.close()
    with pytest.raises(ValueError, match="proto/host:port"):
        probe("127.0.0.1:7447")


def test_router_knows_me_tells_an_admitted_pair_from_a_refused_one(keydirs) -> None:
    k = keydirs["k"]
    ep = f"tls/127.0.0.1:{free_port()}"
    cfg = transport.default_config(listen=ep, mode="router", identity=keys.Identity.router(k))
    cfg.insert_json5("access_control", json.dumps(acl.access_control(["a"])))
    router = zenoh.open(cfg)
    try:
        for pair, admitted in (("a", True), ("b", False)):
            client = transport.default_config(connect=ep, mode="client",
                                              identity=keys.Identity.of(k, pair, "sim"))
            with transport.Node(pair, "sim", client) as node:
                node.liveliness()          # a watcher makes its own session answer the query
                t = time.monotonic()
                assert node.router_knows_me() is admitted, pair
                assert time.monotonic() - t < 5.0
    finally:
        router.close()


def test_a_certificate_for_another_pair_is_refused_at_once(keydirs) -> None:
    with pytest.raises(ValueError, match="certificate for another pair"):
        keys.Identity.of(keydirs["x"], "b", "recorder")
    assert keys.Identity.of(keydirs["x"], "b", "console").cert.is_file()


def test_the_console_banner_says_what_it_waits_for() -> None:
    from server.console.banner import banner_markdown, startup_condition
    c = startup_condition(["the router", "the server"], "nothing listening at tls/10.0.0.1:7447")
    assert (c.level, c.headline) == ("warn", "WAITING FOR THE ROUTER, THE SERVER")
    assert "nothing listening at tls/10.0.0.1:7447" in banner_markdown(c)
    assert startup_condition(["the server"]).reason == "nothing heard yet"
