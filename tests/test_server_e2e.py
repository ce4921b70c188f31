"""`tandem serve --headless` + `tandem sim` as separate processes over real Zenoh on 127.0.0.1."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from pathlib import Path

import msgspec
import numpy as np
import pytest
from procs import free_port, running_pair, wait_for

from robots.wire import schemas, topics
from server.net import transport

STARTUP_S = 40.0


class Watch:
    """Every status and robot state the tester hears, with its receive time."""

    def __init__(self, node: transport.Node, pair: str):
        self.lock = threading.Lock()
        self.status: list[tuple[float, schemas.ServerStatus]] = []
        self.states: dict[int, list[tuple[float, schemas.RobotState]]] = {1: [], 2: []}
        self.cmd_raw: list[bytes] = []
        node.subscribe(topics.status_key(pair), "status", self._on_status)
        for r in (1, 2):
            node.subscribe(topics.state_key(pair, r), "state",
                           lambda m, r=r: self._on_state(r, m), expect_robot=r)
            node.session.declare_subscriber(topics.cmd_key(pair, r), self._on_cmd)

    def _on_status(self, m):
        with self.lock:
            self.status.append((time.monotonic(), m))

    def _on_state(self, r, m):
        with self.lock:
            self.states[r].append((time.monotonic(), m))

    def _on_cmd(self, sample):
        with self.lock:
            self.cmd_raw.append(sample.payload.to_bytes())

    def last_status(self) -> schemas.ServerStatus | None:
        with self.lock:
            return self.status[-1][1] if self.status else None

    def last_state(self, r: int) -> schemas.RobotState | None:
        with self.lock:
            return self.states[r][-1][1] if self.states[r] else None

    def first_status_after(self, t0: float, states: tuple[str, ...]) -> float | None:
        with self.lock:
            for t, m in self.status:
                if t >= t0 and m.state in states:
                    return t - t0
        return None

    def first_state_after(self, r: int, t0: float, safety: str) -> float | None:
        with self.lock:
            for t, m in self.states[r]:
                if t >= t0 and m.safety == safety:
                    return t - t0
        return None


def start(pair) -> Watch:
    w = Watch(pair.node, pair.name)
    ok = wait_for(lambda: (s := w.last_status()) is not None and s.state == "RUNNING", STARTUP_S)
    assert ok, f"server never RUNNING\n{pair.log('server')}\n{pair.log('sim')}"
    return w


def goal(pair, seq: int, **kw) -> None:
    pair.node.publish(topics.goal_key(pair.name),
                      schemas.Goal(seq=seq, stamp_s=time.time(), operator="tester", **kw))


def test_goal_one_metre_ahead_walks_there_in_sync(tmp_path):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        x0 = [w.last_state(r).com_pos_m[0] for r in (1, 2)]
        goal(pair, 1, pose=(0.4 + 1.0, 0.0, 0.0))

        def arrived():
            s = [w.last_state(r) for r in (1, 2)]
            return all(abs(s[r].com_pos_m[0] - x0[r] - 1.0) < 0.02 for r in (0, 1)) and \
                not any(st.walking for st in s)
        assert wait_for(arrived, 60.0, 0.1), \
            f"not there: {[w.last_state(r).com_pos_m for r in (1, 2)]}\n{pair.log('server')}"
        with w.lock:
            s1 = [(t, m.com_pos_m[0]) for t, m in w.states[1]]
            s2 = [(t, m.com_pos_m[0]) for t, m in w.states[2]]
        # |x_c2 − x_c1 − L| over the whole walk, pairing states by arrival time
        t2 = np.array([t for t, _ in s2])
        x2 = np.array([x for _, x in s2])
        rel = [abs(np.interp(t, t2, x2) - x - 0.8) for t, x in s1 if t2[0] <= t <= t2[-1]]
        assert max(rel) < 0.05, max(rel)        # MpcParams' e± = ±5 cm (eq. 20)
        assert w.last_status().state == "RUNNING"


def test_kill_sim_halts_server_within_1s(tmp_path):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        goal(pair, 1, velocity=(0.03, 0.0, 0.0))
        time.sleep(1.0)
        t0 = pair.kill("sim")
        dt = wait_for(lambda: w.first_status_after(t0, ("HALTED",)), 3.0)
        assert dt is not None and dt <= 1.0, (dt, w.last_status())
        assert "robot" in w.last_status().message


def test_kill_server_robot_side_safe_within_250ms(tmp_path):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        goal(pair, 1, velocity=(0.03, 0.0, 0.0))
        assert wait_for(lambda: w.last_state(1).safety == "WALKING", 5.0)
        t0 = pair.kill("server")
        for r in (1, 2):
            dt = wait_for(lambda r=r: w.first_state_after(r, t0, "SAFE"), 3.0)
            assert dt is not None and dt <= 0.25, (r, dt)


def test_hung_sim_sigstop_halts_server(tmp_path):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        t0 = pair.kill("sim", signal.SIGSTOP)
        dt = wait_for(lambda: w.first_status_after(t0, ("HALTED",)), 3.0)
        assert dt is not None and dt <= 1.0, dt


def test_hung_server_sigstop_robot_side_safe(tmp_path):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        goal(pair, 1, velocity=(0.03, 0.0, 0.0))
        assert wait_for(lambda: w.last_state(2).safety == "WALKING", 5.0)
        t0 = pair.kill("server", signal.SIGSTOP)
        for r in (1, 2):
            dt = wait_for(lambda r=r: w.first_state_after(r, t0, "SAFE"), 3.0)
            assert dt is not None and dt <= 0.25, (r, dt)


def _bad_payloads(rng: np.random.Generator, kind: str, good: dict) -> list[bytes]:
    out = [b"", b"\xc1garbage", msgspec.msgpack.encode({**good, "v": 99}),
           msgspec.msgpack.encode({**good, "pad": "x" * 20000})]
    for key, value in good.items():
        if isinstance(value, float):
            for bad in (math.nan, math.inf, -math.inf, 1e12):
                out.append(msgspec.msgpack.encode({**good, key: bad}))
        elif isinstance(value, (list, tuple)) and value and isinstance(value[0], float):
            out.append(msgspec.msgpack.encode({**good, key: [math.nan] * len(value)}))
    if "robot" in good:
        out.append(msgspec.msgpack.encode({**good, "robot": 3}))
    for _ in range(20):
        blob = bytearray(msgspec.msgpack.encode(good))
        blob[rng.integers(len(blob))] = rng.integers(256)
        out.append(bytes(blob))
    return out


def test_malformed_inputs_rejected_counted_and_loop_keeps_running(tmp_path):
    """A flood of malformed inputs is rejected and counted; the loop keeps running and
    commanding (its rate under such a flood is a benchmark's to report, not a test's)."""
    with running_pair(tmp_path) as pair:
        w = start(pair)
        p = pair.name
        t = time.time()
        goods = {
            topics.goal_key(p): msgspec.to_builtins(schemas.Goal(
                seq=5, stamp_s=t, operator="fuzz", velocity=(0.0, 0.0, 0.0))),
            topics.params_key(p): msgspec.to_builtins(schemas.Params(
                seq=5, stamp_s=t, operator="fuzz", values={"q_d": 1e-4})),
            topics.estop_key(p): msgspec.to_builtins(schemas.EStop(
                seq=5, stamp_s=t, operator="fuzz", engage=False)),
            topics.state_key(p, 1): msgspec.to_builtins(w.last_state(2)),   # robot 2 on 1
        }
        rng = np.random.default_rng(4)
        sent = 0
        before = sum(w.last_status().rejected.values())
        for key, good in goods.items():
            for payload in _bad_payloads(rng, key, good):
                pair.node.put_raw(key, payload)
                sent += 1
                time.sleep(0.002)
        pair.node.put_raw(topics.params_key(p), msgspec.msgpack.encode(
            {**goods[topics.params_key(p)], "values": {"k1_n_per_m": -5.0}}))
        pair.node.put_raw(topics.params_key(p), msgspec.msgpack.encode(
            {**goods[topics.params_key(p)], "values": {"no_such_param": 1.0}}))
        time.sleep(1.0)
        status = w.last_status()
        assert status.state == "RUNNING", status.message
        assert sum(status.rejected.values()) - before >= sent - 40   # a few mutations stay valid
        seq0 = status.seq
        assert wait_for(lambda: w.last_status().seq >= seq0 + 30, 10.0, 0.05), "the loop stopped"
        assert w.last_status().state == "RUNNING"
        with w.lock:
            raw = list(w.cmd_raw)
        assert raw
        for payload in raw:          # every command decodes: finite, in range
            schemas.decode("cmd", payload)


def test_estop_halts_and_release_resumes_standing(tmp_path):
    """E-stop, a velocity goal sent while latched, release: the server refuses the goal, the
    pair resumes standing (no step in the next 3 s), and walks on a goal given after."""
    with running_pair(tmp_path) as pair:
        w = start(pair)
        goal(pair, 1, velocity=(0.03, 0.0, 0.0))
        time.sleep(0.5)
        t0 = time.monotonic()
        pair.node.publish(topics.estop_key(pair.name), schemas.EStop(
            seq=1, stamp_s=time.time(), operator="tester", engage=True, reason="test"))
        dt = wait_for(lambda: w.first_status_after(t0, ("ESTOP",)), 2.0)
        assert dt is not None and dt <= 1.0
        for r in (1, 2):
            assert wait_for(lambda r=r: w.first_state_after(r, t0, "SAFE"), 2.0) is not None
        diag = pair.node.latest(topics.diag_key(pair.name), "diag")
        goal(pair, 2, velocity=(0.05, 0.0, 0.0))         # while latched: refused
        assert wait_for(lambda: (d := diag.get()) is not None
                        and d[0].last_command.startswith("refused velocity"), 2.0), diag.get()
        pair.node.publish(topics.estop_key(pair.name), schemas.EStop(
            seq=2, stamp_s=time.time(), operator="tester", engage=False))
        assert wait_for(lambda: w.last_status().state == "RUNNING", 5.0), w.last_status().message
        x0 = [w.last_state(r).com_pos_m[0] for r in (1, 2)]
        time.sleep(3.0)
        moved = [abs(w.last_state(r).com_pos_m[0] - x0[r - 1]) for r in (1, 2)]
        assert max(moved) < 0.01, (moved, pair.log("server"))
        assert not any(w.last_state(r).walking for r in (1, 2))
        goal(pair, 3, velocity=(0.05, 0.0, 0.0))         # after the release: walks
        assert wait_for(lambda: all(w.last_state(r).com_pos_m[0] - x0[r - 1] > 0.03
                                    for r in (1, 2)), 10.0, 0.1), pair.log("server")


def _cpus_allowed(pid: int) -> set[str]:
    """Each thread's ``Cpus_allowed_list`` of process ``pid``."""
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            for line in (task / "status").read_text().splitlines():
                if line.startswith("Cpus_allowed_list:"):
                    out.add(line.split(":", 1)[1].strip())
    return out


def _console_child(server_pid: int) -> int | None:
    for d in Path("/proc").iterdir():
        with contextlib.suppress(OSError):
            if d.name.isdigit() and int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) \
                    == server_pid and b"console" in (d / "cmdline").read_bytes():
                return int(d.name)
    return None


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")
def test_cpus_pins_every_thread_of_server_and_sim_but_not_the_console(tmp_path):
    """``--cpus 0``: the server's and the simulator's threads (Zenoh's too) run on CPU 0, the
    pair runs, and the server's console child is back on every CPU."""
    every = _cpus_allowed(os.getpid())               # this test's CPUs: all of them
    args = ("--cpus", "0", "--console-port", str(free_port()))
    with running_pair(tmp_path, server_args=args, sim_args=("--cpus", "0")) as pair:
        start(pair)
        for which in ("server", "sim"):
            assert _cpus_allowed(pair.procs[which].pid) == {"0"}, which
        console = wait_for(lambda: _console_child(pair.procs["server"].pid), 20.0, 0.2)
        assert console is not None, pair.log("server")
        assert _cpus_allowed(console) == every
