"""Coupled ZMP model (eq. 2–14) against first principles and the paper's printed matrices."""

import numpy as np
import pytest

from controller.model import coupled_zmp_model, triple_integrator, zmp_first_principles
from controller.params import PairParams, RobotParams

ASYMMETRIC = PairParams(
    robot1=RobotParams(mass_kg=4.6, com_height_m=0.29, hand_ref_x_m=0.12, hand_ref_y_m=0.01,
                       stiffness_x_n_per_m=70.0, stiffness_y_n_per_m=40.0),
    robot2=RobotParams(mass_kg=5.7, com_height_m=0.33, hand_ref_x_m=-0.09, hand_ref_y_m=-0.02,
                       stiffness_x_n_per_m=180.0, stiffness_y_n_per_m=90.0),
    load_mass_kg=1.8, load_share_robot1=0.35, distance_m=0.45, distance_y_m=0.03)


@pytest.mark.parametrize("pair", [PairParams(), ASYMMETRIC], ids=["paper", "asymmetric"])
@pytest.mark.parametrize("axis", ["x", "y"])
def test_model_matches_first_principles(pair, axis, rng):
    model = coupled_zmp_model(pair, axis)
    for _ in range(200):
        state = rng.normal(scale=[0.5, 0.3, 2.0, 0.5, 0.3, 2.0])
        np.testing.assert_allclose(model.zmp(state), zmp_first_principles(pair, state, axis),
                                   rtol=0, atol=1e-12)


def test_x_axis_is_the_papers_eq14_and_eq10():
    """C and the eq. 10 offsets transcribed from the paper (m0/2 per robot)."""
    pair = PairParams(robot1=RobotParams(mass_kg=5.3, com_height_m=0.30, hand_ref_x_m=0.11,
                                         stiffness_x_n_per_m=90.0),
                      robot2=RobotParams(mass_kg=4.9, com_height_m=0.32, hand_ref_x_m=-0.08,
                                         stiffness_x_n_per_m=130.0),
                      load_mass_kg=1.4, distance_m=0.3)
    g, m0, L = 9.81, 1.4, 0.3
    k1, k2 = 90.0, 130.0
    keq = k1 * k2 / (k1 + k2)
    mc1, mc2, z1, z2 = 5.3, 4.9, 0.30, 0.32
    mh1, mh2 = mc1 + m0 / 2, mc2 + m0 / 2
    a1 = keq / mh1 * (m0 / (2 * k1) + z1 / g)
    a2 = keq / mh2 * (m0 / (2 * k2) + z2 / g)
    c_printed = np.array([  # eq. 14 as printed (6×2); the model's C is its transpose
        [1 - a1, a2],
        [0, 0],
        [-z1 / (mh1 * g) * (mc1 + (1 - keq / k1) * m0 / 2), -(1 - keq / k1) * m0 * z2 / (2 * mh2 * g)],
        [a1, 1 - a2],
        [0, 0],
        [-m0 * z1 * keq / (2 * mh1 * g * k1), -z2 / (mh2 * g) * (mc2 + keq / k1 * m0 / 2)],
    ])
    model = coupled_zmp_model(pair, "x")
    np.testing.assert_allclose(model.c, c_printed.T, rtol=1e-14, atol=1e-15)
    # eq. 10: p̃ = p + a1 L − m0 x1h/(2 M̂1) for robot 1 and p − a2 L − m0 x2h/(2 M̂2) for robot 2.
    offset = np.array([m0 * 0.11 / (2 * mh1) - a1 * L, m0 * -0.08 / (2 * mh2) + a2 * L])
    np.testing.assert_allclose(model.offset, offset, rtol=1e-14)
    assert model.k_eq_n_per_m == pytest.approx(keq)


def test_triple_integrator_integrates_constant_jerk():
    t = 1 / 60
    a, b = triple_integrator(t)
    x = np.array([0.1, 0.2, 0.3, -0.1, 0.0, 1.0])
    u = np.array([2.0, -3.0])
    x1 = a @ x + b @ u
    for base, jerk in ((0, 2.0), (3, -3.0)):
        p, v, acc = x[base:base + 3]
        assert x1[base] == pytest.approx(p + v * t + acc * t ** 2 / 2 + jerk * t ** 3 / 6)
        assert x1[base + 1] == pytest.approx(v + acc * t + jerk * t ** 2 / 2)
        assert x1[base + 2] == pytest.approx(acc + jerk * t)


def test_static_pair_at_rest_has_zmp_at_com_plus_load_shift():
    pair = PairParams()
    model = coupled_zmp_model(pair, "x")
    p = model.zmp(np.array([0.0, 0, 0, pair.distance_m, 0, 0]))
    mh = pair.m_hat_kg(0)
    np.testing.assert_allclose(p, [0.5 * 0.1 / mh, pair.distance_m - 0.5 * 0.1 / mh], atol=1e-15)
