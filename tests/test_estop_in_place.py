"""An e-stop stops the simulated robots where they stand, and a restart does not move them:
the kinematic robot side holds its CoM in its own odometry (the world less its slips, the
frame its commands are in) and re-anchors that odometry on the first CoM reference of a com
walk, as the robot side's walker does on a real NAO (``robots.com_reference.anchor_feet``).
Before, a stop held the odometry CoM at the world's value: after a slip the e-stop moved the
robot by the slip (2 cm across), the restart's frame observer took that back as a slip, and
after five rounds of walk, slip, e-stop and release robot 2 stood 40 cm aside and fell."""

from __future__ import annotations

import math
import time

import numpy as np
from test_restart_distance import STOP, _walk_then_stop
from test_restart_heading import WALK

from robots.wire import schemas
from server.pair.controller import PairController
from server.pair.outputs import make_command
from server.runs.pair_loop import OFFLINE_VALIDITY_S, drive_pair, scenario_setup
from server.runs.plants import make_plant

ROUNDS = 6


def _estop_release(p, ctrl: PairController, base_seq: int) -> int:
    """E-stop both robot sides until SAFE, release, restart the controller standing and re-arm
    (as the live server's release does); returns the last command seq."""
    for engage, cycles in ((True, 120), (False, 6)):
        for b in p.bridges:
            b.estop(schemas.EStop(seq=base_seq + int(not engage), stamp_s=time.time(),
                                  operator="test", engage=engage, reason="test"))
        for _ in range(cycles):
            p.step()
    ctrl.restart_standing(0.0, p.states())
    ctrl.set_command(STOP)
    for r in (1, 2):
        p.command(r, make_command(r, base_seq + 10 + r, "hold", validity_s=OFFLINE_VALIDITY_S))
    p.step()
    return base_seq + 12


def test_rounds_of_slip_estop_release_leave_the_pair_standing_in_line():
    plant = "sim"
    setup = scenario_setup(plant)
    p = make_plant(plant, setup, (0.0, 0.0))
    ctrl = PairController(setup)
    seq = None
    for k in range(ROUNDS):
        # stand, walk 3 s, stop, robot 2 slips 2 cm across at 7 s, stand; walk again at 17 s
        # and e-stop mid-walk (0.3-1.4 s into it)
        walk_s = 0.3 + (0.37 * k) % 1.1
        events = _walk_then_stop(2.0, 5.0)
        run = drive_pair(p, ctrl, int((17.0 + walk_s) / p.period_s),
                         lambda t, c: WALK if 17.0 <= t < 17.0 + p.period_s else events(t, c),
                         armed_seq=seq, slip=(int(7.0 / p.period_s), 2, 0.02, "across"))
        assert run.ended_by == "duration", (k, run.ended_by, run.error)
        assert not p.truth().fell, k
        standing = (run.t_s > 12.0) & (run.t_s < 17.0)
        assert max(abs(v) for v in run.lateral_true_m[standing]) <= 0.002, k   # back in line
        before = p.truth().com_m[:, :2].copy()
        seq = _estop_release(p, ctrl, 10**6 * (k + 1))
        moved = [math.dist(a, b) for a, b in zip(before, p.truth().com_m[:, :2])]
        assert max(moved) <= 0.005, (k, moved)             # the stop and restart: in place


def _hold_pose(p) -> tuple[np.ndarray, float, float]:
    """What a stop must hold: both CoMs' x, y, the table's height and Δ (eq. 9; m)."""
    tr = p.truth()
    return tr.com_m[:, :2].copy(), float(tr.object_in_world[2, 3]), tr.rel_disp_m


def test_an_estop_mid_walk_in_physics_holds_the_table_and_the_pair_where_they_are():
    """In the physics the arms carry the table's weight: a stop whose arms let it sink (targets
    following their measured angles) dropped it 30 mm and pulled the robots 10 mm towards each
    other, and the pair fell in the second or third walk after a release. Each walk restarted
    from a stance left mid-step is as even as one from standing."""
    plant = "mujoco"
    setup = scenario_setup(plant)
    p = make_plant(plant, setup, (0.0, 0.0))
    ctrl = PairController(setup)
    seq = None
    for k, walk_s in enumerate((1.6, 2.3, 1.9)):
        run = drive_pair(p, ctrl, int(walk_s / p.period_s), _walk_then_stop(0.5, math.inf),
                         armed_seq=seq)
        assert run.ended_by == "duration", (k, run.ended_by, run.error)
        # as even as a walk from standing (2.5 mm): a restart from a stance left mid-step
        # took 8-10 mm
        walked = max(abs(v) for v in run.rel_disp_true_m)
        assert walked <= 0.005, (k, walked)
        com, table_z, delta = _hold_pose(p)
        seq = _estop_release(p, ctrl, 10**6 * (k + 1))
        com_after, table_z_after, delta_after = _hold_pose(p)
        assert table_z_after >= table_z - 0.003, (k, table_z, table_z_after)   # not sunk
        moved = np.linalg.norm(com_after - com, axis=1)    # the walk's momentum, the sway
        assert moved.max() <= 0.005, (k, moved)
        assert abs(delta_after - delta) <= 0.005, (k, delta, delta_after)   # sinking: 10 mm
    run = drive_pair(p, ctrl, int(8.0 / p.period_s), _walk_then_stop(0.5, 3.0), armed_seq=seq)
    assert run.ended_by == "duration" and not p.truth().fell, (run.ended_by, run.error)
    assert max(abs(v) for v in run.rel_disp_true_m) <= 0.01
    assert abs(run.rel_disp_true_m[-1]) <= 0.003, run.rel_disp_true_m[-1]
