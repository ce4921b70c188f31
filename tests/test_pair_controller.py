"""The server's per-tick algorithm without I/O: walking, re-planning, reference reuse."""

import numpy as np

from controller import planner as lp
from server.pair.controller import PairController
from server.pair.setup import Setup


def walk(ctrl: PairController, ticks: int, command) -> list:
    ctrl.set_command(command)
    outs = []
    for k in range(ticks):
        out = ctrl.tick(k / 60, 1 / 60, (None, None))
        assert out.ok, out.error
        outs.append(out)
    return outs


def test_reused_references_equal_fresh_sampling():
    cached, fresh = PairController(Setup()), PairController(Setup())
    fresh.references.reuse_ticks = 0                         # resample every tick
    a = walk(cached, 400, lp.VelocityCommand(0.03))
    b = walk(fresh, 400, lp.VelocityCommand(0.03))
    for oa, ob in zip(a, b):
        for i in (0, 1):
            np.testing.assert_allclose(oa.robots[i].com_pos_m, ob.robots[i].com_pos_m, atol=1e-12)
            np.testing.assert_allclose(oa.diag_robots[i].zmp_ref_m, ob.diag_robots[i].zmp_ref_m,
                                       atol=1e-12)


def test_velocity_command_walks_both_robots_in_sync():
    ctrl = PairController(Setup())
    outs = walk(ctrl, 600, lp.VelocityCommand(0.03))
    x = np.array([[o.robots[i].com_pos_m[0] for i in (0, 1)] for o in outs])
    advanced = x[-1] - x[0]
    assert 0.2 < advanced[0] < 0.35 and abs(advanced[0] - advanced[1]) < 1e-6
    assert max(abs(o.rel_disp_m) for o in outs) < 1e-6


def test_each_tick_reports_its_stage_costs():
    """Diag's stage costs (estimation, plan, MPC, compliance) come from the tick itself."""
    outs = walk(PairController(Setup()), 5, lp.VelocityCommand(0.03))
    for o in outs:
        assert set(o.stage_s) == {"estimation", "plan", "mpc", "compliance"}
        assert all(v >= 0.0 for v in o.stage_s.values())
