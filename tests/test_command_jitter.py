"""Commands that come late, as on a loaded machine or a busy link: a robot side whose com
command is a tick or two late (16–33 ms, under the 50 ms after which it braces) continues the
MPC's motion from the last one, c + ċ τ + c̈ τ²/2 (``robots.com_walker``). Before, it dropped
the acceleration term: at every late tick the CoM target fell behind the MPC's by up to 3 mm,
then jumped, and a quarter turn in MuJoCo fell in 3 of 3 seeded runs (a 0.6 m walk in 1 of 2),
as live turns did on a loaded machine. The lockstep physics runs the real robot sides (bridges,
walkers) and the server's PairController; only the link is simulated."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import planner as lp
from server.pair.controller import PairController
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import make_plant

LATE_PROBABILITY = 0.1        # of a tick's commands being held back
LATE_TICKS = 2                # held back 1 or 2 ticks, the newest then delivered


class LateLink:
    """``plant`` whose commands are held back 1..``max_ticks`` periods at random (seeded), the
    newest per robot delivered then, as Zenoh delivers the latest sample."""

    def __init__(self, plant, seed: int, probability: float, max_ticks: int):
        self.plant, self.rng = plant, np.random.default_rng(seed)
        self.probability, self.max_ticks = probability, max_ticks
        self.pending: dict = {}
        self.hold = 0
        self.late_ticks = 0

    def __getattr__(self, attr: str):
        return getattr(self.plant, attr)

    def command(self, robot: int, cmd) -> None:
        self.pending[robot] = cmd

    def step(self) -> None:
        if self.hold == 0 and self.rng.random() < self.probability:
            self.hold = int(self.rng.integers(1, self.max_ticks + 1))
        if self.hold:
            self.hold -= 1
            self.late_ticks += 1
        else:
            for robot, cmd in self.pending.items():
                self.plant.command(robot, cmd)
            self.pending = {}
        self.plant.step()


@pytest.mark.parametrize("plant,goal,seed", [("mujoco", (0.0, 0.5 * math.pi), 0),
                                             ("mujoco", (0.6, 0.0), 1),
                                             ("sim", (0.0, 0.5 * math.pi), 0)])
def test_a_goal_is_walked_with_commands_late(plant, goal, seed):
    """A quarter turn in place and a 0.6 m walk, one tick in ten late by up to two ticks: no
    fall, no IK failure, and the goal closed (reached or missed by little)."""
    setup = scenario_setup(plant)
    link = LateLink(make_plant(plant, setup, (0.0, 0.0)), seed, LATE_PROBABILITY, LATE_TICKS)
    ctrl = PairController(setup)
    x, y, yaw = setup.start_pose
    target = lp.GoalCommand(x + goal[0], y, yaw + goal[1])
    sent: list = []

    def schedule(t_s: float, _ctrl):
        if not sent and t_s >= 1.0:
            sent.append(target)
            return target
        return None
    run = drive_pair(link, ctrl, int(60.0 / link.period_s), schedule,
                     lambda *_: ctrl.goal_reached or ctrl.goal_missed_by is not None)
    assert link.late_ticks > 50, link.late_ticks          # the link was late, often
    assert run.ended_by == "observe", (run.ended_by, run.error)
    assert not link.truth().fell
    assert link.metrics()["ik_failures"] == 0
    missed = ctrl.goal_missed_by
    assert missed is None or (missed[0] < 0.03 and abs(missed[1]) < 0.05), missed
