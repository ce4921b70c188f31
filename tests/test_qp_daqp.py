"""DAQP centred on the closed form (controller/qp_daqp.py, its kernel controller/qp_kernels.py):
the centred bounds are the bounds minus the closed form's own predicted outputs, the kernel's
feasibility answer is the bound check's, and a solved tick's X_{k+1} and lazy horizon are the
rollout of its jerks."""

import dataclasses

import numpy as np
import pytest
from test_mpc import bench_spec, constrained_ticks

from controller import scenarios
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


def test_the_relaxation_without_zmp_rows_is_the_full_qps_optimum():
    """x axis: DAQP first solves without the ZMP rows and keeps that answer only when it meets
    them too. On the bench walk it always does, and equals the full QP's answer; after a 10 cm
    slip with both bounds on it does not, the full QP is solved, and the ZMPs stay inside."""
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec, every=13)
    qp = ctrl.axes["x"].qp
    assert qp._relaxed is not None
    for state, refs, res in ticks:
        z = np.concatenate((state["x"], refs["x"].zmp_ref_m.reshape(-1)))
        qp.centre(z, refs["x"])
        relaxed = qp.solve(z)
        qp._zmp_binding = True                 # the full QP, as after a tick a ZMP row bound
        full = qp.solve(z)
        np.testing.assert_allclose(relaxed.u, full.u, rtol=0, atol=1e-6)
        assert relaxed.active_zmp == full.active_zmp == 0

    slip = scenarios.apply_overrides(scenarios.scenario("slip"), {
        "constrain_zmp": "true", "constrain_rel_disp": "true", "rel_disp_min_m": "-0.03",
        "rel_disp_max_m": "0.03", "slip_m": "0.1", "time_limit_s": "1.0"})
    full_solves = []
    original = DaqpAxisQp._zmp_rows_hold

    def counted(self, x):
        held = original(self, x)
        full_solves.append(not held)
        return held

    DaqpAxisQp._zmp_rows_hold = counted
    try:
        res = scenarios.run(slip)
    finally:
        DaqpAxisQp._zmp_rows_hold = original
    assert any(full_solves)                    # the relaxation broke a ZMP bound at least once
    assert res.metrics["fallbacks"] == 0
    track = scenarios.reference_track(slip).shifted(1, slip.slip_m, int(2.0 * 60) + 72)
    z = res.zmp_m[1:]
    assert np.all(z >= track.zmp_min_m[1:] - 1e-4) and np.all(z <= track.zmp_max_m[1:] + 1e-4)
