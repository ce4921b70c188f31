"""Releasing an e-stop (or resuming a halt) never restarts motion by itself (ISO 13850): the
server refuses goals while it is stopped, says why, and resumes with the pair standing.
The server loop in process, on the wire stand-in (every message encoded and decoded)."""

from __future__ import annotations

import time

import pytest
from procs import WireNode
from test_loop import robot_state

from robots.wire import schemas, topics
from server.live.loop import ServerLoop
from server.pair.setup import Setup

PAIR = "estop"
WALK = (0.05, 0.0, 0.0)


class Rig:
    """A ServerLoop fed fresh robot states every tick; what it sent, by kind."""

    def __init__(self) -> None:
        self.node = WireNode(PAIR)
        self.loop = ServerLoop(self.node, Setup())
        self.loop.links.on_liveliness("sim", True)
        self.k = 0
        self.seq = 0

    def tick(self, n: int = 1, states: bool = True, pause_s: float = 0.0) -> None:
        for _ in range(n):
            time.sleep(pause_s)
            self.k += 1
            if states:
                for r in (1, 2):
                    self.loop.links.on_state(robot_state(r, self.k, 0.0, 1.25), time.monotonic())
            self.loop.tick()
            assert self.loop.outbox.flush()

    def _next(self) -> dict:
        self.seq += 1
        return {"seq": self.seq, "stamp_s": time.time(), "operator": "peer"}

    def goal(self, velocity=WALK) -> None:
        self.loop.inbox.on_goal(schemas.Goal(velocity=velocity, **self._next()))

    def estop(self, engage: bool) -> None:
        self.loop.inbox.on_estop(schemas.EStop(engage=engage, **self._next()))

    def mark(self) -> int:
        return len(self.node.sent)

    def com_since(self, mark: int) -> list[schemas.RobotCommand]:
        return [m for k, m in self.node.sent[mark:]
                if k == topics.cmd_key(PAIR, 1) and m.mode == "com"]

    def last_diag(self) -> schemas.Diag:
        return [m for k, m in self.node.sent if k == topics.diag_key(PAIR)][-1]


def walking(commands: list[schemas.RobotCommand]) -> bool:
    """Whether any of robot 1's com commands plans a step (these robot states are not a
    plant: where the pair stands is checked over the live processes, test_server_e2e)."""
    return any(c.footsteps for c in commands)


def running_and_walking() -> Rig:
    rig = Rig()
    rig.goal()
    rig.tick(60)
    assert rig.loop.state == "RUNNING", rig.loop.message
    assert walking(rig.com_since(0))
    return rig


def stop_by(rig: Rig, how: str) -> None:
    if how == "estop":
        rig.estop(True)
        rig.tick()
        assert rig.loop.state == "ESTOP"
    else:                                   # both robots' states go stale: the pair halts
        time.sleep(0.25)
        rig.tick(states=False)
        assert rig.loop.state == "HALTED", rig.loop.message


@pytest.mark.parametrize("how", ["estop", "halt"])
def test_a_goal_sent_while_stopped_is_refused_and_the_resume_leaves_the_pair_standing(how):
    rig = running_and_walking()
    stop_by(rig, how)
    rig.goal()                              # e.g. an operator pressing Forward while latched
    rig.tick(12, pause_s=0.01)              # > IDLE_DIAG_PERIOD_S: a Diag while stopped
    diag = rig.last_diag()
    assert diag.last_command.startswith("refused velocity"), diag.last_command
    assert "release" in diag.last_command
    assert rig.loop.ctrl.command == type(rig.loop.ctrl.command)()     # a StopCommand
    rig.estop(False)
    mark = rig.mark()
    rig.tick(240)                           # 4 s after the release
    assert rig.loop.state == "RUNNING", rig.loop.message
    after = rig.com_since(mark)
    assert len(after) > 200 and not walking(after)
    assert rig.last_diag().goal_velocity is None and not rig.last_diag().walking
    rig.goal()                              # a command given after the release walks
    mark = rig.mark()
    rig.tick(60)
    assert walking(rig.com_since(mark))


def test_a_goal_and_the_release_taken_in_one_tick_keep_their_order():
    """A goal sent while latched and the release right after it reach the loop in the same
    tick: the goal came first, so it is refused; a goal after the release in the same tick
    is taken."""
    rig = running_and_walking()
    stop_by(rig, "estop")
    rig.goal()
    rig.estop(False)
    mark = rig.mark()
    rig.tick(120)
    assert rig.loop.state == "RUNNING", rig.loop.message
    assert not walking(rig.com_since(mark))
    rig.estop(True)
    rig.tick()
    rig.estop(False)
    rig.goal()
    mark = rig.mark()
    rig.tick(90)
    assert rig.loop.state == "RUNNING", rig.loop.message
    assert walking(rig.com_since(mark))
