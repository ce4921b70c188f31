"""A goal the closure could not bring within its tolerances is reported missed, not reached:
by the controller and the Diag (the console's banner: tests/test_watch.py), and as the goal
suite's ``ended_by`` (its ``reached``: the run ended standing at the goal, its centre and yaw
targets judging the error), a goal closed on the measured pose (server/pair/goal_closing.py)."""

from __future__ import annotations

import dataclasses
import math

from controller.goal_closure import GoalClosureParams
from server.runs.goal_suite import Goal, run_goal, select_goals
from server.runs.pair_loop import scenario_setup

SHORT = Goal("forward-10cm", ((0.0, (0.10, 0.0, 0.0)),))
TURN = select_goals("turn-left-90")[0]     # its soles' creep leaves a fraction of a mm


def _run(closure: GoalClosureParams, goal: Goal = SHORT) -> dict:
    setup = dataclasses.replace(scenario_setup("sim"), goal_closure=closure)
    return run_goal(goal, "sim", setup)


def test_a_goal_within_the_tolerances_is_reached() -> None:
    r = _run(GoalClosureParams())
    assert r["reached"] and r["ended_by"] == "reached", r["ended_by"]
    assert r["goal_missed_by"] is None


def test_a_goal_out_of_corrections_is_missed_with_its_error() -> None:
    """No correction allowed and the tightest tolerances (0.1 mm, 0.1 mrad), which a quarter
    turn does not meet: the closure ends on the first measurement and says by how much."""
    r = _run(GoalClosureParams(tolerance_m=1e-4, tolerance_rad=1e-4, max_corrections=0), TURN)
    assert r["ended_by"] == "missed", r["ended_by"]     # the suite's targets judge the error
    err_m, err_rad = r["goal_missed_by"]
    assert math.isfinite(err_m) and math.isfinite(err_rad)
    assert err_m > 1e-4 or err_rad > 1e-4
    assert err_m < 0.05 and err_rad < 0.1          # a miss of the tight tolerance, not a wreck
    assert r["goal_corrections"] == 0
