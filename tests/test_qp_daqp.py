"""DAQP centred on the closed form (controller/qp_daqp.py, its kernel controller/qp_kernels.py):
the centred bounds are the bounds minus the closed form's own predicted outputs, the kernel's
feasibility answer is the bound check's, and a solved tick's X_{k+1} and lazy horizon are the
rollout of its jerks."""

import dataclasses

import numpy as np
import pytest
from test_mpc import bench_spec, constrained_ticks

from controller.model import AXES
from controller.qp_daqp import DaqpAxisQp


@pytest.mark.parametrize("drop", [None, "zmp_min_m", "zmp_max_m"])
def test_centred_bounds_are_the_bounds_minus_the_closed_forms_outputs(drop):
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec, every=7)       # x infeasible unconstrained, y not
    checked = {True: 0, False: 0}
    for state, refs, _ in ticks:
        for ax in AXES:
            c = ctrl.axes[ax]
            qp = c.qp
            assert isinstance(qp, DaqpAxisQp)
            ref = refs[ax] if drop is None else dataclasses.replace(refs[ax], **{drop: None})
            z = np.concatenate((state[ax], ref.zmp_ref_m.reshape(-1)))
            com, zmp = c._free_trajectories(z)
            rel = com[:, 1] - com[:, 0] - c._dist
            feasible = qp.centre(z, ref)
            assert feasible == qp.feasible_outputs(zmp, rel, ref)
            checked[feasible] += 1
            n, margin, p = c.n, spec.mpc.zmp_margin_m, spec.mpc
            lo, hi = qp._lo, qp._hi
            if ref.zmp_min_m is None:
                assert np.all(lo[:2 * n] <= -1e29)
            else:
                np.testing.assert_allclose(lo[:2 * n], (ref.zmp_min_m + margin - zmp).ravel(),
                                           rtol=0, atol=1e-12)
            if ref.zmp_max_m is None:
                assert np.all(hi[:2 * n] >= 1e29)
            else:
                np.testing.assert_allclose(hi[:2 * n], (ref.zmp_max_m - margin - zmp).ravel(),
                                           rtol=0, atol=1e-12)
            if ax == "x":
                np.testing.assert_allclose(lo[2 * n:3 * n], p.rel_disp_min_m - rel,
                                           rtol=0, atol=1e-12)
                np.testing.assert_allclose(hi[2 * n:3 * n], p.rel_disp_max_m - rel,
                                           rtol=0, atol=1e-12)
    assert checked[True] and checked[False]        # both answers occur on the walk


def test_a_solved_tick_is_the_rollout_of_its_jerks():
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec, every=11)
    solved = 0
    for state, refs, res in ticks:
        plan = res.axes["x"]
        if plan.status != "solved":
            continue
        solved += 1
        c = ctrl.axes["x"]
        z = np.concatenate((state["x"], refs["x"].zmp_ref_m.reshape(-1)))
        c.qp.centre(z, refs["x"])
        sol = c.qp.solve(z)
        # re-solved from another working set: the same optimum to DAQP's accuracy (~1e-10 m on
        # the first Δx_c, T³/6 · u0) — the bench's target is 1e-2 m/s³
        np.testing.assert_allclose(sol.u[:2], plan.jerk_m_s3, rtol=0, atol=1e-4)
        xs = c.cond.rollout(state["x"], sol.u)
        again = c._plan(state["x"], sol.u, None, sol.status, 0, 0.0, None, 0, 0)
        np.testing.assert_allclose(again.next_state, xs[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(again.predicted_com_m, xs[:, [0, 3]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(again.predicted_zmp_m, xs @ c.model.c.T + c.model.offset,
                                   rtol=0, atol=1e-12)
    assert solved >= 10
