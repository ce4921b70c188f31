"""Fig. 15's compliant arms as the server runs them: one robot's hand displacement from its
reported shoulder angles and hand force (:func:`controller.compliance.arm_compliance_step`)."""

from __future__ import annotations

from controller.compliance import (
    ArmComplianceInputs,
    ArmComplianceParams,
    ArmComplianceState,
    arm_compliance_step,
)
from controller.frozen import frozen_from
from robots.nao_joints import L_SHOULDER_PITCH, R_SHOULDER_PITCH
from robots.wire import schemas


def hand_displacement(arm: ArmComplianceState, st: schemas.RobotState | None,
                      params: ArmComplianceParams, dt_s: float
                      ) -> tuple[ArmComplianceState, float]:
    """One tick of Fig. 15 for one robot: (its new arm state, hand displacement (m)); the arm
    as it was and 0 without a state or with a non-finite one."""
    if st is None:
        return arm, 0.0
    q_sh = 0.5 * (st.joint_pos_rad[L_SHOULDER_PITCH] + st.joint_pos_rad[R_SHOULDER_PITCH])
    if st.joint_target_rad is not None:
        # Fig. 15's e is the shoulder motors' own error q_d − q: the robot's arm IK
        # is not this loop's arm model, so read it off the robot's own target
        q_d = 0.5 * (st.joint_target_rad[L_SHOULDER_PITCH] + st.joint_target_rad[R_SHOULDER_PITCH])
        q_sh = arm.shoulder_cmd_rad - (q_d - q_sh)
    f_x = st.hand_force_n[0] if st.hand_force_n is not None else 0.0
    inputs = frozen_from(ArmComplianceInputs, {"shoulder_pitch_meas_rad": q_sh, "force_x_n": f_x,
                                               "shoulder_error_ref_rad": 0.0})
    try:
        new, out = arm_compliance_step(arm, inputs, params, dt_s)
    except ValueError:
        return arm, 0.0
    return new, out.hand_disp_m
