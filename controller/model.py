r"""Coupled ZMP model of two humanoids carrying one object (eq. 2–14), on both horizontal axes.

State per axis (eq. 12): X = [c1, ċ1, c̈1, c2, ċ2, c̈2] (CoM position, velocity, acceleration
of robots 1 and 2 along that axis, m, m/s, m/s²); input u = [c⃛1, c⃛2], the CoM jerks (m/s³).
A and B are the triple integrators of eq. 13 (B holds T³/6, T²/2, T). The output is the
shifted ZMP p̃ = C X of eq. 10–11, and the physical ZMP is p = C X + offset. Eq. 14 is printed
transposed: here C is 2×6, row i giving robot i.

x axis (sagittal, the paper's §5). With Δ = x_c2 − x_c1 − L, F = K_eq Δ (eq. 6), the carried
mass m_i of robot i (m0/2 for a centred load), M̂_i = M_ci + m_i (eq. 4) and
a_i = (K_eq/M̂_i)(m_i/K_i + z_ci/g), eq. 8–9 read

    p_1 = (1 − a_1) x_c1 + a_1 x_c2 − z_c1 (M_c1 + (1 − K_eq/K_1) m_1) ẍ_c1 /(M̂_1 g)
          − z_c1 m_1 (K_eq/K_1) ẍ_c2 /(M̂_1 g) + m_1 x_1^{h,ref}/M̂_1 − a_1 L
    p_2 = a_2 x_c1 + (1 − a_2) x_c2 − z_c2 (M_c2 + (K_eq/K_1) m_2) ẍ_c2 /(M̂_2 g)
          − z_c2 m_2 (1 − K_eq/K_1) ẍ_c1 /(M̂_2 g) + m_2 x_2^{h,ref}/M̂_2 + a_2 L

so offset_i = m_i x_i^{h,ref}/M̂_i ∓ a_i L (eq. 10). With m_1 = m_2 = m0/2 this is the paper's
C entry for entry.

y axis (lateral), derived the same way from the y row of eq. A.7,

    p_y = y_c + (M_c z_c / f_n) ÿ_c − (z_c / f_n) F_y + τ_x^{ext} / f_n,   f_n = −M̂ g (eq. 4).

The arms are compliant laterally too (eq. 1 with stiffness K_i^y), so the object couples the two
robots through Keq^y = K_1^y K_2^y /(K_1^y + K_2^y) acting on Δ_y = y_c2 − y_c1 − L_y, where
L_y is robot 2's reference lateral offset (0 for robots facing each other squarely). As on x:
F_y1 = −m_1 ÿ_0 + Keq^y Δ_y, F_y2 = −m_2 ÿ_0 − Keq^y Δ_y, with the object at
y_0 = y_c1 + y_1^{h,ref} + Δ_y Keq^y/K_1^y. The carried weight −m_i g n acting at the hands
r = (x^h, y^h, z^h) relative to the CoM gives τ^{ext} = r × (−m_i g n) = (−m_i g y^h, m_i g x^h, 0):
the y component is eq. 5, the x component enters A.7 with a + sign, so τ_x/f_n = m_i y_i^h /M̂_i,
the same form as on x. The hands sit at y_1^h = y_1^{h,ref} + Δ_y Keq^y/K_1^y and
y_2^h = y_2^{h,ref} − Δ_y Keq^y/K_2^y. Substituting gives exactly the x-axis equations with
(K^y, y^{h,ref}, L_y) in place of (K, x^{h,ref}, L): one builder serves both axes. Lateral ZMP
references come from the pace gait, where the feet on the same side of the object step together,
so both robots sway in phase and the lateral spring is barely loaded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.params import PairParams

AXES = ("x", "y")
NX = 6  # state size per axis
NU = 2  # input size per axis


@dataclass(frozen=True)
class AxisModel:
    """LTI model of one axis: X⁺ = A X + B u, p = C X + offset (eq. 11–14)."""

    axis: str
    a: np.ndarray        # (6, 6)
    b: np.ndarray        # (6, 2)
    c: np.ndarray        # (2, 6)
    offset: np.ndarray   # (2,) physical ZMP = C X + offset (eq. 10)
    distance_m: float    # L (or L_y) on this axis
    k_eq_n_per_m: float

    def zmp(self, state: np.ndarray) -> np.ndarray:
        """Physical ZMP of both robots (m) for a state (6,) or a batch (..., 6)."""
        return np.asarray(state) @ self.c.T + self.offset

    def rel_disp(self, state: np.ndarray) -> np.ndarray:
        """Δ = c2 − c1 − L (m): the spring elongation that eq. 19–20 penalise and bound."""
        s = np.asarray(state)
        return s[..., 3] - s[..., 0] - self.distance_m


def triple_integrator(t: float) -> tuple[np.ndarray, np.ndarray]:
    """A and B of eq. 13 for one robot pair on one axis, sampling period ``t`` (s)."""
    a1 = np.array([[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b1 = np.array([[t ** 3 / 6.0], [t * t / 2.0], [t]])
    a = np.zeros((NX, NX))
    b = np.zeros((NX, NU))
    a[:3, :3] = a1
    a[3:, 3:] = a1
    b[:3, :1] = b1
    b[3:, 1:] = b1
    return a, b


def _axis_terms(pair: PairParams, axis: str) -> tuple[float, float, float, float, float]:
    if axis not in AXES:
        raise ValueError(f"axis must be one of {AXES}; got {axis!r}")
    if axis == "x":
        k1, k2 = pair.robot1.stiffness_x_n_per_m, pair.robot2.stiffness_x_n_per_m
        h1, h2 = pair.robot1.hand_ref_x_m, pair.robot2.hand_ref_x_m
        dist = pair.distance_m
    else:
        k1, k2 = pair.robot1.stiffness_y_n_per_m, pair.robot2.stiffness_y_n_per_m
        h1, h2 = pair.robot1.hand_ref_y_m, pair.robot2.hand_ref_y_m
        dist = pair.distance_y_m
    return k1, k2, h1, h2, dist


def coupled_zmp_model(pair: PairParams, axis: str = "x") -> AxisModel:
    """Build A, B, C and the eq. 10 offsets for ``axis`` ('x' or 'y')."""
    k1, k2, h1, h2, dist = _axis_terms(pair, axis)
    g = pair.gravity_m_s2
    k_eq = k1 * k2 / (k1 + k2)
    r1, r2 = pair.robots
    m1, m2 = pair.carried_mass_kg(0), pair.carried_mass_kg(1)
    mh1, mh2 = pair.m_hat_kg(0), pair.m_hat_kg(1)
    z1, z2 = r1.com_height_m, r2.com_height_m
    a1 = k_eq / mh1 * (m1 / k1 + z1 / g)
    a2 = k_eq / mh2 * (m2 / k2 + z2 / g)
    w = k_eq / k1  # share of the spring elongation taken by robot 1's arm (x_0 of eq. 6)
    c = np.array([
        [1.0 - a1, 0.0, -z1 / (mh1 * g) * (r1.mass_kg + (1.0 - w) * m1),
         a1, 0.0, -m1 * z1 * w / (mh1 * g)],
        [a2, 0.0, -(1.0 - w) * m2 * z2 / (mh2 * g),
         1.0 - a2, 0.0, -z2 / (mh2 * g) * (r2.mass_kg + w * m2)],
    ])
    offset = np.array([m1 * h1 / mh1 - a1 * dist, m2 * h2 / mh2 + a2 * dist])
    a, b = triple_integrator(pair.sample_period_s)
    return AxisModel(axis=axis, a=a, b=b, c=c, offset=offset, distance_m=dist,
                     k_eq_n_per_m=k_eq)


def zmp_first_principles(pair: PairParams, state: np.ndarray, axis: str = "x") -> np.ndarray:
    """Both robots' ZMP from eq. 2 with the forces and moments of eq. 3–7, term by term.

    Independent of :func:`coupled_zmp_model` (no matrix C): it computes the spring force,
    the hands' and the object's motion, the external forces and moments on each CoM, and the
    normal force, then applies eq. 2 (A.7 for y). Used to check ``C X + offset``.
    """
    k1, k2, h1, h2, dist = _axis_terms(pair, axis)
    g = pair.gravity_m_s2
    s = np.asarray(state, dtype=float)
    c1, _, acc1, c2, _, acc2 = s
    k_eq = k1 * k2 / (k1 + k2)
    delta = c2 - c1 - dist
    spring_force = k_eq * delta                       # F_c of eq. 6, pulls robot 1 toward 2
    hand1 = h1 + spring_force / k1                    # robot 1's hands w.r.t. its CoM
    hand2 = h2 - spring_force / k2                    # robot 2's hands w.r.t. its CoM
    # The object rides on robot 1's hands: x0 = c1 + hand1 (+ const), so ẍ0 is:
    acc0 = acc1 + (acc2 - acc1) * k_eq / k1
    out = np.empty(2)
    for i, (c_i, acc_i, hand_i, sign) in enumerate(((c1, acc1, hand1, 1.0),
                                                     (c2, acc2, hand2, -1.0))):
        robot = pair.robots[i]
        m_i = pair.carried_mass_kg(i)
        f_ext_h = -m_i * acc0 + sign * spring_force    # F_x (F_y) on the CoM, eq. 6
        f_ext_z = -m_i * g                             # F_z: the carried weight
        f_n = -robot.mass_kg * g - robot.mass_kg * 0.0 + f_ext_z   # eq. 3, z̈_c = 0
        # Moment of the carried weight (0, 0, −m_i g) applied at the hands, about the CoM.
        # x axis: τ_y = m_i g x^h enters eq. 2 with −1/f_n; y axis: τ_x = −m_i g y^h enters
        # eq. A.7 with +1/f_n. Both give the same contribution.
        if axis == "x":
            tau = m_i * g * hand_i
            moment_term = -tau / f_n
        else:
            tau = -m_i * g * hand_i
            moment_term = tau / f_n
        z_c = robot.com_height_m
        out[i] = (c_i + robot.mass_kg * z_c / f_n * acc_i - z_c / f_n * f_ext_h + moment_term)
    return out
