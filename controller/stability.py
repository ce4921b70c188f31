"""Closed-loop stability of the centralized controller as a function of K_eq and m0 (§6.4).

The unconstrained controller's first input is u_k = −K X_k + (reference terms), so the closed
loop is X_{k+1} = (A − B K) X_k and its poles are eig(A − B K). The reference terms move no pole.

The critical stiffness. The position part of C (eq. 14) is [[1 − a_1, a_1], [a_2, 1 − a_2]]
with a_i = (K_eq/M̂_i)(m_i/K_i + z_ci/g); its determinant 1 − a_1 − a_2 vanishes at

    K_eq* = (1 − Σ_i m_i/(M̂_i ρ_i)) / Σ_i z_ci/(g M̂_i),   ρ_i = K_i/K_eq,

which for equal robots and K_1 = K_2 is K_eq* = M_c g/(2 z_c) ≈ 79.4 N/m for the NAO, whatever
m0. There both ZMPs see only x_c1 + x_c2: a static change of the distance between the robots
costs nothing in eq. 17, the closed loop keeps a pole at z = 1 and the pair drifts apart under
any disturbance. Any Q_d > 0 makes that mode visible again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.model import coupled_zmp_model
from controller.mpc import AxisController
from controller.params import MpcParams, PairParams

STABLE_MARGIN = 1e-6        # |λ| below 1 − this counts as asymptotically stable
CRITICAL_BAND = 0.995       # |λ| at or above this is flagged as close to instability


@dataclass(frozen=True)
class StabilityReport:
    """Dominant closed-loop pole on the x axis for one parameter set."""

    k_eq_n_per_m: float
    k_eq_critical_n_per_m: float | None
    dominant_pole: complex
    magnitude: float
    stable: bool           # |λ| < 1 (asymptotically stable)
    near_critical: bool    # |λ| ≥ CRITICAL_BAND: slow, oscillatory or marginal

    @property
    def ok(self) -> bool:
        return self.stable and not self.near_critical


def closed_loop_poles(pair: PairParams, params: MpcParams, axis: str = "x",
                      controller: AxisController | None = None) -> np.ndarray:
    """eig(A − B K) of ``axis``; ``controller``: that axis's controller for (``pair``,
    ``params``) when one is built already (K does not depend on the bounds), else one is built
    without them."""
    if controller is None:
        controller = AxisController(coupled_zmp_model(pair, axis),
                                    params.replace(constrain_zmp=False, constrain_rel_disp=False))
    model = controller.model
    return np.linalg.eigvals(model.a - model.b @ controller.feedback_gain())


def critical_k_eq(pair: PairParams, axis: str = "x") -> float | None:
    """K_eq* where det C_pos = 0, keeping the ratio K_1 : K_2 (None if it does not exist)."""
    ks = [r.stiffness_x_n_per_m if axis == "x" else r.stiffness_y_n_per_m for r in pair.robots]
    k_eq = pair.k_eq_n_per_m(axis)
    num, den = 1.0, 0.0
    for i, robot in enumerate(pair.robots):
        rho = ks[i] / k_eq
        mh = pair.m_hat_kg(i)
        num -= pair.carried_mass_kg(i) / (mh * rho)
        den += robot.com_height_m / (pair.gravity_m_s2 * mh)
    value = num / den
    return value if value > 0 else None


def stability_report(pair: PairParams, params: MpcParams,
                     controller: AxisController | None = None) -> StabilityReport:
    """The dominant pole of the x axis (``controller``: its controller, see
    :func:`closed_loop_poles`)."""
    poles = closed_loop_poles(pair, params, "x", controller)
    i = int(np.argmax(np.abs(poles)))
    mag = float(abs(poles[i]))
    return StabilityReport(
        k_eq_n_per_m=pair.k_eq_n_per_m("x"), k_eq_critical_n_per_m=critical_k_eq(pair),
        dominant_pole=complex(poles[i]), magnitude=mag, stable=mag < 1.0 - STABLE_MARGIN,
        near_critical=mag >= CRITICAL_BAND)


def pole_sweep(pair: PairParams, params: MpcParams, k_eq_values: np.ndarray) -> np.ndarray:
    """Dominant pole (complex) for each K_eq, with K_1 = K_2 = 2 K_eq on x."""
    out = np.empty(len(k_eq_values), dtype=complex)
    for j, k_eq in enumerate(k_eq_values):
        poles = closed_loop_poles(pair.with_k_eq(float(k_eq)), params, "x")
        out[j] = poles[int(np.argmax(np.abs(poles)))]
    return out


def unstable_intervals(k_eq_values: np.ndarray, magnitudes: np.ndarray,
                       threshold: float = 1.0 - STABLE_MARGIN) -> list[tuple[float, float]]:
    """Maximal runs of the sampled K_eq grid where |λ| ≥ ``threshold``."""
    runs: list[tuple[float, float]] = []
    start = None
    for j, (k, m) in enumerate(zip(k_eq_values, magnitudes)):
        if m >= threshold and start is None:
            start = float(k)
        if m < threshold and start is not None:
            runs.append((start, float(k_eq_values[j - 1])))
            start = None
    if start is not None:
        runs.append((start, float(k_eq_values[-1])))
    return runs
