"""Centralized MPC (eq. 15–20): closed form, DAQP and OSQP, Riccati, constraints, bad input."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from controller import scenarios
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisController, AxisReference, CentralizedController
from controller.params import MpcParams, PairParams
from controller.prediction import stage_state_cost
from controller.qp import AxisQp
from controller.qp_reference import ReferenceSolver, kkt_residuals, quadprog_solve
from controller.riccati import dare, lqr_gain, riccati_recursion


def walking_refs(spec, k):
    track = scenarios.reference_track(spec)
    w = track.window(k, spec.mpc.horizon_steps)
    return {ax: AxisReference(*w[ax]) for ax in AXES}


@pytest.mark.parametrize("controller", ["mpc", "mpc-terminal"])
def test_unconstrained_osqp_equals_closed_form(controller, rng):
    """OSQP, started cold, lands on the precomputed unconstrained optimum."""
    pair = PairParams()
    params = MpcParams(controller=controller, q_d=1e-4, q_x=1e-8, eps_abs=1e-12, eps_rel=1e-12,
                       max_iter=50000, time_limit_s=1.0, constrain_rel_disp=True,
                       rel_disp_min_m=-1.0, rel_disp_max_m=1.0, constrain_zmp=True)
    spec = dataclasses.replace(scenarios.scenario("planned-offset"), mpc=params)
    refs = walking_refs(spec, 150)
    model = coupled_zmp_model(pair, "x")
    ctrl = AxisController(model, params)
    wide = AxisReference(refs["x"].zmp_ref_m, refs["x"].zmp_ref_m - 1.0, refs["x"].zmp_ref_m + 1.0)
    state = np.array([0.1, 0.05, 0.2, 0.31, 0.06, -0.1])
    yref = ctrl._stacked_ref(wide.zmp_ref_m)
    x_ss = ctrl._steady_state(yref[-3:])
    u_closed = -(ctrl.k_x @ state + ctrl.k_r @ yref + ctrl.k_s @ x_ss)
    qp = AxisQp(model, params, ctrl.cond.terminal, constrain_rel_disp=True)
    n = params.horizon_steps
    sol = qp.solve(state, yref, x_ss, wide, model.offset, model.distance_m,
                   np.zeros(2 * n), np.zeros((n, 6)))
    assert sol.status == "solved"
    assert sol.active_zmp == 0 and sol.active_rel_disp == 0
    rel = np.linalg.norm(sol.u - u_closed) / np.linalg.norm(u_closed)
    assert rel < 1e-5


def test_finite_horizon_gain_equals_backward_riccati_recursion():
    pair = PairParams()
    params = MpcParams(controller="mpc", q_d=1e-3, q_x=1e-6)
    model = coupled_zmp_model(pair, "x")
    k_mpc = AxisController(model, params).feedback_gain()
    q = stage_state_cost(model, params)
    k_ric = riccati_recursion(model.a, model.b, q, params.r * np.eye(2), params.horizon_steps)[0]
    np.testing.assert_allclose(k_mpc, k_ric, rtol=1e-6, atol=1e-6 * np.abs(k_ric).max())


def test_terminal_cost_mpc_gain_equals_infinite_horizon_lqr():
    pair = PairParams(load_mass_kg=2.0)
    params = MpcParams(controller="mpc-terminal", q_d=1e-4)
    model = coupled_zmp_model(pair, "x")
    k_term = AxisController(model, params).feedback_gain()
    k_lqr = AxisController(model, params.replace(controller="lqr")).feedback_gain()
    np.testing.assert_allclose(k_term, k_lqr, rtol=1e-6, atol=1e-6 * np.abs(k_lqr).max())


def test_dare_matches_scipy():
    model = coupled_zmp_model(PairParams(), "y")
    params = MpcParams(q_d=1e-3)
    q = stage_state_cost(model, params)
    r = params.r * np.eye(2)
    p = dare(model.a, model.b, q, r)
    p_ref = scipy.linalg.solve_discrete_are(model.a, model.b, q, r)
    np.testing.assert_allclose(p, p_ref, rtol=1e-7, atol=1e-9 * np.abs(p_ref).max())
    k = lqr_gain(model.a, model.b, p, r)
    assert np.max(np.abs(np.linalg.eigvals(model.a - model.b @ k))) < 1.0


def test_symmetric_walk_keeps_distance():
    res = scenarios.run(scenarios.scenario("symmetric"))
    assert res.metrics["max_rel_disp_m"] < 1e-6
    assert res.metrics["fallbacks"] == 0
    # and the pair did walk: both CoMs advanced by the planned distance
    assert res.com_m[-1, 0, 0] - res.com_m[0, 0, 0] == pytest.approx(6 * 0.04, abs=2e-3)


def test_rel_disp_bound_eq20_holds_in_closed_loop():
    spec = scenarios.apply_overrides(scenarios.scenario("planned-offset"), {
        "constrain_rel_disp": "true", "rel_disp_min_m": "-0.03", "rel_disp_max_m": "0.03",
        "time_limit_s": "1.0"})
    free = scenarios.run(scenarios.scenario("planned-offset"))
    assert free.metrics["max_rel_disp_m"] > 0.05          # the bound really binds
    res = scenarios.run(spec)
    assert res.metrics["fallbacks"] == 0
    assert res.metrics["max_rel_disp_m"] <= 0.03 + 1e-4


def test_zmp_bounds_hold_in_closed_loop_after_a_slip():
    """A 10 cm slip throws the unconstrained ZMP out of its support polygon; with the
    support-polygon constraints it stays in."""
    spec = scenarios.apply_overrides(scenarios.scenario("slip"),
                                     {"constrain_zmp": "true", "slip_m": "0.1",
                                      "time_limit_s": "1.0"})  # no wall-clock dependence
    res = scenarios.run(spec)
    assert res.metrics["fallbacks"] == 0
    track = scenarios.reference_track(spec).shifted(1, spec.slip_m, int(2.0 * 60) + 72)
    lo, hi = track.zmp_min_m[1:], track.zmp_max_m[1:]
    z = res.zmp_m[1:]
    assert np.all(z >= lo - 1e-4) and np.all(z <= hi + 1e-4)
    free = scenarios.run(dataclasses.replace(spec, mpc=spec.mpc.replace(constrain_zmp=False)))
    zf = free.zmp_m[1:]
    assert np.any(zf < lo - 1e-3) or np.any(zf > hi + 1e-3)   # without bounds it leaves


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_fallback_to_closed_form_is_reported(solver):
    spec = scenarios.apply_overrides(scenarios.scenario("planned-offset"), {
        "constrain_rel_disp": "true", "rel_disp_min_m": "-0.02", "rel_disp_max_m": "0.02",
        "max_iter": "1", "solver": solver})
    res = scenarios.run(spec)
    assert res.metrics["fallbacks"] > 0
    assert np.all(np.isfinite(res.com_m))


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_fallback_reason_in_tick_result(solver):
    """An over-budget solve applies the closed form, and the result names the solver and why."""
    spec = scenarios.scenario("planned-offset")
    params = spec.mpc.replace(constrain_rel_disp=True, rel_disp_min_m=-1e-4,
                              rel_disp_max_m=1e-4, max_iter=1, solver=solver)
    ctrl = CentralizedController(spec.pair, params)
    state = {"x": np.array([0.0, 0.05, 0.0, 0.23, 0.0, 0.0]), "y": np.zeros(6)}
    refs = walking_refs(spec, 100)
    res = ctrl.step(state, refs)
    assert res.ok and res.fallback
    plan = res.axes["x"]
    assert plan.fallback.startswith(solver) and "closed form" in plan.fallback
    ax = ctrl.axes["x"]
    yref = ax._stacked_ref(refs["x"].zmp_ref_m)
    u_closed = ax._closed_form(state["x"], yref, ax._steady_state(yref[-3:]))
    np.testing.assert_array_equal(plan.jerk_m_s3, u_closed[:2])


def test_bad_solver_name_is_a_clear_error():
    with pytest.raises(ValueError, match=r"MpcParams.solver must be one of \('daqp', 'osqp'\)"):
        MpcParams(solver="qpoases")
    assert MpcParams().solver == "daqp"


def bench_spec(**changes):
    """The bench's walk: planned offset, eq. 20 at ±3 cm (binding), ZMP bounds on."""
    spec = scenarios.scenario("planned-offset")
    return dataclasses.replace(spec, mpc=spec.mpc.replace(**{
        "q_d": 1e-4, "constrain_rel_disp": True, "rel_disp_min_m": -0.03, "rel_disp_max_m": 0.03,
        "constrain_zmp": True, "time_limit_s": 1.0, **changes}))


def constrained_ticks(spec, every=1):
    """(state, refs, result) of the walk's ticks where an x bound binds (closed loop)."""
    ctrl = CentralizedController(spec.pair, spec.mpc)
    track = scenarios.reference_track(spec)
    state = scenarios.initial_state(spec.pair)
    out = []
    for k in range(track.n_samples - 1):
        w = track.window(k, spec.mpc.horizon_steps)
        refs = {ax: AxisReference(*w[ax]) for ax in AXES}
        res = ctrl.step(state, refs)
        assert res.ok and not res.fallback
        if res.axes["x"].active_rel_disp_bounds + res.axes["x"].active_zmp_bounds and k % every == 0:
            out.append((state, refs, res))
        state = {ax: res.axes[ax].next_state for ax in AXES}
    return ctrl, out


def test_reference_solve_is_a_certified_optimum():
    """The bench's reference satisfies the KKT conditions and agrees with quadprog."""
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec, every=40)
    ref = ReferenceSolver(ctrl.axes["x"])
    assert len(ticks) >= 5
    for state, refs, _ in ticks:
        qp = ref.qp(state["x"], refs["x"])
        u, mult = ref.solve(qp)
        assert np.any(mult)                                     # a bound binds
        r = kkt_residuals(qp, u, mult)
        assert r["stationarity"] < 1e-9 and r["primal_violation_m"] < 1e-9
        u_qp, _ = quadprog_solve(qp)
        assert np.max(np.abs(u - u_qp)) < 1e-6 * np.max(np.abs(u))


def test_daqp_matches_the_reference_and_tight_osqp_on_constrained_ticks():
    """Where eq. 20 binds, DAQP's first jerk equals the certified optimum to 1e-3 m/s³ and its
    plan keeps every bound to 1e-8 m; OSQP at tight tolerances lands on the same answer."""
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec)
    assert len(ticks) > 200                                     # the bound binds most of the walk
    tight = CentralizedController(spec.pair, spec.mpc.replace(     # polished: ~30 ms a tick
        solver="osqp", eps_abs=1e-7, eps_rel=1e-7, max_iter=100000, polish=True,
        osqp_every_tick=True))
    ref = ReferenceSolver(ctrl.axes["x"])
    l = spec.pair.distance_m
    for i, (state, refs, res) in enumerate(ticks):
        plan = res.axes["x"]
        assert plan.status == "solved" and plan.active_rel_disp_bounds > 0
        u_ref = ref.u0(state["x"], refs["x"])
        assert np.max(np.abs(plan.jerk_m_s3 - u_ref)) < 1e-3
        rel = plan.predicted_com_m[:, 1] - plan.predicted_com_m[:, 0] - l
        assert np.all(np.abs(rel) <= 0.03 + 1e-8)
        if i % 25 == 0:
            tight.reset()
            p_osqp = tight.step(state, refs).axes["x"]
            assert p_osqp.fallback is None and p_osqp.status == "solved"
            assert np.max(np.abs(p_osqp.jerk_m_s3 - u_ref)) < 1e-2


def test_daqp_warm_start_keeps_the_working_set_across_ticks():
    """Kept across ticks, the working set makes DAQP's solves far shorter than cold ones, with
    the same answers."""
    spec = bench_spec()
    ctrl, ticks = constrained_ticks(spec)
    cold = CentralizedController(spec.pair, spec.mpc)
    warm_iters = cold_iters = 0
    for state, refs, res in ticks:
        cold.reset()                                            # empty working set every tick
        cres = cold.step(state, refs)
        cold.axes["x"].qp.reset()
        warm_iters += res.axes["x"].iterations
        cold_iters += cres.axes["x"].iterations
        np.testing.assert_allclose(res.axes["x"].jerk_m_s3, cres.axes["x"].jerk_m_s3,
                                   atol=1e-3)    # they differ by rows within 1e-9 m of a bound
    assert warm_iters < 0.25 * cold_iters


def test_daqp_unconstrained_equals_closed_form(rng):
    """With bounds far away DAQP lands on the precomputed unconstrained optimum."""
    spec = bench_spec(rel_disp_min_m=-1.0, rel_disp_max_m=1.0, osqp_every_tick=True)
    ctrl = CentralizedController(spec.pair, spec.mpc)
    refs = walking_refs(spec, 150)
    wide = {ax: AxisReference(r.zmp_ref_m, r.zmp_ref_m - 1.0, r.zmp_ref_m + 1.0)
            for ax, r in refs.items()}
    state = {"x": np.array([0.1, 0.05, 0.2, 0.31, 0.06, -0.1]), "y": rng.normal(0, 0.02, 6)}
    res = ctrl.step(state, wide)
    for ax in AXES:
        a = ctrl.axes[ax]
        yref = a._stacked_ref(wide[ax].zmp_ref_m)
        u_closed = a._closed_form(state[ax], yref, a._steady_state(yref[-3:]))
        plan = res.axes[ax]
        assert plan.status == "solved" and plan.active_zmp_bounds == plan.active_rel_disp_bounds == 0
        np.testing.assert_allclose(plan.jerk_m_s3, u_closed[:2],
                                   atol=1e-9 * np.max(np.abs(u_closed)))


@pytest.mark.parametrize("bad", ["nan_state", "inf_ref", "shape"])
def test_non_finite_input_gives_error_result_and_no_command(bad):
    spec = scenarios.scenario("symmetric")
    ctrl = CentralizedController(spec.pair, spec.mpc)
    refs = walking_refs(spec, 10)
    state = scenarios.initial_state(spec.pair)
    if bad == "nan_state":
        state["x"] = state["x"].copy()
        state["x"][2] = np.nan
    elif bad == "inf_ref":
        z = refs["y"].zmp_ref_m.copy()
        z[5, 1] = np.inf
        refs["y"] = AxisReference(z)
    else:
        refs["x"] = AxisReference(refs["x"].zmp_ref_m[:10])
    res = ctrl.step(state, refs)
    assert not res.ok and res.error
    assert res.axes == {}


def test_same_inputs_same_outputs():
    spec = scenarios.apply_overrides(scenarios.scenario("slip"), {"constrain_zmp": "true"})
    a, b = scenarios.run(spec), scenarios.run(spec)
    np.testing.assert_array_equal(a.com_m, b.com_m)
    np.testing.assert_array_equal(a.zmp_m, b.zmp_m)


def test_lqr_walks_the_pair_too():
    spec = scenarios.apply_overrides(scenarios.scenario("symmetric"), {"controller": "lqr"})
    res = scenarios.run(spec)
    assert res.metrics["max_rel_disp_m"] < 1e-6
    assert res.metrics["robot1"]["zmp_err_max_m"] < 0.01


def test_predicted_trajectories_are_consistent_with_the_model():
    spec = scenarios.scenario("planned-offset")
    ctrl = CentralizedController(spec.pair, spec.mpc)
    res = ctrl.step(scenarios.initial_state(spec.pair), walking_refs(spec, 0))
    plan = res.axes["x"]
    assert plan.predicted_zmp_m.shape == (72, 2) and plan.predicted_com_m.shape == (72, 2)
    np.testing.assert_allclose(plan.predicted_com_m[0], plan.next_state[[0, 3]])
    np.testing.assert_allclose(plan.predicted_zmp_m[0], ctrl.models["x"].zmp(plan.next_state))


def test_lqr_predicted_trajectory_is_its_own_closed_loop():
    """The LQR's predicted states equal rolling its own policy forward step by step."""
    spec = scenarios.apply_overrides(scenarios.scenario("planned-offset"), {"controller": "lqr"})
    model = coupled_zmp_model(spec.pair, "x")
    ctrl = AxisController(model, spec.mpc)
    track = scenarios.reference_track(spec)
    state = np.array([0.01, 0.02, 0.1, 0.2, 0.03, -0.1])
    k = 100
    plan = ctrl.step(state, AxisReference(track.window(k, 72)["x"][0]))
    x = state
    for j in range(72):
        # the prediction holds the reference after step k+72: mimic that
        idx = np.minimum(np.arange(k + j + 1, k + j + 73), k + 72)
        w = track.zmp_ref_m[np.minimum(idx, track.n_samples - 1), :, 0]
        u = -ctrl.k_fb @ x + ctrl.k_preview @ ctrl._stacked_ref(w)
        x = model.a @ x + model.b @ u
        np.testing.assert_allclose(plan.predicted_com_m[j], x[[0, 3]], atol=1e-9)
