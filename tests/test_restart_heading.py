"""A pair that has turned, been e-stopped and released walks on along its new heading: each
robot side's walker anchors its feet on the heading the server's plan stands the robot at
(``ComRef.heading_rad``), not on its configured one (0 for robot 1, π for robot 2). Before,
after a 45° turn the restarted walker of robot 2 put its feet 45° off the plan's, its IK failed
and it fell in MuJoCo within 4 s of walking on. The lockstep plants run the real robot sides
(bridges and walkers) and the server's PairController, as the live processes do."""

from __future__ import annotations

import math
import time

import pytest

from controller import planner as lp
from robots.wire import schemas
from server.pair.controller import PairController
from server.pair.outputs import make_command
from server.runs.pair_loop import OFFLINE_VALIDITY_S, drive_pair, scenario_setup
from server.runs.plants import make_plant
from server.runs.run_trace import object_pose

TURN_RAD = 0.25 * math.pi
WALK = lp.VelocityCommand(0.05, 0.0, 0.0)


def _at(t0_s: float, command):
    sent = []

    def schedule(t_s: float, _ctrl):
        if not sent and t_s >= t0_s:
            sent.append(command)
            return command
        return None
    return schedule


def _estop_and_release(p, ctrl: PairController) -> int:
    """Both robot sides e-stopped until SAFE, released, the controller restarted standing and
    the robot sides re-armed, as the live server's release does; the last command seq."""
    for engage, cycles in ((True, 120), (False, 6)):
        for b in p.bridges:
            b.estop(schemas.EStop(seq=1 + int(not engage), stamp_s=time.time(), operator="test",
                                  engage=engage, reason="test"))
        for _ in range(cycles):
            p.step()
        if engage:
            assert [str(b.state) for b in p.bridges] == ["SAFE", "SAFE"]
    ctrl.restart_standing(0.0, p.states())
    seq = 10_000
    for r in (1, 2):
        p.command(r, make_command(r, seq + r, "hold", validity_s=OFFLINE_VALIDITY_S))
    p.step()
    return seq + 2


@pytest.mark.parametrize("plant", ["sim", "mujoco"])
def test_turn_estop_release_walks_on_along_the_new_heading(plant):
    setup = scenario_setup(plant)
    p = make_plant(plant, setup, (0.0, 0.0))
    ctrl = PairController(setup)
    x, y, yaw = setup.start_pose
    turn = drive_pair(p, ctrl, int(60 / p.period_s), _at(1.0, lp.GoalCommand(x, y, yaw + TURN_RAD)),
                      lambda *_: ctrl.goal_reached or ctrl.goal_missed_by is not None)
    assert turn.ended_by == "observe", (turn.ended_by, turn.error)
    seq = _estop_and_release(p, ctrl)
    before, ik_before = object_pose(p.truth()), p.metrics()["ik_failures"]
    walk = drive_pair(p, ctrl, int(7 / p.period_s), _at(1.0, WALK), armed_seq=seq)
    after = object_pose(p.truth())
    assert walk.ended_by == "duration", (walk.ended_by, walk.error)
    assert not p.truth().fell
    assert p.metrics()["ik_failures"] == ik_before
    dx, dy = after[0] - before[0], after[1] - before[1]
    assert math.hypot(dx, dy) > 0.15, (dx, dy)              # it walked on …
    off = math.remainder(math.atan2(dy, dx) - before[2], 2 * math.pi)
    assert abs(off) < 0.25, off                               # … along the turned heading
