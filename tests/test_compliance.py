"""Arm compliance: eq. 1 admittance and the Fig. 15 joint-level loop (controller/compliance.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.compliance import (
    FOREARM_HAND_LENGTH_M,
    UPPER_ARM_LENGTH_M,
    ArmComplianceInputs,
    ArmComplianceParams,
    ArmComplianceState,
    ImpedanceParams,
    ImpedanceState,
    arm_compliance_step,
    hand_from_shoulder,
    impedance_step,
)

DT_S = 1.0 / 60.0


def run_impedance(force_n, params: ImpedanceParams, seconds: float, dt_s: float = DT_S):
    state = ImpedanceState.zero(len(np.atleast_1d(force_n)))
    out = None
    for _ in range(round(seconds / dt_s)):
        state, out = impedance_step(state, force_n, params, dt_s)
    return state, out


# ---------------------------------------------------------------- eq. 1


@pytest.mark.parametrize("params", [
    ImpedanceParams(),                                   # second order, critically damped
    ImpedanceParams(inertia_kg=0.0, damping_n_s_per_m=20.0),   # first order
    ImpedanceParams(inertia_kg=0.0, damping_n_s_per_m=0.0),    # static spring
])
def test_constant_force_gives_displacement_f_over_k(params):
    force = 0.6  # N → 12 mm at 50 N/m, inside the ±25 mm operational space
    state, out = run_impedance(force, params, seconds=6.0)
    assert state.displacement_m[0] == pytest.approx(force / params.stiffness_n_per_m, abs=1e-5)
    assert out.hand_target_m[0] == pytest.approx(state.displacement_m[0])
    assert not state.any_at_limit


def test_large_dt_is_stable_and_reaches_same_steady_state():
    params = ImpedanceParams(stiffness_n_per_m=400.0, inertia_kg=0.1, damping_n_s_per_m=1.0)
    state, _ = run_impedance(2.0, params, seconds=20.0, dt_s=0.5)  # plain Euler would diverge
    assert state.displacement_m[0] == pytest.approx(2.0 / 400.0, abs=1e-5)


def test_saturates_at_operational_space_limit_and_flags_it():
    params = ImpedanceParams()
    state, out = run_impedance([5.0, -5.0, 0.3], params, seconds=3.0)  # 0.1 m wanted on x, y
    lim = params.max_displacement_m
    assert state.displacement_m[:2] == pytest.approx((lim, -lim))
    assert state.at_limit == (True, True, False)
    assert out.at_limit == (True, True, False) and state.any_at_limit
    assert state.displacement_m[2] == pytest.approx(0.3 / 50.0, abs=1e-5)
    # Force removed: the hand leaves the limit and returns towards x_r.
    state, _ = impedance_step(state, [0.0, 0.0, 0.0], params, DT_S)
    assert abs(state.displacement_m[0]) < lim and not state.at_limit[0]


def test_hand_reference_is_added():
    _, out = impedance_step(ImpedanceState.zero(2), [0.0, 0.0], ImpedanceParams(), DT_S,
                            hand_ref_m=[0.1, -0.2])
    assert out.hand_target_m == pytest.approx((0.1, -0.2))


@pytest.mark.parametrize("force", [math.nan, math.inf, [0.0, math.nan]])
def test_impedance_rejects_non_finite_force(force):
    with pytest.raises(ValueError, match="force_n"):
        impedance_step(ImpedanceState.zero(2), force, ImpedanceParams(), DT_S)


def test_impedance_params_validated():
    with pytest.raises(ValueError, match=r"ImpedanceParams.stiffness_n_per_m .*\(0, "):
        ImpedanceParams(stiffness_n_per_m=0.0)
    with pytest.raises(ValueError, match="dt_s"):
        impedance_step(ImpedanceState.zero(), 0.0, ImpedanceParams(), 0.0)


# ---------------------------------------------------------------- Fig. 15


def pushed_arm(q_cmd: float, anchor_x_m: float, k_env: float = 200.0, k_motor: float = 4.0):
    """Static plant: a spring anchored at ``anchor_x_m`` pulls the hand; the PD shoulder yields
    q_d − q = L1 sin(q) F_x / K_motor (eq. 28 with τ_ext = −L1 sin(q) F_x). Returns (q, F_x)."""
    q = q_cmd
    for _ in range(60):  # fixed point: converges, the loop gain is ≪ 1
        f_x = k_env * (anchor_x_m - hand_from_shoulder(q)[0])
        q = q_cmd - UPPER_ARM_LENGTH_M * math.sin(q) * f_x / k_motor
    return q, f_x


def test_error_beyond_deadband_moves_hands_to_reduce_it():
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    anchor = params.nominal_hand_x_m - 0.020  # the partner pushes the hands 2 cm back
    q, _ = pushed_arm(state.shoulder_cmd_rad, anchor)
    err0 = state.shoulder_cmd_rad - q
    assert err0 < -params.shoulder_error_deadband_rad  # beyond the deadband, q > q_d
    out = None
    for _ in range(300):
        q, _ = pushed_arm(state.shoulder_cmd_rad, anchor)
        state, out = arm_compliance_step(state, ArmComplianceInputs(q), params, DT_S)
    err = state.shoulder_cmd_rad - pushed_arm(state.shoulder_cmd_rad, anchor)[0]
    assert abs(err) <= params.shoulder_error_deadband_rad + 1e-3
    assert abs(err) < 0.5 * abs(err0)
    assert out.hand_disp_m < -0.003            # the hands yielded backwards (−x)
    assert out.shoulder_pitch_rad > params.nominal_shoulder_pitch_rad
    assert not out.at_limit


def test_inside_deadbands_nothing_moves():
    params = ArmComplianceParams()
    state0 = ArmComplianceState.initial(params)
    state = state0
    q = state0.shoulder_cmd_rad + 0.9 * params.shoulder_error_deadband_rad
    for _ in range(200):
        inputs = ArmComplianceInputs(q, force_x_n=0.9 * params.force_deadband_n)
        state, out = arm_compliance_step(state, inputs, params, DT_S)
    assert state == state0
    assert out.hand_disp_m == 0.0 and out.error_rad == 0.0 and out.feedforward_disp_m == 0.0
    assert out.hand_x_m == pytest.approx(params.nominal_hand_x_m)


def test_error_reference_is_subtracted():
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    sag = 0.05  # at-rest error from the load's weight: q_e = q_e^ref means no force
    inputs = ArmComplianceInputs(state.shoulder_cmd_rad - sag, shoulder_error_ref_rad=sag)
    new, out = arm_compliance_step(state, inputs, params, DT_S)
    assert out.error_rad == 0.0 and new == state


@pytest.mark.parametrize("force_n", [1.2, -1.2])
def test_feedforward_follows_observer_force_with_kp2(force_n):
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    state, out = arm_compliance_step(state, ArmComplianceInputs(state.shoulder_cmd_rad, force_n),
                                     params, DT_S)
    assert out.feedforward_disp_m == pytest.approx(params.kp2_m_per_n * force_n)
    assert out.hand_disp_m == pytest.approx(force_n / 50.0)  # 50 N/m, §8.2.1
    assert out.hand_x_m == pytest.approx(hand_from_shoulder(out.shoulder_pitch_rad)[0])


def test_hands_stay_parallel_to_floor():
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    for force in np.linspace(-2.0, 2.0, 21):
        _, out = arm_compliance_step(state, ArmComplianceInputs(state.shoulder_cmd_rad, force),
                                     params, DT_S)
        theta, bend = out.shoulder_pitch_rad, out.elbow_roll_right_rad
        assert out.elbow_roll_left_rad == -bend
        forearm_pitch = theta - bend  # planar FK, pitch positive down
        assert forearm_pitch == pytest.approx(0.0, abs=1e-12)
        hand = (UPPER_ARM_LENGTH_M * math.cos(theta) + FOREARM_HAND_LENGTH_M * math.cos(theta - bend),
                -UPPER_ARM_LENGTH_M * math.sin(theta) - FOREARM_HAND_LENGTH_M * math.sin(theta - bend))
        assert hand == pytest.approx((out.hand_x_m, out.hand_z_m), abs=1e-12)
        assert 0.03491 <= bend <= 1.54462  # NAO ElbowRoll range


def test_limit_flagged_without_windup():
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    for _ in range(600):  # a large persistent error drives the hands to the limit
        state, out = arm_compliance_step(
            state, ArmComplianceInputs(state.shoulder_cmd_rad + 0.2), params, DT_S)
    assert out.at_limit and out.hand_disp_m == pytest.approx(-params.max_displacement_m)
    # The error reverses: the hands leave the limit at once (the integrator did not wind up).
    state, out = arm_compliance_step(
        state, ArmComplianceInputs(state.shoulder_cmd_rad - 0.2), params, DT_S)
    assert not out.at_limit and out.hand_disp_m > -params.max_displacement_m


def test_a_feedforward_spike_past_the_limit_leaves_the_integrator_where_it_was():
    """A force spike whose feedforward alone passes the limit saturates the hands there; once it
    is gone the hands are back where the integrator had them, not at the other limit."""
    params = ArmComplianceParams()
    state = ArmComplianceState.initial(params)
    spike_n = params.force_deadband_n + 3.0 * params.max_displacement_m / params.kp2_m_per_n
    for _ in range(6):
        state, out = arm_compliance_step(
            state, ArmComplianceInputs(state.shoulder_cmd_rad, spike_n), params, DT_S)
        assert out.at_limit and out.hand_disp_m == pytest.approx(params.max_displacement_m)
    state, out = arm_compliance_step(
        state, ArmComplianceInputs(state.shoulder_cmd_rad, 0.0), params, DT_S)
    assert not out.at_limit and abs(out.hand_disp_m) < 1e-9


@pytest.mark.parametrize("field", ["shoulder_pitch_meas_rad", "force_x_n",
                                   "shoulder_error_ref_rad"])
def test_non_finite_inputs_rejected(field):
    params = ArmComplianceParams()
    values = {"shoulder_pitch_meas_rad": 1.2, "force_x_n": 0.0, "shoulder_error_ref_rad": 0.0}
    values[field] = math.nan
    with pytest.raises(ValueError, match=field):
        arm_compliance_step(ArmComplianceState.initial(params), ArmComplianceInputs(**values),
                            params, DT_S)


def test_arm_params_reject_unreachable_operational_space():
    with pytest.raises(ValueError, match="nominal_shoulder_pitch_rad"):
        ArmComplianceParams(nominal_shoulder_pitch_rad=math.pi / 2)  # beyond |ElbowRoll| limit
    with pytest.raises(ValueError, match="joint-limited range"):
        ArmComplianceParams(nominal_shoulder_pitch_rad=1.5)
    with pytest.raises(ValueError, match=r"ArmComplianceParams.kp1_per_s"):
        ArmComplianceParams(kp1_per_s=-1.0)
