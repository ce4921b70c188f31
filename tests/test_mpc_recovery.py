"""Ticks that fall back to the closed form while eq. 20 binds must not leave the next QPs
infeasible: the bench walk (±3 cm bound binding, ZMP bounds on) with forced fallbacks. With
the bound hard, ten over-budget ticks in a row there put Δx_c where no plan can meet the
bound at k+1, and every later tick fell back (173 of 433)."""

import dataclasses

import numpy as np

from controller import scenarios
from controller.model import AXES
from controller.mpc import AxisReference, CentralizedController
from controller.qp import QpSolution


def bench_spec():
    spec = scenarios.scenario("planned-offset")
    return dataclasses.replace(spec, mpc=spec.mpc.replace(
        q_d=1e-4, constrain_rel_disp=True, rel_disp_min_m=-0.03, rel_disp_max_m=0.03,
        constrain_zmp=True, time_limit_s=1.0))


def walk_with_fallbacks(spec, fail_after_binding_ticks: int, failures: int = 1):
    """The closed-loop walk; the x axis's solver gives no answer ``failures`` times in a row
    from the given tick of those where a bound binds on (as over-budget ticks do)."""
    ctrl = CentralizedController(spec.pair, spec.mpc)
    qp = ctrl.axes["x"].qp
    solve = qp.solve
    binding = [0]

    def failing_once(*args, **kwargs):
        binding[0] += 1
        if fail_after_binding_ticks <= binding[0] < fail_after_binding_ticks + failures:
            qp.reset()
            return QpSolution(None, None, "time limit", 400, 0.004, 0, 0)
        return solve(*args, **kwargs)

    qp.solve = failing_once
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    results = []
    for k in range(track.n_samples - 1):
        w = track.window(k, spec.mpc.horizon_steps)
        res = ctrl.step(state, {ax: AxisReference(*w[ax]) for ax in AXES})
        assert res.ok, res.error
        results.append(res)
        state = {ax: res.axes[ax].next_state for ax in AXES}
    return results


def test_fallbacks_while_the_bound_binds_do_not_cascade():
    spec = bench_spec()
    results = walk_with_fallbacks(spec, fail_after_binding_ticks=150, failures=10)
    fell_back = [k for k, r in enumerate(results) if r.axes["x"].fallback]
    assert len(fell_back) == 10, f"{len(fell_back) - 10} fallbacks after the forced ones"
    after = results[fell_back[-1] + 1:]
    assert all(r.axes["x"].status in ("solved", "closed-form") for r in after)
    # the bound holds again once the state has come back inside it
    rel = np.array([r.axes["x"].next_state[3] - r.axes["x"].next_state[0] for r in after])
    rel -= spec.pair.distance_m
    assert np.all(np.abs(rel[60:]) <= spec.mpc.rel_disp_max_m + 1e-8)


def test_the_softened_bound_is_the_hard_one_when_it_can_be_met():
    """Where the walk can keep eq. 20, the exact penalty changes nothing: no fallback, the
    bound kept to 1e-8 m, and the plan agrees with the unpenalised optimum (the reference)."""
    from controller.qp_reference import ReferenceSolver
    spec = bench_spec()
    results = walk_with_fallbacks(spec, fail_after_binding_ticks=10 ** 9)   # never fails
    ctrl = CentralizedController(spec.pair, spec.mpc)
    reference = ReferenceSolver(ctrl.axes["x"])
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    checked = 0
    for k, res in enumerate(results):
        plan = res.axes["x"]
        assert plan.fallback is None
        rel = plan.predicted_com_m[:, 1] - plan.predicted_com_m[:, 0] - spec.pair.distance_m
        assert np.all(np.abs(rel) <= spec.mpc.rel_disp_max_m + 1e-8)
        if plan.active_rel_disp_bounds and k % 25 == 0:
            w = track.window(k, spec.mpc.horizon_steps)
            u0 = reference.u0(state["x"], AxisReference(*w["x"]))
            np.testing.assert_allclose(plan.jerk_m_s3, u0, atol=1e-2)
            checked += 1
        state = {ax: res.axes[ax].next_state for ax in AXES}
    assert checked >= 5
