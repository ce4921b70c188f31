"""`tandem bench mpc`'s accuracy columns: a fast but wrong variant shows up as wrong."""

from server.bench.mpc import Reference, _accuracy, _closed_loop, _run_horizon, _spec, _variants


def test_accuracy_separates_the_constrained_solve_from_the_unconstrained_gain():
    n = 36
    reference = Reference(_spec(0.03, horizon_steps=n))
    variants = _variants(0.03, n)
    scores = {}
    for name in ("daqp", "closed-form"):
        _, _, ticks = _closed_loop(variants[name])
        scores[name] = _accuracy(reference, ticks)
    assert scores["daqp"]["max_bound_violation_m"] <= 1e-6
    assert scores["daqp"]["max_u0_err"] <= 1e-2
    assert scores["daqp"]["reference_infeasible_axis_ticks"] == 0
    # the unconstrained gain breaks the ±3 cm bound by cm and its jerks differ by m/s³
    assert scores["closed-form"]["max_bound_violation_m"] > 1e-2
    assert scores["closed-form"]["max_u0_err"] > 1.0


def test_one_reference_for_every_variant_scores_as_a_fresh_one_per_tick(monkeypatch):
    """The reference keeps one DAQP workspace per axis across ticks and variants (only g and
    the bounds change): each tick's u0*, and whether its QP is infeasible, is what a reference
    built for that tick alone gives, infeasible ticks interleaved with feasible ones, and the
    workspace's proposals certify without quadprog's help."""
    import numpy as np

    from controller import qp_reference
    from controller.model import AXES
    from controller.qp_reference import ReferenceSolver

    def no_quadprog(qp):
        raise AssertionError("the DAQP proposal failed its certificate")

    monkeypatch.setattr(qp_reference, "quadprog_solve", no_quadprog)

    n = 24
    shared = Reference(_spec(0.03, horizon_steps=n))
    variants = _variants(0.03, n)
    walks = [_closed_loop(variants[name])[2][::9] for name in ("closed-form", "daqp")]
    infeasible = feasible = 0
    for pair in zip(*walks):
        for state, refs, _ in pair:
            for ax in AXES:
                u0 = shared.u0(ax, state[ax], refs[ax])
                fresh = ReferenceSolver(shared.ctrl.axes[ax]).u0(state[ax], refs[ax])
                assert (u0 is None) == (fresh is None)
                if u0 is None:
                    infeasible += 1
                else:
                    feasible += 1
                    np.testing.assert_allclose(u0, fresh, rtol=0, atol=1e-9 * np.abs(fresh).max())
    assert infeasible and feasible


def test_the_horizon_run_scores_every_tick_of_every_variant():
    """``_run_horizon`` (what ``--horizon`` runs per N) at a tiny horizon: every variant timed
    and re-solved on all its ticks, the bench's phases timed."""
    v, wall = _run_horizon(0.03, 8, naive_ticks=3)
    assert set(v) == set(_variants(0.03, 8)) | {"naive"}
    for name, s in v.items():
        assert s["accuracy_ticks"] == s["ticks"] > 0, name
    assert v["naive"]["ticks"] == 3
    assert v["daqp"]["max_u0_err"] <= 1e-2 and v["daqp"]["fallbacks"] == 0
    assert v["closed-form"]["reference_infeasible_axis_ticks"] > 0
    assert set(wall) == {"reference_build_s", "walks_s", "accuracy_s", "naive_s"}
    assert all(x > 0 for x in wall.values())
