"""Parameter validation: a bad value raises ValueError naming the field and its range."""

import math

import pytest

from controller.footsteps import GaitParams
from controller.params import MpcParams, PairParams, RobotParams


@pytest.mark.parametrize("cls, field, value", [
    (RobotParams, "mass_kg", -1.0),
    (RobotParams, "mass_kg", math.nan),
    (RobotParams, "com_height_m", 0.0),
    (RobotParams, "stiffness_x_n_per_m", math.inf),
    (PairParams, "load_mass_kg", -0.1),
    (PairParams, "load_share_robot1", 1.5),
    (PairParams, "sample_period_s", 0.0),
    (MpcParams, "r", -1e-6),
    (MpcParams, "q_e", math.nan),
    (MpcParams, "rel_disp_max_m", -0.01),
    (MpcParams, "horizon_steps", 1),
    (MpcParams, "horizon_steps", 72.0),
    (MpcParams, "controller", "pid"),
    (MpcParams, "solver", "quadprog"),
    (MpcParams, "solver", "DAQP"),
    (MpcParams, "daqp_primal_tol_m", 0.0),
    (GaitParams, "step_length_m", 0.5),
    (GaitParams, "zmp_style", "wavy"),
])
def test_invalid_field_raises_naming_it(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_bool_is_not_a_number():
    with pytest.raises(ValueError, match="mass_kg"):
        RobotParams(mass_kg=True)


def test_defaults_are_the_papers_section_8_1_values():
    pair = PairParams()
    assert (pair.robot1.mass_kg, pair.robot1.com_height_m) == (5.1, 0.315)
    assert (pair.robot1.hand_ref_x_m, pair.robot2.hand_ref_x_m) == (0.1, -0.1)
    assert pair.load_mass_kg == 1.0 and pair.distance_m == 0.2
    assert pair.k_eq_n_per_m() == pytest.approx(50.0)
    assert pair.sample_period_s == pytest.approx(1 / 60)
    mpc = MpcParams()
    assert (mpc.horizon_steps, mpc.q_e, mpc.r, mpc.q_x) == (72, 1.0, 1e-6, 0.0)


def test_with_k_eq_sets_both_stiffnesses():
    pair = PairParams().with_k_eq(75.0)
    assert pair.robot1.stiffness_x_n_per_m == pair.robot2.stiffness_x_n_per_m == 150.0
    assert pair.k_eq_n_per_m() == pytest.approx(75.0)
    with pytest.raises(ValueError, match="k_eq"):
        PairParams().with_k_eq(-3.0)
