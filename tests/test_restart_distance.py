"""A pair stopped mid-step (an e-stop), released and walked on keeps its distance: the first
step from the uneven stance the stop left has its landing clipped, and the planner takes that
lag up over the next steps instead of making it a lasting along-axis offset of one robot.
Before, the clip stayed in the plan: the robots walked and stood on 7–9 mm too close for good
(the FSM's thresholds are ±10 mm, and its step changes are off by default), and a slip of the
standing pair afterwards left the FSM in "too close" with nothing to bring it back. The
lockstep plants run the real robot sides and the server's PairController, as the live
processes do."""

from __future__ import annotations

import math

import pytest
from test_restart_heading import WALK, _estop_and_release

from controller import planner as lp
from server.pair.controller import PairController
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import make_plant

STOP = lp.StopCommand()


def _walk_then_stop(t_walk_s: float, t_stop_s: float):
    """Walk forward from ``t_walk_s``, stop at ``t_stop_s`` (s): the operator's two clicks."""
    def schedule(t_s: float, _ctrl):
        for at, command in ((t_walk_s, WALK), (t_stop_s, STOP)):
            if at <= t_s < at + 1e-6 + 1.0 / 60.0:
                return command
        return None
    return schedule


@pytest.mark.parametrize("plant,estop_s", [("sim", 1.6), ("sim", 2.8), ("mujoco", 1.6)])
def test_a_walk_after_a_stop_mid_step_keeps_the_pair_distance(plant, estop_s):
    setup = scenario_setup(plant)
    p = make_plant(plant, setup, (0.0, 0.0))
    ctrl = PairController(setup)
    first = drive_pair(p, ctrl, int(estop_s / p.period_s), _walk_then_stop(0.5, math.inf))
    assert first.ended_by == "duration", (first.ended_by, first.error)
    seq = _estop_and_release(p, ctrl)
    ctrl.set_command(STOP)                      # as the live server's release does
    run = drive_pair(p, ctrl, int(9.0 / p.period_s), _walk_then_stop(1.0, 4.0), armed_seq=seq)
    assert run.ended_by == "duration", (run.ended_by, run.error)
    assert not p.truth().fell
    walked = run.t_s > 3.0                       # the pair walks: steps after the restart
    assert max(abs(v) for v in run.rel_disp_true_m[walked]) <= 0.02, "arms past their range"
    end = run.t_s > 8.0                          # standing again, 4 s after the stop
    assert max(abs(v) for v in run.rel_disp_true_m[end]) <= 0.003, run.rel_disp_true_m[-1]
    assert set(run.fsm_state[end].tolist()) == {1}, run.fsm_state[-1]
