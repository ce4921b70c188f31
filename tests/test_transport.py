"""Zenoh transport with real sessions on 127.0.0.1: config, keys, mailboxes, rejects, liveliness."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator

import msgspec
import pytest

from robots.fakes import free_port
from robots.wire import schemas, topics
from server.net.transport import Node, default_config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def wait_until(cond: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    """Poll ``cond`` every ms until true or timeout (a liveness wait, not a timing assertion)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.001)
    return cond()


def wait_subscribed(node: Node, key: str, timeout_s: float = 5.0) -> bool:
    """Wait until ``node`` knows a subscriber on ``key`` (Zenoh's matching status), so a
    reliable put is not lost to a subscription declaration still in flight."""
    probe = node.session.declare_publisher(key)
    try:
        return wait_until(lambda: probe.matching_status.matching, timeout_s)
    finally:
        probe.undeclare()


@contextlib.contextmanager
def node_pair(pair: str, role_a: str = "server", role_b: str = "peer") -> Iterator[tuple]:
    """Two connected Nodes: ``a`` listens on a free loopback port, ``b`` connects to it."""
    port = free_port()
    with Node(pair, role_a, default_config(listen=f"tcp/127.0.0.1:{port}")) as a, \
            Node(pair, role_b, default_config(connect=f"tcp/127.0.0.1:{port}")) as b:
        live = a.liveliness()
        assert wait_until(lambda: role_b in live.alive())
        yield a, b, port


def test_default_config_is_loopback_peer_without_multicast() -> None:
    cfg = default_config(listen="tcp/127.0.0.1:7447", connect=["tcp/127.0.0.1:7448"])
    assert json.loads(cfg.get_json("mode")) == "peer"
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7448"]
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 500
    for ep in ("tcp/0.0.0.0:7447", "tcp/192.168.1.2:7447", "tcp/example.org:1"):
        with pytest.raises(ValueError):
            default_config(connect=ep)


def test_config_file_with_overrides(tmp_path) -> None:
    path = tmp_path / "z.json5"
    path.write_text('{mode: "peer", scouting: {multicast: {enabled: false}}}')
    cfg = default_config(listen="tcp/127.0.0.1:9000", config_file=str(path))
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9000"]


def test_key_expressions() -> None:
    assert topics.state_key("p1", 1) == "tandem/p1/robot/1/state"
    assert topics.cmd_key("p1", 2) == "tandem/p1/robot/2/cmd"
    assert topics.status_key("p1") == "tandem/p1/server/status"
    assert topics.params_key("p1").endswith("/params")
    assert topics.goal_key("p1").endswith("/goal")
    assert topics.estop_key("p1").endswith("/estop")
    assert topics.alive_key("p1", "bridge1") == "tandem/p1/alive/bridge1"
    for bad in (lambda: topics.state_key("p1", 3), lambda: topics.cmd_key("a/b", 1),
                lambda: topics.goal_key("*"), lambda: topics.alive_key("p", "x/y")):
        with pytest.raises(ValueError):
            bad()


def _state(seq: int, robot: int = 1) -> schemas.RobotState:
    return schemas.RobotState(robot=robot, seq=seq, stamp_s=time.time(), joint_pos_rad=[0.0] * 25,
                              joint_stiffness=[0.5] * 25, safety="IDLE")


def _cmd(seq: int, robot: int = 1) -> schemas.RobotCommand:
    t = time.time()
    return schemas.RobotCommand(robot=robot, seq=seq, stamp_s=t, valid_until_s=t + 0.1,
                                mode="hold")


def test_state_is_latest_wins_and_commands_are_fifo_and_counted() -> None:
    with node_pair("tl") as (a, b, _):
        box = a.latest(topics.state_key("tl", 1), "state", expect_robot=1)
        queue = b.command_queue(topics.cmd_key("tl", 1), maxsize=16, expect_robot=1)
        assert wait_subscribed(b, topics.state_key("tl", 1))
        assert wait_subscribed(a, topics.cmd_key("tl", 1))
        for i in range(1, 51):       # reliable: the test must not depend on a best-effort one
            b.publish(topics.state_key("tl", 1), _state(i))
        assert wait_until(lambda: box.received == 50)
        assert box.get()[0].seq == 50                            # only the newest is kept
        for i in range(1, 101):
            a.publish(topics.cmd_key("tl", 1), _cmd(i))
        assert wait_until(lambda: queue.received == 100)
        assert len(queue) == 16 and queue.overflow == 84         # nothing dropped silently
        assert [m.seq for m, _ in queue.drain()] == list(range(85, 101))
        assert a.rejects.total == 0 and b.rejects.total == 0


INPUTS = [("state", lambda p: topics.state_key(p, 1)), ("cmd", lambda p: topics.cmd_key(p, 1)),
          ("params", topics.params_key), ("goal", topics.goal_key),
          ("estop", topics.estop_key)]


def _bad_payloads(kind: str, good: msgspec.Struct) -> dict[str, bytes]:
    d = msgspec.to_builtins(good)
    nan = dict(d)
    nan["stamp_s"] = float("nan")
    out = {"decode": b"\xc1\xc1", "size": b"\x90" * (schemas.MAX_PAYLOAD_BYTES + 1),
           "version": msgspec.msgpack.encode({**d, "v": 99}),
           "nonfinite": msgspec.msgpack.encode(nan)}
    if "robot" in d:
        out["robot_unknown"] = msgspec.msgpack.encode({**d, "robot": 7})
    return out


@pytest.mark.parametrize("kind,key_of", INPUTS, ids=[k for k, _ in INPUTS])
def test_bad_messages_on_every_input_topic_rejected_and_counted(kind: str, key_of) -> None:
    from test_schemas import examples
    pair = f"rj{kind}"
    good = examples()[kind]
    if kind in ("state", "cmd"):
        good = msgspec.structs.replace(good, robot=1)
    with node_pair(pair) as (a, b, _):
        got: list[object] = []
        a.subscribe(key_of(pair), kind, got.append, expect_robot=1)
        assert wait_subscribed(b, key_of(pair))
        bad = _bad_payloads(kind, good)
        for payload in bad.values():
            b.put_raw(key_of(pair), payload)
        b.put_raw(key_of(pair), schemas.encode(good))     # a good one after them still passes
        assert wait_until(lambda: len(got) == 1 and a.rejects.total == len(bad))
        codes = a.rejects.by_code()
        assert codes.get("size") == 1 and codes.get("version") == 1 and codes.get("decode") == 1
        assert codes.get("nonfinite") == 1
        assert a.rejects.by_topic() == {key_of(pair): len(bad)}
        assert got == [good]


def test_liveliness_join_and_leave() -> None:
    with node_pair("lv") as (a, _b, port):
        events: list[tuple[str, bool]] = []
        a.liveliness(lambda role, alive: events.append((role, alive)))
        with Node("lv", "bridge2", default_config(connect=f"tcp/127.0.0.1:{port}")):
            assert wait_until(lambda: ("bridge2", True) in events)
        assert wait_until(lambda: ("bridge2", False) in events)


def test_node_closes_its_session_on_exception() -> None:
    node = Node("ex", "crasher")
    with pytest.raises(RuntimeError, match="boom"):
        with node:
            node.subscribe("tandem/ex/x", "state", lambda m: None)
            raise RuntimeError("boom")
    assert node._session is None
    with pytest.raises(RuntimeError):
        node.session                                            # noqa: B018


CHILD = """
import sys, time
sys.path.insert(0, {root!r})
from server.net.transport import Node, default_config
with Node("hung", "child", default_config(connect="tcp/127.0.0.1:{port}")) as n:
    n.subscribe("tandem/hung/x", "state", lambda m: None)
    print("ready", flush=True)
    time.sleep({sleep})
"""


def test_hung_peer_is_caught_by_the_lease_and_exiting_child_terminates() -> None:
    port = free_port()
    with Node("hung", "server", default_config(listen=f"tcp/127.0.0.1:{port}")) as a:
        live = a.liveliness()
        child = subprocess.Popen([sys.executable, "-c", CHILD.format(root=ROOT, port=port,
                                                                     sleep=30)],
                                 stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout is not None and child.stdout.readline().strip() == "ready"
            assert wait_until(lambda: live.is_alive("child"))
            os.kill(child.pid, signal.SIGSTOP)                  # hung: socket open, no traffic
            assert wait_until(lambda: not live.is_alive("child"), timeout_s=5.0)
        finally:
            child.kill()
            child.wait(10)
        quick = subprocess.run([sys.executable, "-c", CHILD.format(root=ROOT, port=port,
                                                                   sleep=0)],
                               capture_output=True, text=True, timeout=20)
        assert quick.returncode == 0 and "ready" in quick.stdout       # exits: nothing left open
