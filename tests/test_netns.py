"""A multi-host deployment in Linux network namespaces joined by veth links, all secured: the
router and the server in one namespace ("hub"), each robot side (a mock bridge) in its own,
and the console (this test's console-identity node) in the root namespace. The pair walks;
cutting robot 1's link (its veth down: no FIN, packets just stop) puts robot 1 SAFE within
250 ms and the server HALTED within 1 s (docs/safety.md); restoring the link and resuming
walks again. Needs root and `ip netns` (CI runs as root); skipped otherwise."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
import uuid
from pathlib import Path
from typing import Iterator

import pytest
from procs import ROOT, TANDEM, wait_for

from robots.wire import schemas, topics
from server.app.cmd_run import stop_processes
from server.bench.cut import log_transitions
from server.net import keys, transport

STARTUP_S = 60.0
SAFE_BUDGET_S = 0.25            # as tests/test_secure.py's router kill (200 ms + a cycle)
HALT_BUDGET_S = 1.0             # as tests/test_server_e2e.py's lost robot side
PORT = 7447


def _ip(*args: str, ns: str | None = None) -> None:
    cmd = (["ip", "netns", "exec", ns, "ip"] if ns else ["ip"]) + list(args)
    subprocess.run(cmd, check=True, capture_output=True, timeout=10)


def _unavailable() -> str:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return "network namespaces need root and iproute2"
    probe = f"tnp{os.getpid() % 100000}"
    try:
        _ip("netns", "add", probe)
        _ip("netns", "del", probe)
    except (subprocess.CalledProcessError, OSError) as exc:
        return f"ip netns is not available here: {exc}"
    return ""


_WHY_NOT = _unavailable()
pytestmark = pytest.mark.skipif(bool(_WHY_NOT), reason=_WHY_NOT)


@contextlib.contextmanager
def topology() -> Iterator[dict]:
    """Namespaces hub, r1, r2 and veth links hub↔r1, hub↔r2, hub↔root; addresses 10.N.L.1 on
    the hub's side of link L and 10.N.L.2 on the other (N from the pid, so parallel runs do not
    collide). Removed at exit."""
    tag = f"{os.getpid() % 10000:04d}"
    net = 100 + os.getpid() % 100
    ns = {name: f"t{tag}{name}" for name in ("hub", "r1", "r2")}
    links = {"r1": 1, "r2": 2, "root": 9}
    made: list[str] = []
    try:
        for name in ns.values():
            _ip("netns", "add", name)
            made.append(name)
            _ip("link", "set", "lo", "up", ns=name)
        for side, n in links.items():
            hub_if, far_if = f"v{tag}h{n}", f"v{tag}f{n}"
            _ip("link", "add", hub_if, "type", "veth", "peer", "name", far_if)
            _ip("link", "set", hub_if, "netns", ns["hub"])
            if side != "root":
                _ip("link", "set", far_if, "netns", ns[side])
            far_ns = ns.get(side)
            _ip("addr", "add", f"10.{net}.{n}.1/24", "dev", hub_if, ns=ns["hub"])
            _ip("link", "set", hub_if, "up", ns=ns["hub"])
            _ip("addr", "add", f"10.{net}.{n}.2/24", "dev", far_if, ns=far_ns)
            _ip("link", "set", far_if, "up", ns=far_ns)
            if side == "root":
                made.append(f"link:{far_if}")
        yield {"ns": ns, "net": net, "tag": tag,
               "hub_addr": {side: f"10.{net}.{n}.1" for side, n in links.items()},
               "hub_if": {side: f"v{tag}h{n}" for side, n in links.items()}}
    finally:
        for name in reversed(made):
            with contextlib.suppress(subprocess.CalledProcessError, OSError):
                if name.startswith("link:"):
                    _ip("link", "del", name[5:])
                else:
                    _ip("netns", "del", name)


def _spawn(ns: str, args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(["ip", "netns", "exec", ns, *TANDEM, *args], cwd=ROOT, env=env,
                            stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _walk(node, p, status, states, seq0: int) -> tuple[bool, list[str]]:
    """Send a forward goal until both robots walk: WALKING, their joints moving (a mock robot
    side tracks its commands perfectly). A halt as the walk starts (this VM can stall a
    virtual CPU; a link just restored delivers in bursts) is released and the goal re-sent,
    up to 3 times, as tests/test_secure.py does. Returns (walked, the halts seen)."""
    halts = []
    for attempt in range(3):
        if status[-1].state in ("HALTED", "ESTOP"):
            halts.append(status[-1].message)
            node.publish(topics.estop_key(p), schemas.EStop(
                seq=seq0 + attempt, stamp_s=time.time(), operator="tester", engage=False))
            wait_for(lambda: status[-1].state == "RUNNING", 10.0, 0.05)
        node.publish(topics.goal_key(p), schemas.Goal(
            seq=seq0 + attempt, stamp_s=time.time(), operator="tester",
            velocity=(0.03, 0.0, 0.0)))
        if not wait_for(lambda: all(states[r] and states[r][-1].safety == "WALKING"
                                    for r in (1, 2)), 10.0, 0.05):
            continue
        before = {r: states[r][-1].joint_pos_rad for r in (1, 2)}

        def moved() -> bool:
            return all(states[r][-1].safety == "WALKING" and max(
                abs(a - b) for a, b in zip(states[r][-1].joint_pos_rad, before[r])) > 1e-3
                for r in (1, 2))
        if wait_for(moved, 5.0, 0.05):
            return True, halts
    return False, halts


def _last(states) -> dict[int, str]:
    """Each robot side's last reported safety, stop reason and command seq (a failure's why)."""
    return {r: (f"{s[-1].safety} stop={s[-1].stop_reason!r} last_cmd={s[-1].last_cmd_seq} "
                f"rejected={s[-1].cmd_rejected}" if s else "none") for r, s in states.items()}


def test_pair_across_namespaces_walks_halts_on_a_cut_link_and_walks_again(tmp_path) -> None:
    p = "n" + uuid.uuid4().hex[:8]
    with topology() as net:
        hub = net["hub_addr"]
        d = tmp_path / "keys"
        keys.init_keys(d, [p], hosts=["127.0.0.1", *hub.values()])
        secure = ["--secure", str(d), "--allow-remote"]
        logs = {n: tmp_path / f"{n}.log" for n in ("router", "server", "bridge1", "bridge2")}
        procs = {"router": _spawn(net["ns"]["hub"], ["router", "--pair", p, "--listen",
                                                     f"tls/0.0.0.0:{PORT}", *secure],
                                  logs["router"])}
        try:
            assert wait_for(lambda: "tandem router:" in logs["router"].read_text(), STARTUP_S,
                            0.05), logs["router"].read_text()
            procs["server"] = _spawn(net["ns"]["hub"], [
                "serve", "--headless", "--pair", p, "--connect", f"tls/127.0.0.1:{PORT}",
                *secure], logs["server"])
            for r in (1, 2):
                procs[f"bridge{r}"] = _spawn(net["ns"][f"r{r}"], [
                    "bridge", "--robot", str(r), "--backend", "mock", "--pair", p,
                    "--connect", f"tls/{hub[f'r{r}']}:{PORT}", *secure], logs[f"bridge{r}"])
            cfg = transport.default_config(connect=f"tls/{hub['root']}:{PORT}", mode="client",
                                           identity=keys.Identity.of(d, p, "console"),
                                           allow_remote=True)
            with transport.Node(p, "console-netns", cfg) as node:
                status: list[schemas.ServerStatus] = []
                states: dict[int, list[schemas.RobotState]] = {1: [], 2: []}
                node.subscribe(topics.status_key(p), "status", status.append)
                for r in (1, 2):
                    node.subscribe(topics.state_key(p, r), "state", states[r].append,
                                   expect_robot=r)
                every = "\n".join(f"{n}: {f.read_text()[-1500:]}" for n, f in logs.items())
                assert wait_for(lambda: status and status[-1].state == "RUNNING", STARTUP_S,
                                0.05), every
                walked, halts = _walk(node, p, status, states, 1)
                assert walked, (status[-1], halts)

                bridge1_before = logs["bridge1"].read_text()
                n_status = len(status)
                t_cut = time.time()
                _ip("link", "set", net["hub_if"]["r1"], "down", ns=net["ns"]["hub"])
                assert wait_for(lambda: any(s.state == "HALTED" for s in status[n_status:]),
                                5.0, 0.005), status[-1]
                t_halt = time.time()
                assert t_halt - t_cut <= HALT_BUDGET_S, t_halt - t_cut
                assert wait_for(lambda: states[2][-1].safety == "SAFE", 5.0, 0.02), states[2][-1]
                seen = {}
                assert wait_for(lambda: seen.update(log_transitions(
                    logs["bridge1"].read_text()[len(bridge1_before):])) or (1, "SAFE") in seen,
                    5.0, 0.05), logs["bridge1"].read_text()[-1500:]
                assert seen[(1, "SAFE")] - t_cut <= SAFE_BUDGET_S, seen[(1, "SAFE")] - t_cut
                print(f"netns cut: robot 1 SAFE {1e3 * (seen[(1, 'SAFE')] - t_cut):.0f} ms, "
                      f"server HALTED seen {1e3 * (t_halt - t_cut):.0f} ms after the cut")

                n1 = len(states[1])
                _ip("link", "set", net["hub_if"]["r1"], "up", ns=net["ns"]["hub"])
                assert wait_for(lambda: len(states[1]) > n1 + 10, 30.0, 0.05), \
                    logs["bridge1"].read_text()[-1500:]      # robot 1's side is back
                assert states[1][-1].safety == "SAFE"
                walked, halts = _walk(node, p, status, states, 10)
                assert walked, (status[-1], halts, _last(states), logs["server"].read_text()[-2000:],
                                logs["bridge1"].read_text()[-2500:])
        finally:
            stop_processes(procs.values())
