"""`tandem bench mpc`'s accuracy columns: a fast but wrong variant shows up as wrong."""

from server.bench.mpc import Reference, _accuracy, _closed_loop, _spec, _variants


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
