"""A secured deployment on 127.0.0.1: `tandem router --secure` (mutual TLS, Zenoh access control
from server.net.acl), every process its client with a certificate made in the test."""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import subprocess
import time
import uuid
from pathlib import Path
from typing import Iterator

import pytest
import zenoh
from procs import ROOT, TANDEM, free_port, spawn, wait_for

from robots.wire import schemas, topics
from server.app.cmd_run import stop_processes
from server.bench.cut import log_transitions
from server.net import acl, keys, transport

STARTUP_S = 40.0
MID_JOINTS_RAD = [(lo + hi) / 2 for lo, hi in schemas.JOINT_LIMITS_RAD]


@pytest.fixture
def lab(tmp_path: Path) -> dict:
    """A pair name, its keys (made here) and a free router endpoint."""
    pair = "s" + uuid.uuid4().hex[:8]
    keys.init_keys(tmp_path / "keys", [pair])
    return {"pair": pair, "keys": tmp_path / "keys", "tmp": tmp_path,
            "endpoint": f"tls/127.0.0.1:{free_port()}"}


@contextlib.contextmanager
def processes(lab: dict, *commands: tuple[str, list[str]]) -> Iterator[dict]:
    """``tandem`` sub-processes (name, args), secured with the lab's keys; terminated at exit."""
    procs: dict[str, subprocess.Popen] = {}
    try:
        for name, args in commands:
            procs[name] = spawn([*args, "--secure", str(lab["keys"])], lab["tmp"] / f"{name}.log")
            if name == "router":       # its clients wait for it, but only so long
                assert wait_for(lambda: "tandem router:" in log(lab, "router"), STARTUP_S, 0.05), \
                    log(lab, "router")
        yield procs
    finally:
        stop_processes(procs.values())


def router(lab: dict) -> tuple[str, list[str]]:
    return "router", ["router", "--pair", lab["pair"], "--listen", lab["endpoint"]]


def log(lab: dict, name: str) -> str:
    return (lab["tmp"] / f"{name}.log").read_text(errors="replace")[-3000:]


def client(lab: dict, role: str, name: str, identity: keys.Identity | None = None,
           timeout_ms: int = 10_000) -> transport.Node:
    """An unopened Node of the lab's pair, a client of its router as ``role``'s identity."""
    identity = identity or keys.Identity.of(lab["keys"], lab["pair"], role)
    cfg = transport.default_config(connect=lab["endpoint"], mode="client", identity=identity)
    cfg.insert_json5("connect/timeout_ms", str(int(timeout_ms)))
    return transport.Node(lab["pair"], name, cfg)


def test_acl_is_default_deny_and_scopes_cmd_to_the_server() -> None:
    block = acl.access_control(["a", "b"])
    assert block["enabled"] and block["default_permission"] == "deny"
    assert all(r["permission"] == "allow" and len(r["flows"]) == 1 for r in block["rules"])
    rules = {r["id"]: r for r in block["rules"]}

    def who_may(message: str, flow: str, key: str) -> set[str]:
        return {pol["id"] for pol in block["policies"] for rid in pol["rules"]
                if message in rules[rid]["messages"] and flow in rules[rid]["flows"]
                and key in rules[rid]["key_exprs"]}
    assert who_may("put", "ingress", "tandem/a/robot/1/cmd") == {"a/server"}
    assert who_may("put", "ingress", "tandem/a/robot/2/state") == {"a/bridge-2", "a/sim"}
    for key in ("server/goal", "server/params", "server/estop", "sim/ctl"):
        assert who_may("put", "ingress", f"tandem/b/{key}") == {"b/console"}
    everyone = {pol["id"] for pol in block["policies"]}
    assert len(everyone) == 2 * len(keys.ROLES)
    assert who_may("declare_subscriber", "ingress", "tandem/a/server/diag") == everyone
    with pytest.raises(ValueError):
        acl.access_control([])
    with pytest.raises(ValueError):
        acl.access_control(["a/b"])


def test_secured_config_refuses_plain_endpoints_and_peer_mode(lab) -> None:
    ident = keys.Identity.of(lab["keys"], lab["pair"], "console")
    with pytest.raises(ValueError, match="tls"):
        transport.default_config(connect="tcp/127.0.0.1:7447", mode="client", identity=ident)
    with pytest.raises(ValueError, match="client"):
        transport.default_config(listen="tls/127.0.0.1:7447", identity=ident)
    with pytest.raises(ValueError, match="missing"):
        keys.Identity.of(lab["keys"], "otherpair", "console")


def test_pair_runs_over_the_tls_router_and_estop_works(lab) -> None:
    p, ep = lab["pair"], lab["endpoint"]
    with processes(lab, router(lab),
                   ("server", ["serve", "--headless", "--pair", p, "--connect", ep]),
                   ("sim", ["sim", "--pair", p, "--connect", ep]),
                   ("console", ["console", "--pair", p, "--connect", ep,
                                "--console-port", "0"]),
                   ("recorder", ["record", str(lab["tmp"] / "run.mcap"), "--pair", p,
                                 "--connect", ep, "--quiet"])), \
            client(lab, "console", "console-tester") as node:
        status: list[schemas.ServerStatus] = []
        states: dict[int, list[schemas.RobotState]] = {1: [], 2: []}
        cmds: list[bytes] = []
        node.subscribe(topics.status_key(p), "status", status.append)
        for r in (1, 2):
            node.subscribe(topics.state_key(p, r), "state", states[r].append, expect_robot=r)
        # a console may not read the commands: the router never forwards them to it
        node.session.declare_subscriber(topics.cmd_key(p, 1),
                                        lambda s: cmds.append(s.payload.to_bytes()))
        alive = node.liveliness()
        ok = wait_for(lambda: status and status[-1].state == "RUNNING", STARTUP_S, 0.05)
        assert ok, f"not RUNNING\n{log(lab, 'router')}\n{log(lab, 'server')}\n{log(lab, 'sim')}"
        assert wait_for(lambda: any(r.startswith("console-") and r != "console-tester"
                                    for r in alive.alive()), STARTUP_S, 0.1), log(lab, "console")
        assert {"server", "sim"} <= alive.alive()
        halts = []
        for attempt in range(3):
            # a halt as the walk starts (a robot side's watchdog: this VM can stall a virtual
            # CPU, docs/console.md) is released as an operator would, then the goal is sent again
            if status[-1].state == "HALTED":
                halts.append(status[-1].message)
                node.publish(topics.estop_key(p), schemas.EStop(
                    seq=100 + attempt, stamp_s=time.time(), operator="tester", engage=False))
                wait_for(lambda: status[-1].state == "RUNNING", 10.0, 0.05)
            node.publish(topics.goal_key(p), schemas.Goal(
                seq=1 + attempt, stamp_s=time.time(), operator="tester", velocity=(0.03, 0.0, 0.0)))
            if wait_for(lambda: states[1] and states[1][-1].walking, 10.0, 0.05):
                break
        assert states[1][-1].walking, (status[-1], halts)
        t_estop = len(status)
        node.publish(topics.estop_key(p), schemas.EStop(
            seq=1, stamp_s=time.time(), operator="tester", engage=True, reason="test"))
        assert wait_for(lambda: any(s.state == "ESTOP" for s in status[t_estop:]), 5.0, 0.02)
        for r in (1, 2):
            assert wait_for(lambda r=r: states[r][-1].safety == "SAFE", 5.0, 0.02)
        n_release = {r: len(states[r]) for r in (1, 2)}, len(status)
        node.publish(topics.estop_key(p), schemas.EStop(
            seq=2, stamp_s=time.time(), operator="tester", engage=False))
        # the release re-arms both robot sides and the server runs again. Seen in the history,
        # not in the latest status alone: under load a late command can halt the pair again
        # (a robot-side watchdog, as it should) before a poll saw RUNNING
        assert wait_for(lambda: any(s.state == "RUNNING" for s in status[n_release[1]:]),
                        10.0, 0.05), [s.message for s in status[n_release[1]:]][-5:]
        for r in (1, 2):
            assert any(s.safety in ("IDLE", "STANDING", "WALKING")
                       for s in states[r][n_release[0][r]:]), r
        assert cmds == [] and node.rejects.total == 0
    from mcap.reader import make_reader
    with (lab["tmp"] / "run.mcap").open("rb") as f:   # the recorder's identity reads it all
        recorded = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {topics.cmd_key(p, 1), topics.cmd_key(p, 2), topics.estop_key(p),
            topics.goal_key(p), topics.state_key(p, 1), topics.status_key(p)} <= recorded


def _refused(lab: dict, identity: keys.Identity | None, tls: dict | None = None) -> bool:
    """True if a client with ``identity`` (or the raw ``tls`` block) cannot open a session."""
    cfg = transport.default_config(connect=lab["endpoint"], mode="client")
    cfg.insert_json5("transport/link/tls", json.dumps(tls or identity.tls_json()))
    cfg.insert_json5("connect/timeout_ms", "2000")
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError:
        return True
    session.close()
    return False


def test_rogue_without_a_valid_certificate_cannot_connect(lab) -> None:
    d = lab["keys"]
    console = keys.Identity.of(d, lab["pair"], "console")
    past = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(days=10)
    expired = keys.issue(d, lab["tmp"] / "expired", f"{lab['pair']}/console",
                         days=1, not_before=past)
    keys.init_keys(lab["tmp"] / "other", [lab["pair"]])           # another CA, same names
    other = keys.Identity.of(lab["tmp"] / "other", lab["pair"], "console")
    with processes(lab, router(lab)):
        with client(lab, "console", "console-probe", timeout_ms=STARTUP_S * 1000) as node:
            assert node.session.info.routers_zid()                # the router admits a console
        assert _refused(lab, None, {"root_ca_certificate": str(console.ca)})   # no certificate
        assert _refused(lab, keys.Identity(console.ca, expired, expired.with_suffix(".key")))
        assert _refused(lab, keys.Identity(console.ca, other.cert, other.key))  # other CA
        plain = transport.default_config(connect=lab["endpoint"].replace("tls/", "tcp/"),
                                         mode="client")
        plain.insert_json5("connect/timeout_ms", "2000")
        with pytest.raises(zenoh.ZError):
            zenoh.open(plain).close()                              # no TLS at all


def test_rogue_console_putting_robot_cmd_reaches_no_bridge(lab) -> None:
    p = lab["pair"]
    with processes(lab, router(lab), ("bridge", ["bridge", "--robot", "1", "--backend", "mock",
                                                 "--pair", p, "--connect", lab["endpoint"]])), \
            client(lab, "console", "console-rogue") as rogue, \
            client(lab, "console", "console-spy") as spy:
        states: list[schemas.RobotState] = []
        rogue.subscribe(topics.state_key(p, 1), "state", states.append, expect_robot=1)
        spied: list[str] = []         # wider than a console's grant: refused whole
        spy.session.declare_subscriber("tandem/**", lambda s: spied.append(str(s.key_expr)))
        assert wait_for(lambda: states and states[-1].safety == "IDLE", STARTUP_S, 0.05), \
            log(lab, "bridge")
        key = topics.cmd_key(p, 1)
        for seq in range(100, 160):           # stops, holds and joints, all fresh and valid
            t = time.time()
            mode = ("stop", "hold", "joints")[seq % 3]
            rogue.publish(key, schemas.RobotCommand(
                robot=1, seq=seq, stamp_s=t, valid_until_s=t + 0.1, mode=mode,
                joint_pos_rad=MID_JOINTS_RAD if mode == "joints" else None))
            rogue.put_raw(key, b"\xc1garbage")
            time.sleep(0.005)
        time.sleep(0.5)
        n = len(states)
        assert wait_for(lambda: len(states) > n + 10, 5.0, 0.02)
        s = states[-1]
        assert (s.last_cmd_seq, s.cmd_rejected, s.safety) == (-1, 0, "IDLE"), s
        # the same path works for the server's identity: its counters would have shown them
        with client(lab, "server", "server") as server:
            time.sleep(0.5)
            server.put_raw(key, b"\xc1garbage")
            t = time.time()
            server.publish(key, schemas.RobotCommand(robot=1, seq=7, stamp_s=t,
                                                     valid_until_s=t + 0.1, mode="hold"))
            assert wait_for(lambda: states[-1].last_cmd_seq == 7, 5.0, 0.02), states[-1]
            assert wait_for(lambda: states[-1].cmd_rejected == 1, 5.0, 0.02), states[-1]
        assert spied == []            # while the exact subscription heard every state


def test_router_print_acl_and_keys_cli(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    run, root = TANDEM, ROOT
    out = subprocess.run([*run, "keys", "init", str(tmp_path / "k"), "--pair", "a", "--pair",
                          "b"], capture_output=True, text=True, cwd=root, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "k" / "b" / "bridge-2.crt").is_file()
    assert oct((tmp_path / "k" / "a" / "server.key").stat().st_mode & 0o777) == "0o600"
    out = subprocess.run([*run, "router", "--secure", str(tmp_path / "k"), "--pair", "a",
                          "--pair", "b", "--print-acl"], capture_output=True, text=True,
                         cwd=root, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == acl.access_control(["a", "b"])
    bad = subprocess.run([*run, "serve", "--secure", str(tmp_path / "k"), "--pair", "a",
                          "--connect", "tcp/127.0.0.1:7447"], capture_output=True, text=True,
                         cwd=root, env=env, timeout=60)
    assert bad.returncode == 2 and "tls" in bad.stderr


def _hold(node: transport.Node, pair: str, seq: int) -> None:
    t = time.time()
    node.publish(topics.cmd_key(pair, 1), schemas.RobotCommand(
        robot=1, seq=seq, stamp_s=t, valid_until_s=t + 0.1, mode="hold"))


def test_two_pairs_share_the_router_and_each_server_commands_only_its_own(lab) -> None:
    a, b = lab["pair"], lab["pair"] + "b"
    keys.init_keys(lab["keys"], [b])                       # the same CA issues pair b
    ep = lab["endpoint"]
    bridge = ["bridge", "--robot", "1", "--backend", "mock", "--connect", ep]
    with processes(lab, ("router", ["router", "--pair", a, "--pair", b, "--listen", ep]),
                   ("bridge-a", [*bridge, "--pair", a]), ("bridge-b", [*bridge, "--pair", b])), \
            client(lab, "console", "console-a") as watch_a, \
            client({**lab, "pair": b}, "console", "console-b") as watch_b:
        states: dict[str, list[schemas.RobotState]] = {a: [], b: []}
        for pair, node in ((a, watch_a), (b, watch_b)):
            node.subscribe(topics.state_key(pair, 1), "state", states[pair].append,
                           expect_robot=1)
        for pair in (a, b):
            assert wait_for(lambda pair=pair: states[pair] and states[pair][-1].safety == "IDLE",
                            STARTUP_S, 0.05), log(lab, f"bridge-{'a' if pair == a else 'b'}")
        with client(lab, "server", "server") as server_a:
            time.sleep(0.5)
            _hold(server_a, b, 9)                           # pair a's server, pair b's robot
            _hold(server_a, a, 5)
            assert wait_for(lambda: states[a][-1].last_cmd_seq == 5, 5.0, 0.02), states[a][-1]
            time.sleep(0.5)
            with client({**lab, "pair": b}, "server", "server") as server_b:
                time.sleep(0.5)
                _hold(server_b, b, 3)     # stale (rejected) had seq 9 reached pair b's bridge
                assert wait_for(lambda: states[b][-1].last_cmd_seq == 3, 5.0, 0.02), \
                    states[b][-1]
        assert states[b][-1].cmd_rejected == 0 and states[a][-1].cmd_rejected == 0


def test_killing_the_router_halts_the_pair_safely_and_a_restart_lets_the_operator_resume(lab):
    p, ep = lab["pair"], lab["endpoint"]
    with processes(lab, router(lab),
                   ("server", ["serve", "--headless", "--pair", p, "--connect", ep]),
                   ("sim", ["sim", "--pair", p, "--connect", ep])) as procs, \
            client(lab, "console", "console-tester") as node:
        status: list[schemas.ServerStatus] = []
        states: dict[int, list[schemas.RobotState]] = {1: [], 2: []}
        node.subscribe(topics.status_key(p), "status", status.append)
        for r in (1, 2):
            node.subscribe(topics.state_key(p, r), "state", states[r].append, expect_robot=r)
        assert wait_for(lambda: status and status[-1].state == "RUNNING", STARTUP_S, 0.05), \
            f"{log(lab, 'server')}\n{log(lab, 'sim')}"
        node.publish(topics.goal_key(p), schemas.Goal(
            seq=1, stamp_s=time.time(), operator="tester", velocity=(0.03, 0.0, 0.0)))
        assert wait_for(lambda: all(states[r][-1].safety == "WALKING" for r in (1, 2)), 10.0,
                        0.02)
        sim_log_before = (lab["tmp"] / "sim.log").read_text()
        t_kill = time.time()
        procs["router"].kill()
        procs["router"].wait(timeout=5)
        time.sleep(1.0)
        procs["router-again"] = spawn([*router(lab)[1], "--secure", str(lab["keys"])],
                                      lab["tmp"] / "router-again.log")
        n = {r: len(states[r]) for r in (1, 2)}
        assert wait_for(lambda: all(len(states[r]) > n[r] for r in (1, 2)), STARTUP_S, 0.05), \
            log(lab, "sim")                     # every client reconnected to the new router
        assert all(states[r][-1].safety == "SAFE" for r in (1, 2)), [states[r][-1] for r in (1, 2)]
        seen = log_transitions((lab["tmp"] / "sim.log").read_text()[len(sim_log_before):])
        for r in (1, 2):          # measured from the kill, as in tests/test_server_e2e.py
            assert (r, "SAFE") in seen, log(lab, "sim")
            assert seen[(r, "SAFE")] - t_kill <= 0.25, (r, seen[(r, "SAFE")] - t_kill)
        assert wait_for(lambda: status[-1].state == "HALTED", 10.0, 0.05), status[-1]
        node.publish(topics.estop_key(p), schemas.EStop(
            seq=1, stamp_s=time.time(), operator="tester", engage=False))   # the operator resumes
        assert wait_for(lambda: status[-1].state == "RUNNING", 10.0, 0.05), status[-1].message
        assert wait_for(lambda: all(states[r][-1].safety in ("IDLE", "STANDING", "WALKING")
                                    for r in (1, 2)),
                        10.0, 0.05)


def test_plain_router_joins_clients_of_several_pairs(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    log_path = tmp_path / "router.log"
    proc = spawn(["router", "--listen", ep], log_path)
    try:
        def node(pair: str, role: str) -> transport.Node:
            return transport.Node(pair, role, transport.default_config(connect=ep, mode="client"))
        with node("pa", "server") as a, node("pa", "sim") as b, node("pb", "sim") as c:
            got: dict[str, list[schemas.RobotState]] = {"pa": [], "pb": []}
            a.subscribe(topics.state_key("pa", 1), "state", got["pa"].append)
            a.subscribe(topics.state_key("pb", 1), "state", got["pb"].append)
            alive = a.liveliness()
            assert wait_for(lambda: "sim" in alive.alive(), STARTUP_S, 0.05), log_path.read_text()
            time.sleep(0.3)
            for sender, pair in ((b, "pa"), (c, "pb")):
                sender.publish(topics.state_key(pair, 1), schemas.RobotState(
                    robot=1, seq=1, stamp_s=time.time(), joint_pos_rad=MID_JOINTS_RAD,
                    joint_stiffness=[0.5] * 25, safety="IDLE"))
            assert wait_for(lambda: len(got["pa"]) == 1 and len(got["pb"]) == 1, 5.0, 0.01), got
    finally:
        stop_processes([proc])
