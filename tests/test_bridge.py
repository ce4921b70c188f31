"""The robot-side bridge: watchdog, e-stop, a killed server, and the real LoLA / NAOqi backend
code driven against fakes of the robot end. The only timing assertions are the issue's safety
deadline: SAFE within 250 ms of a missed command deadline (or of an e-stop)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import msgspec
import numpy as np
from test_transport import node_pair, wait_until

from robots.backends.lola import LolaBackend
from robots.backends.mock import STAND_POSE_RAD, MockBackend
from robots.bridge import ARM_JOINTS, Bridge, BridgeConfig, Safety
from robots.fakes import FakeLola, FakeNaoqi, free_port
from robots.nao_joints import JOINT_LIMITS_RAD, LOLA_JOINTS
from robots.wire import schemas, topics
from server.net.transport import Node, default_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.dirname(os.path.abspath(__file__))
SAFE_BUDGET_S = 0.25
VALID_FOR_S = 0.1
# distinct in-limit targets, so a permuted joint order cannot go unnoticed
TARGET = [lo + (hi - lo) * (0.35 + 0.012 * i) for i, (lo, hi) in enumerate(JOINT_LIMITS_RAD)]


def command(seq: int, robot: int = 1, mode: str = "joints", **kw) -> schemas.RobotCommand:
    t = time.time()
    if mode in ("joints", "com") and "joint_pos_rad" not in kw:
        kw["joint_pos_rad"] = TARGET
    return schemas.RobotCommand(robot=robot, seq=seq, stamp_s=t, valid_until_s=t + VALID_FOR_S,
                                mode=mode, **kw)


class Streamer:
    """Publishes (or submits) a command at 60 Hz in a thread; ``last_s`` is the last send.
    ``make(seq)`` builds each command (default: :func:`command` with ``kw``)."""

    def __init__(self, send, make=None, **kw) -> None:
        self.send, self.kw, self.seq, self.last_s = send, kw, 0, 0.0
        self.make = make or (lambda seq: command(seq, **self.kw))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.seq += 1
            self.send(self.make(self.seq))
            self.last_s = time.monotonic()
            time.sleep(1 / 60)

    def __enter__(self) -> Streamer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def time_entered(bridge: Bridge, state: Safety, after_s: float = 0.0) -> float | None:
    for t, s, _ in bridge.transitions:
        if s is state and t >= after_s:
            return t
    return None


def all_finite(writes) -> bool:
    return all(math.isfinite(x) for pos, stiff in writes for x in list(pos) + list(stiff))


def test_watchdog_safe_stop_within_250ms_of_the_deadline() -> None:
    with node_pair("wd", "server", "bridge1") as (server, bnode, _):
        mock = MockBackend()
        bridge = Bridge(mock, BridgeConfig(robot=1, pair="wd"), bnode)
        states = server.latest(topics.state_key("wd", 1), "state", expect_robot=1)
        bridge.start()
        try:
            assert wait_until(lambda: bridge.state is Safety.IDLE)
            with Streamer(lambda c: server.publish(topics.cmd_key("wd", 1), c),
                          mode="walk", walk_vel=(0.1, 0.0, 0.0), joint_pos_rad=TARGET) as s:
                assert wait_until(lambda: bridge.state is Safety.WALKING)
                time.sleep(0.3)
            deadline = s.last_s + VALID_FOR_S           # the publisher's own deadline
            assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
            t_safe = time_entered(bridge, Safety.SAFE)
            assert t_safe is not None and t_safe - deadline <= SAFE_BUDGET_S
            assert t_safe - bridge.cmd_deadline <= SAFE_BUDGET_S
            assert "watchdog" in bridge.stop_reason
            assert mock.stop_walk_calls >= 1 and mock.walk_calls[-1] == (0.1, 0.0, 0.0)
            time.sleep(0.05)
            pos, stiff = mock.writes[-1]
            assert max(np.array(stiff)[ARM_JOINTS]) <= bridge.cfg.arm_safe_stiffness + 1e-9
            legs = slice(7, 18)
            assert np.allclose(np.array(pos)[legs], np.array(TARGET)[legs], atol=1e-6)  # held
            assert wait_until(lambda: states.get() is not None
                              and states.get()[0].safety == "SAFE")
            assert states.get()[0].walking is False
            # the state reports what the motors were last told (Fig. 15 reads their error)
            held = np.array(states.get()[0].joint_target_rad)
            assert np.allclose(held[legs], np.array(TARGET)[legs], atol=1e-6)
        finally:
            bridge.stop()
        assert all_finite(mock.writes)


def test_estop_reaches_safe_and_latches_until_released() -> None:
    with node_pair("es", "server", "bridge2") as (server, bnode, _):
        bridge = Bridge(MockBackend(), BridgeConfig(robot=2, pair="es"), bnode)
        bridge.start()
        try:
            with Streamer(lambda c: server.publish(topics.cmd_key("es", 2), c), robot=2) as s:
                assert wait_until(lambda: bridge.state is Safety.STANDING)   # joints: a posture
                t0 = time.monotonic()
                server.publish(topics.estop_key("es"), schemas.EStop(
                    seq=1, stamp_s=time.time(), operator="op", engage=True, reason="test"))
                assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
                t_safe = time_entered(bridge, Safety.SAFE, t0)
                assert t_safe is not None and t_safe - t0 <= SAFE_BUDGET_S
                time.sleep(0.1)                     # commands keep coming: refused, still SAFE
                assert bridge.state is Safety.SAFE
            assert bridge.rejects.by_code().get("not_armed", 0) >= 1
            server.publish(topics.cmd_key("es", 2), command(s.seq + 1, robot=2, mode="hold"))
            assert wait_until(lambda: bridge.rejects.by_code().get("estop") == 1)
            assert bridge.state is Safety.SAFE
            server.publish(topics.estop_key("es"), schemas.EStop(
                seq=2, stamp_s=time.time(), operator="op", engage=False))
            time.sleep(0.1)
            server.publish(topics.cmd_key("es", 2), command(s.seq + 2, robot=2, mode="hold"))
            assert wait_until(lambda: bridge.state is Safety.IDLE)
        finally:
            bridge.stop()


PUBLISHER = """
import sys, time
sys.path.insert(0, {root!r}); sys.path.insert(0, {here!r})
from robots.wire import topics
from server.net.transport import Node, default_config
from test_bridge import command
with Node("k9", "server", default_config(connect="tcp/127.0.0.1:{port}")) as n:
    seq = 0
    while True:
        seq += 1
        n.publish(topics.cmd_key("k9", 1), command(seq))
        if seq == 5:
            print("streaming", flush=True)
        time.sleep(1 / 60)
"""


def test_kill9_of_the_command_publisher_reaches_safe_within_250ms() -> None:
    port = free_port()
    with Node("k9", "bridge1", default_config(listen=f"tcp/127.0.0.1:{port}")) as bnode:
        mock = MockBackend()
        bridge = Bridge(mock, BridgeConfig(robot=1, pair="k9"), bnode)
        bridge.start()
        child = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER.format(root=ROOT, here=HERE, port=port)],
            stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout is not None and child.stdout.readline().strip() == "streaming"
            assert wait_until(lambda: bridge.state is Safety.STANDING)    # joints: a posture
            time.sleep(0.2)
            t_kill = time.monotonic()
            child.send_signal(signal.SIGKILL)
            child.wait(5)
            assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
            t_safe = time_entered(bridge, Safety.SAFE, t_kill)
            assert t_safe is not None
            assert t_safe - bridge.cmd_deadline <= SAFE_BUDGET_S
            assert t_safe - t_kill <= VALID_FOR_S + SAFE_BUDGET_S
        finally:
            child.kill()
            child.wait(5)
            bridge.stop()
        assert all_finite(mock.writes)


def test_nonfinite_and_malformed_commands_change_nothing_and_never_reach_the_robot() -> None:
    with node_pair("nf", "server", "bridge1") as (server, bnode, _):
        mock = MockBackend()
        bridge = Bridge(mock, BridgeConfig(robot=1, pair="nf"), bnode)
        bridge.start()
        try:
            assert wait_until(lambda: bridge.state is Safety.IDLE)
            good = msgspec.to_builtins(command(1))
            key = topics.cmd_key("nf", 1)
            for i, bad in enumerate([float("nan"), float("inf"), -float("inf")]):
                q = list(TARGET)
                q[i * 7] = bad
                server.put_raw(key, msgspec.msgpack.encode({**good, "joint_pos_rad": q}))
            server.put_raw(key, msgspec.msgpack.encode({**good, "robot": 2}))
            server.put_raw(key, msgspec.msgpack.encode({**good, "v": 0}))
            assert wait_until(lambda: bnode.rejects.total == 5)
            time.sleep(0.05)
            assert bridge.state is Safety.IDLE and bridge.cmd_deadline == 0.0
            # a fault upstream of the send producing NaN: refused, then a safe stop
            server.publish(key, command(2))
            assert wait_until(lambda: bridge.state is Safety.STANDING)    # joints: a posture
            n_before = len(mock.writes)
            bridge._targets = lambda now, frame: (np.full(25, np.nan), np.full(25, 0.5))
            assert wait_until(lambda: bridge.state is Safety.SAFE)
            assert bridge.send_refused >= 1
        finally:
            bridge.stop()
        assert n_before > 0 and len(mock.writes) == n_before and all_finite(mock.writes)


def test_lola_backend_against_the_fake_robot_end() -> None:
    with FakeLola() as fake:
        bridge = Bridge(LolaBackend(fake.socket_path), BridgeConfig(robot=1, read_timeout_s=0.1))
        bridge.start()
        try:
            assert wait_until(lambda: bridge.state is Safety.IDLE)
            with Streamer(bridge.submit, stiffness=[0.9] * 25):
                assert wait_until(lambda: fake.received and np.allclose(
                    fake.received[-1]["Position"], TARGET, atol=1e-5), 3.0)
                assert wait_until(lambda: np.allclose(fake.position, TARGET, atol=1e-3))
                bridge.submit(command(10_000, mode="walk", walk_vel=(0.1, 0.0, 0.0)))
                time.sleep(0.05)
            assert bridge.rejects.by_code().get("unsupported") == 1        # no walk engine
            assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
            assert time_entered(bridge, Safety.SAFE) - bridge.cmd_deadline <= SAFE_BUDGET_S
            assert 850 <= fake.last_sent_size <= 950
            last = fake.received[-1]
            assert set(last) == {"Position", "Stiffness"} and len(last["Position"]) == 25
            assert fake.nonfinite == 0 and fake.malformed == 0
            fake.paused = True                    # the robot end hangs: DISCONNECTED
            assert wait_until(lambda: bridge.state is Safety.DISCONNECTED)
            fake.paused = False                   # comes back: reconnect, but stay SAFE
            assert wait_until(lambda: bridge.state is Safety.SAFE and fake.connections == 2)
        finally:
            bridge.stop()


def naoqi_bridge(fake: FakeNaoqi, robot: int) -> Bridge:
    """A started bridge on the NAOqi backend against ``fake``, IDLE once the wait succeeds."""
    from robots.backends.naoqi import NaoqiBackend
    bridge = Bridge(NaoqiBackend(fake.url), BridgeConfig(robot=robot))
    bridge.start()
    wait_until(lambda: bridge.state is Safety.IDLE)
    return bridge


def naoqi_scenario() -> None:
    """Run in a child process (libqi may abort at interpreter exit): prints a JSON result."""
    from robots.backends.naoqi import LEG_JOINTS
    out: dict = {}
    with FakeNaoqi() as fake:
        bridge = naoqi_bridge(fake, 2)
        out["idle"] = bridge.state is Safety.IDLE
        with Streamer(bridge.submit, robot=2, stiffness=[0.7] * 25) as s:
            out["tracked"] = wait_until(lambda: np.allclose(
                fake.motion.getAngles(list(LOLA_JOINTS), False), TARGET, atol=1e-5), 3.0)
            s.kw.update(mode="walk", walk_vel=(0.05, 0.0, 0.1), joint_pos_rad=TARGET)
            time.sleep(0.2)
        wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        t_safe = time_entered(bridge, Safety.SAFE)
        out["safe_after_deadline_s"] = None if t_safe is None else t_safe - bridge.cmd_deadline
        bridge.stop()
        calls = list(fake.motion.calls)
        angles = [a for n, a in calls if n == "setAngles"]
        out["first_names_in_lola_order"] = list(angles[0][0]) == list(LOLA_JOINTS)
        legs = {LOLA_JOINTS[i] for i in LEG_JOINTS}
        walk_i = next(i for i, (n, _) in enumerate(calls) if n == "move")
        stop_i = next(i for i, (n, _) in enumerate(calls) if n == "stopWalk")
        out["legs_left_to_walk_engine"] = all(
            not legs & set(a[0]) for n, a in calls[walk_i + 1:stop_i] if n == "setAngles")
        out["move"] = [list(a) for n, a in calls if n == "move"][-1]
        out.update(naoqi_outcome(fake))
    print(json.dumps(out), flush=True)
    os._exit(0)


def naoqi_outcome(fake: FakeNaoqi) -> dict:
    """What every NAOqi scenario reports of the fake: non-finite calls, the arms' stiffness."""
    return {"nonfinite": fake.motion.nonfinite, "arm_stiffness": max(
        fake.motion.getStiffnesses([LOLA_JOINTS[i] for i in ARM_JOINTS]))}


def run_scenario(module: str, function: str, timeout_s: float = 30.0) -> dict:
    """Run ``module.function()`` of tests/ in a child process (libqi may abort at interpreter
    exit) and return the JSON result it printed last."""
    code = (f"import sys; sys.path[:0] = [{ROOT!r}, {HERE!r}]; "
            f"import {module}; {module}.{function}()")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout_s)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_naoqi_backend_against_a_qi_hosted_fake_robot() -> None:
    out = run_scenario("test_bridge", "naoqi_scenario")
    assert out["idle"] and out["tracked"] and out["first_names_in_lola_order"], out
    assert out["legs_left_to_walk_engine"], out
    assert out["move"] == [0.05, 0.0, 0.1], out
    assert out["safe_after_deadline_s"] is not None, out
    assert out["safe_after_deadline_s"] <= SAFE_BUDGET_S, out
    # the NAOqi backend re-sends stiffness only on changes above 1e-3 (it rarely changes)
    assert out["nonfinite"] == 0 and out["arm_stiffness"] <= BridgeConfig(1).arm_safe_stiffness + 1e-3, out


def test_tandem_bridge_command_publishes_state_and_exits() -> None:
    port = free_port()
    with Node("cli", "server", default_config(listen=f"tcp/127.0.0.1:{port}")) as server:
        states = server.latest(topics.state_key("cli", 2), "state", expect_robot=2)
        live = server.liveliness()
        proc = subprocess.Popen(
            [sys.executable, "-m", "server.app.cli", "bridge", "--robot", "2", "--backend", "mock",
             "--pair", "cli", "--connect", f"tcp/127.0.0.1:{port}", "--log-level", "WARNING"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert wait_until(lambda: states.get() is not None, 15.0)
            assert live.is_alive("bridge2")
            msg = states.get()[0]
            assert msg.robot == 2 and msg.safety == "IDLE" and msg.backend == "mock"
            assert np.allclose(msg.joint_pos_rad, STAND_POSE_RAD)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(10) == 0
            assert wait_until(lambda: not live.is_alive("bridge2"))
        finally:
            proc.kill()
            proc.wait(5)
