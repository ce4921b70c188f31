"""DAQP centred on the closed form (controller/qp_daqp.py, its kernel controller/qp_kernels.py):
the centred bounds are the bounds minus the closed form's own predicted outputs, the kernel's
feasibility answer is the bound check's, and a solved tick's X_{k+1} and lazy horizon are the
rollout of its jerks."""

import dataclasses

import numpy as np
import pytest
from test_mpc import bench_spec, constrained_ticks

from controller.model import AXES
from controller.qp import bound_violation_m
from controller.qp_daqp import DaqpAxisQp
from controller.qp_kernels import corrected_jerks
from controller.qp_reference import ReferenceSolver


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
    reference = ReferenceSolver(ctrl.axes["x"])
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
        rel = again.predicted_com_m[:, 1] - again.predicted_com_m[:, 0] - c._dist
        assert bound_violation_m(again.predicted_zmp_m, rel, refs["x"], spec.mpc) <= 1e-8
        np.testing.assert_allclose(sol.u[:2], reference.u0(state["x"], refs["x"]), rtol=0,
                                   atol=1e-3)
    assert solved >= 10


def test_corrected_jerks_kernel_equals_numpy(rng):
    nz, nb, nu, nzv = 6, 9, 8, 5
    u_z, z, u_c = rng.normal(size=(nu, nzv)), rng.normal(size=nzv), rng.normal(size=nu)
    x = rng.normal(size=nu + 2)
    lam = np.zeros(nb + 2)
    lam[[1, 4, 7, 10]] = [0.3, -1e-12, 2.0, 5.0]          # two ZMP rows, one eq. 20, one slack
    u = np.empty(nu)
    n_zmp, n_rel, finite = corrected_jerks(np.ascontiguousarray(u_z.T), z, u_c, x, 60.0, lam,
                                           nz, nb, u)
    np.testing.assert_allclose(u, u_z @ z + u_c + 60.0 * x[:nu], rtol=1e-12, atol=1e-12)
    assert (n_zmp, n_rel, finite) == (2, 1, True)
    x[3] = np.nan
    assert not corrected_jerks(np.ascontiguousarray(u_z.T), z, u_c, x, 60.0, lam, nz, nb, u)[2]
