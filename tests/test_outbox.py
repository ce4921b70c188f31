"""The server's outbox thread: latest wins per robot, commands before diagnostics, refused
commands are never sent and halt the loop, and over a real Zenoh session on loopback every
robot gets its newest command."""

from __future__ import annotations

import math
import threading
import time

import msgspec
from procs import WireNode, free_port

from robots.wire import schemas, topics
from server.live.loop import ServerLoop
from server.live.outbox import Outbox
from server.net import transport
from server.pair.controller import make_command
from server.pair.setup import Setup

PAIR = "outbox"


class GatedNode(WireNode):
    """A :class:`WireNode` whose publish waits for ``gate`` first (a stalled link)."""

    def __init__(self) -> None:
        super().__init__(PAIR)
        self.gate = threading.Event()
        self.gate.set()
        self.entered = threading.Event()

    def publish(self, key: str, msg, *, reliable: bool = True) -> None:
        self.entered.set()
        self.gate.wait(5.0)
        super().publish(key, msg, reliable=reliable)


def _nan_command(robot: int, seq: int) -> schemas.RobotCommand:
    cmd = make_command(robot, seq, "hold")
    return msgspec.structs.replace(cmd, com_ref=schemas.ComRef(
        pos_m=(math.nan, 0.0), vel_m_s=(0.0, 0.0), acc_m_s2=(0.0, 0.0)), mode="com")


def test_a_blocked_link_delays_nothing_and_only_the_newest_command_goes_after_it() -> None:
    node = GatedNode()
    outbox = Outbox(node, PAIR)
    outbox.start()
    try:
        node.gate.clear()
        outbox.send(1, make_command(1, 1, "hold"))
        assert node.entered.wait(2.0)            # the outbox is stuck in the first publish
        for seq in range(2, 12):
            outbox.send(1, make_command(1, seq, "hold"))
        outbox.send(2, make_command(2, 12, "hold"))
        outbox.send(1, make_command(1, 13, "stop"))
        # the hand-overs returned while the first publish is still stuck (had they waited for
        # it, its 5 s gate would have timed out and published by now)
        assert node.sent == []
        node.gate.set()
        assert outbox.flush(5.0)
    finally:
        outbox.close()
    seqs = [(m.robot, m.seq, m.mode) for _, m in node.sent]
    assert seqs == [(1, 1, "hold"), (1, 13, "stop"), (2, 12, "hold")]
    assert outbox.superseded == 10
    assert [k for k, _ in node.sent] == [topics.cmd_key(PAIR, 1)] * 2 + [topics.cmd_key(PAIR, 2)]


def test_commands_go_before_the_diagnostics_handed_over_with_them() -> None:
    """A Diag built on the outbox (a callable) and a status queued before this tick's
    commands still go after them; a full diagnostics queue drops its oldest item."""
    node = GatedNode()
    outbox = Outbox(node, PAIR)
    outbox.start()
    try:
        node.gate.clear()
        outbox.post("news/0", make_command(1, 0, "hold"))       # any valid message will do
        assert node.entered.wait(2.0)
        for k in range(1, 12):
            outbox.post(f"news/{k}", lambda k=k: make_command(1, 100 + k, "hold"))
        outbox.send(2, make_command(2, 50, "hold"))
        outbox.send(1, make_command(1, 51, "hold"))
        node.gate.set()
        assert outbox.flush(5.0)
    finally:
        outbox.close()
    keys = [k for k, _ in node.sent]
    assert keys[:3] == ["news/0", topics.cmd_key(PAIR, 1), topics.cmd_key(PAIR, 2)]
    assert keys[3:] == [f"news/{k}" for k in range(4, 12)]      # 8 kept, the 3 oldest dropped
    assert outbox.dropped == 3


def test_a_refused_command_is_not_sent_and_halts_the_loop_at_its_next_tick() -> None:
    node = GatedNode()
    loop = ServerLoop(node, Setup())
    loop.state = "RUNNING"
    loop.outbox.send(1, _nan_command(1, 1))
    assert loop.outbox.flush(5.0)
    assert node.sent == []                       # nothing non-finite left the server
    loop.tick()
    assert loop.state == "HALTED"
    assert "command to robot 1 invalid" in loop.message and "finite" in loop.message.lower()
    assert loop.outbox.flush(5.0)
    stops = [m for k, m in node.sent if k.endswith("/cmd") and m.mode == "stop"]
    assert sorted(m.robot for m in stops) == [1, 2]
    assert loop.outbox.take_rejected() == []   # taken once


def test_every_robot_gets_its_newest_command_over_zenoh_and_a_closed_outbox_refuses() -> None:
    port = free_port()
    got: dict[int, list[int]] = {1: [], 2: []}
    lock = threading.Lock()
    server_cfg = transport.default_config(listen=[f"tcp/127.0.0.1:{port}"])
    robot_cfg = transport.default_config(connect=[f"tcp/127.0.0.1:{port}"])
    with transport.Node(PAIR, "server", server_cfg) as server, \
            transport.Node(PAIR, "robots", robot_cfg) as robots:
        for r in (1, 2):
            def on_cmd(m: schemas.RobotCommand, r: int = r) -> None:
                with lock:
                    got[r].append(m.seq)
            robots.subscribe(topics.cmd_key(PAIR, r), "cmd", on_cmd, expect_robot=r)
        time.sleep(1.0)                          # subscription propagation
        outbox = Outbox(server, PAIR)
        outbox.start()
        seq = 0
        for _ in range(30):
            for r in (1, 2):
                seq += 1
                outbox.send(r, make_command(r, seq, "hold"))
            time.sleep(1 / 60)
        outbox.close()
        try:
            outbox.send(1, make_command(1, seq + 1, "hold"))
            raise AssertionError("a closed outbox took a command")
        except RuntimeError as exc:
            assert "closed" in str(exc)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not (got[1] and got[1][-1] == seq - 1
                                                   and got[2] and got[2][-1] == seq):
            time.sleep(0.01)
    with lock:
        assert got[1][-1] == seq - 1 and got[2][-1] == seq     # the newest of each
        for r in (1, 2):
            assert got[r] == sorted(got[r]) and len(set(got[r])) == len(got[r])
        assert len(got[1]) + len(got[2]) + outbox.superseded == seq
