"""01 — The coupled ZMP model and one MPC solve.

Builds the robot–object–robot ZMP model of the paper (eq. 2–14) for the default NAO pair,
prints its output matrix C and the equivalent arm stiffness K_eq, then runs the centralized
controller (eq. 15–20) for one tick on a planned walk's ZMP reference: first unconstrained
(the precomputed closed form, no solver call), then with the eq. 20 bound on Δ = x_c2 − x_c1 − L
tight enough to bind, so that DAQP solves the QP.

Everything here is :mod:`controller`: pure computation, no I/O, no clock.

Run it from the repository root::

    .venv/bin/python examples/01_mpc_step.py

It prints a few lines and exits in about a second (after the first numba compilation).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from controller import scenarios
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisReference, CentralizedController


def main() -> None:
    spec = scenarios.scenario("planned-offset")      # the paper's §8.1 values, Fig. 10's walk
    pair = spec.pair
    model = coupled_zmp_model(pair, "x")
    np.set_printoptions(precision=4, suppress=True)
    print(f"x axis: K_eq = {model.k_eq_n_per_m:.1f} N/m, L = {model.distance_m} m")
    print("C (2x6, physical ZMP p = C X + offset, eq. 10 and 14):")
    print(model.c)

    state = scenarios.initial_state(pair)            # both standing, Δ = 0
    track = scenarios.reference_track(spec)          # the walk's ZMP reference, sampled at T
    k = 150                     # the reference window 2.5 s into the walk (from the standing state)
    window = track.window(k, spec.mpc.horizon_steps)
    refs = {ax: AxisReference(*window[ax]) for ax in AXES}

    for label, params in (
            ("unconstrained (closed form)", spec.mpc),
            ("eq. 20 bound |Δ| <= 1 mm", dataclasses.replace(
                spec.mpc, constrain_rel_disp=True, rel_disp_min_m=-0.001, rel_disp_max_m=0.001))):
        ctrl = CentralizedController(pair, params)    # built once per parameter set
        result = ctrl.step(state, refs)               # one tick
        assert result.ok, result.error
        plan = result.axes["x"]
        print(f"\n{label}: solver {params.solver!r}, status {plan.status!r}, "
              f"{plan.iterations} iterations, {plan.active_rel_disp_bounds} active Δ bounds")
        print(f"  applied jerks u0 (m/s^3): {plan.jerk_m_s3}")
        rel = plan.predicted_com_m[:, 1] - plan.predicted_com_m[:, 0] - pair.distance_m
        print(f"  predicted max |Δ| over the {params.horizon_steps}-step horizon: "
              f"{1000 * np.max(np.abs(rel)):.3f} mm")


if __name__ == "__main__":
    main()
