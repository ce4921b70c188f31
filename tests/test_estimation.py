"""Mass (eq. 29) and relative-pose (eq. 21–24) estimation, and the SE(3) helpers they use."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.estimation import (
    MassFilterParams,
    MassFilterState,
    grasp_transforms,
    hand_errors,
    hands_midpoint,
    mass_filter_step,
    mass_from_vertical_force,
    object_in_torso,
    relative_pose,
    split_load,
    tare,
)
from controller.params import GRAVITY_M_S2 as G
from controller.se3 import exp_so3, inverse, log_so3, make_transform, midpoint, rot_x, rot_y, rot_z

DT_S = 0.012  # LoLA's 83 Hz
TABLE_LENGTH_M, TABLE_WIDTH_M = 0.60, 0.20


# ---------------------------------------------------------------- SE(3) helpers


def test_exp_log_round_trip_including_near_pi():
    rng = np.random.default_rng(0)
    for angle in (0.0, 1e-9, 0.3, 2.0, math.pi - 1e-6, math.pi):
        axis = rng.normal(size=3)
        w = angle * axis / np.linalg.norm(axis)
        r = exp_so3(w)
        assert r.T @ r == pytest.approx(np.eye(3), abs=1e-12)
        assert exp_so3(log_so3(r)) == pytest.approx(r, abs=1e-9)
        if angle < math.pi - 1e-3:
            assert log_so3(r) == pytest.approx(w, abs=1e-9)


def test_inverse_and_midpoint():
    t = make_transform(rot_z(0.4) @ rot_x(-0.2), [0.1, -0.3, 0.5])
    assert inverse(t) @ t == pytest.approx(np.eye(4), abs=1e-12)
    mid = midpoint(make_transform(rot_z(0.2), [0.0, 0.0, 0.0]),
                   make_transform(rot_z(0.8), [0.2, 0.4, -0.2]))
    assert mid == pytest.approx(make_transform(rot_z(0.5), [0.1, 0.2, -0.1]), abs=1e-12)
    # Non-commuting rotations: the midpoint splits the relative rotation into equal halves.
    r0, r1 = rot_x(0.7), rot_z(1.0) @ rot_y(0.4)
    r_mid = midpoint(make_transform(r0), make_transform(r1))[:3, :3]
    assert r0.T @ r_mid == pytest.approx(r_mid.T @ r1, abs=1e-12)
    assert np.linalg.norm(log_so3(r0.T @ r_mid)) == pytest.approx(
        0.5 * np.linalg.norm(log_so3(r0.T @ r1)), abs=1e-12)
    with pytest.raises(ValueError):
        inverse(np.full((4, 4), np.nan))


# ---------------------------------------------------------------- mass, eq. 29


def filtered_mass(samples_n: np.ndarray, params: MassFilterParams) -> float:
    state, mass = MassFilterState(), 0.0
    for f in samples_n:
        state, mass = mass_filter_step(state, float(f), params, DT_S)
    return mass


def observer(rng, mass_kg: float, n: int, noise_n: float = 1.0, bias_n: float = 0.0):
    """F_z samples (N) of one robot's force observer for a carried mass ``mass_kg``."""
    return mass_kg * G + bias_n + rng.normal(0.0, noise_n, n)


def test_eq29():
    assert mass_from_vertical_force(5.54) == pytest.approx(5.54 / 9.81)
    with pytest.raises(ValueError, match="force_z_n"):
        mass_from_vertical_force(math.nan)


@pytest.mark.parametrize("mode", ["lowpass", "mean"])
def test_centred_mass_within_5_percent_under_noise(mode):
    rng = np.random.default_rng(1)
    m0, n = 1.13, round(10.0 / DT_S)  # the paper's Fig. 17 load, 10 s
    params = MassFilterParams(mode=mode)
    masses = [filtered_mass(observer(rng, m0 / 2, n), params) for _ in range(2)]
    est = split_load(*masses)
    assert est.total_kg == pytest.approx(m0, rel=0.05)
    assert est.share_robot1 == pytest.approx(0.5, abs=0.03)
    # The raw last sample alone is far off: the filter is what makes the test pass.
    raw = split_load(*(mass_from_vertical_force(observer(rng, m0 / 2, 1, 3.0)[0])
                       for _ in range(2)))
    assert raw.total_kg != pytest.approx(est.total_kg, rel=1e-3)


def test_off_centre_share_recovered():
    rng = np.random.default_rng(2)
    m0, share, n = 2.13, 0.7, round(10.0 / DT_S)
    params = MassFilterParams()
    m1 = filtered_mass(observer(rng, share * m0, n), params)
    m2 = filtered_mass(observer(rng, (1 - share) * m0, n), params)
    est = split_load(m1, m2)
    assert est.mass_robot1_kg == pytest.approx(share * m0, rel=0.05)
    assert est.mass_robot2_kg == pytest.approx((1 - share) * m0, rel=0.05)
    assert est.total_kg == pytest.approx(m0, rel=0.05)
    assert est.share_robot1 == pytest.approx(share, abs=0.02)


def test_tare_removes_observer_bias():
    rng = np.random.default_rng(3)
    m0, bias, n = 1.13, 0.46, round(10.0 / DT_S)  # Fig. 17: 6 N read for 5.54 N
    biased = [observer(rng, m0 / 2, n, bias_n=bias) for _ in range(2)]
    unloaded = [observer(rng, 0.0, 200, bias_n=bias) for _ in range(2)]
    naive = split_load(*(filtered_mass(f, MassFilterParams()) for f in biased)).total_kg
    assert naive != pytest.approx(m0, rel=0.05)  # the bias alone costs ≈ 8 %
    tared = split_load(*(filtered_mass(f, MassFilterParams(bias_n=tare(u)))
                         for f, u in zip(biased, unloaded))).total_kg
    assert tared == pytest.approx(m0, rel=0.05)


def test_outlier_clip_rejects_lost_contact_spikes():
    rng = np.random.default_rng(4)
    m0, n = 1.13, round(10.0 / DT_S)
    samples = []
    for _ in range(2):
        f = observer(rng, m0 / 2, n)
        f[rng.random(n) < 0.05] += 40.0  # 5 % of samples: feet lose contact, FSR garbage
        samples.append(f)
    plain = split_load(*(filtered_mass(f, MassFilterParams()) for f in samples)).total_kg
    assert plain != pytest.approx(m0, rel=0.05)
    robust = MassFilterParams(outlier_clip_n=1.5)
    assert split_load(*(filtered_mass(f, robust) for f in samples)).total_kg == \
        pytest.approx(m0, rel=0.05)


def test_mass_filter_validation():
    with pytest.raises(ValueError, match="MassFilterParams.mode"):
        MassFilterParams(mode="kalman")
    with pytest.raises(ValueError, match="MassFilterParams.time_constant_s"):
        MassFilterParams(time_constant_s=0.0)
    with pytest.raises(ValueError, match="force_z_n"):
        mass_filter_step(MassFilterState(), math.nan, MassFilterParams(), DT_S)
    with pytest.raises(ValueError, match="mass_robot1_kg"):
        split_load(math.nan, 0.5)


# ---------------------------------------------------------------- relative pose, eq. 21–24

SHOULDER_IN_TORSO_M = {"l": np.array([0.0, 0.098, 0.100]), "r": np.array([0.0, -0.098, 0.100])}
L1_M, L2_M = 0.105, 0.05595 + 0.05775
ENCODER_STEP_RAD = 2.0 * math.pi / 4096  # 12-bit encoder


def arm_fk(side: str, q: np.ndarray) -> np.ndarray:
    """Test arm: shoulder yaw, shoulder pitch, elbow pitch (pitch positive down), two links."""
    yaw, pitch, elbow = q
    t = make_transform(rot_z(yaw) @ rot_y(pitch), SHOULDER_IN_TORSO_M[side])
    t = t @ make_transform(rot_y(elbow), [L1_M, 0.0, 0.0])
    return t @ make_transform(None, [L2_M, 0.0, 0.0])


def arm_ik(side: str, p_torso_m: np.ndarray) -> np.ndarray:
    d = p_torso_m - SHOULDER_IN_TORSO_M[side]
    yaw = math.atan2(d[1], d[0])
    u, w = math.hypot(d[0], d[1]), -d[2]  # forward and down in the arm's plane
    c2 = (u * u + w * w - L1_M ** 2 - L2_M ** 2) / (2 * L1_M * L2_M)
    assert -1.0 <= c2 <= 1.0, "test configuration out of reach"
    elbow = -math.acos(c2)  # forearm raised back towards level
    pitch = math.atan2(w, u) - math.atan2(L2_M * math.sin(elbow), L1_M + L2_M * math.cos(elbow))
    return np.array([yaw, pitch, elbow])


def quantize(q: np.ndarray) -> np.ndarray:
    return np.round(q / ENCODER_STEP_RAD) * ENCODER_STEP_RAD


def torso_in_object(robot: int, dx: float, dy: float, dz: float, dyaw: float) -> np.ndarray:
    """Torso pose at its end of the table (hands ≈ in the Fig. 15 pose), perturbed."""
    reach = L1_M * math.cos(1.25) + L2_M
    face = 0.0 if robot == 1 else math.pi
    p = rot_z(face) @ np.array([-TABLE_LENGTH_M / 2 - reach + dx, dy,
                                L1_M * math.sin(1.25) - 0.100 + dz])
    return make_transform(rot_z(face + dyaw), p)


def measured_object_pose(t_w_ob, t_w_r, robot, rng_quantize: bool):
    """Hands from arm IK on the true scene; grasp fixed (rigid); FK on encoder readings."""
    t_r_ob = inverse(t_w_r) @ t_w_ob
    hands, grasps = {}, {}
    for side, t_h_ob_nominal in zip("lr", grasp_transforms(TABLE_LENGTH_M, TABLE_WIDTH_M, robot)):
        q_true = arm_ik(side, (t_r_ob @ inverse(t_h_ob_nominal))[:3, 3])
        t_r_h_true = arm_fk(side, q_true)
        grasps[side] = inverse(t_r_h_true) @ t_r_ob  # the actual, rigid T_h_ob (§7)
        hands[side] = arm_fk(side, quantize(q_true) if rng_quantize else q_true)
    return object_in_torso(hands["l"], hands["r"], grasps["l"], grasps["r"]), hands


@pytest.mark.parametrize("quantized", [False, True])
def test_relative_pose_from_arm_kinematics(quantized):
    rng = np.random.default_rng(5)
    worst_m = 0.0
    for _ in range(40):
        t_w_ob = make_transform(rot_z(rng.uniform(-math.pi, math.pi)),
                                [rng.uniform(-2, 2), rng.uniform(-2, 2), 0.3])
        t_w_r = [t_w_ob @ torso_in_object(i, *rng.uniform(-0.02, 0.02, 3),
                                          rng.uniform(-0.15, 0.15)) for i in (1, 2)]
        t_r1_ob, _ = measured_object_pose(t_w_ob, t_w_r[0], 1, quantized)
        t_r2_ob, _ = measured_object_pose(t_w_ob, t_w_r[1], 2, quantized)
        est = relative_pose(t_r1_ob, t_r2_ob)          # eq. 22: robot 2 in robot 1
        truth = inverse(t_w_r[0]) @ t_w_r[1]
        worst_m = max(worst_m, float(np.linalg.norm(est[:3, 3] - truth[:3, 3])))
        assert np.linalg.norm(log_so3(est[:3, :3] @ truth[:3, :3].T)) < 0.01
    assert worst_m < (2e-3 if quantized else 1e-9)  # §7: "within a couple of mm"
    if quantized:
        assert worst_m > 1e-5  # quantization really perturbed the estimate


def test_eq21_midpoint_averages_the_two_hands():
    t_ob = make_transform(rot_z(0.1), [0.45, 0.0, 0.0])
    t_hl_ob, t_hr_ob = grasp_transforms(TABLE_LENGTH_M, TABLE_WIDTH_M, 1)
    t_hl = t_ob @ inverse(t_hl_ob) @ make_transform(rot_z(0.02), [0.0, 0.002, 0.0])
    t_hr = t_ob @ inverse(t_hr_ob) @ make_transform(rot_z(-0.02), [0.0, -0.002, 0.0])
    est = object_in_torso(t_hl, t_hr, t_hl_ob, t_hr_ob)
    expected = midpoint(t_hl @ t_hl_ob, t_hr @ t_hr_ob)
    assert est == pytest.approx(expected, abs=1e-12)
    assert log_so3(est[:3, :3]) == pytest.approx([0.0, 0.0, 0.1], abs=1e-9)


def test_grasp_geometry():
    for robot, face in ((1, 0.0), (2, math.pi)):
        t_hl_ob, t_hr_ob = grasp_transforms(TABLE_LENGTH_M, TABLE_WIDTH_M, robot)
        hl, hr = inverse(t_hl_ob), inverse(t_hr_ob)  # hands in the object frame
        sign = 1.0 if robot == 1 else -1.0
        assert hl[:3, 3] == pytest.approx([-sign * 0.30, sign * 0.10, 0.0], abs=1e-12)
        assert hr[:3, 3] == pytest.approx([-sign * 0.30, -sign * 0.10, 0.0], abs=1e-12)
        assert hl[:3, :3] == pytest.approx(rot_z(face), abs=1e-12)
        mid = hands_midpoint(hl, hr)  # eq. 23 on the object frame
        assert mid[:3, 3] == pytest.approx([-sign * 0.30, 0.0, 0.0], abs=1e-12)
    with pytest.raises(ValueError, match="robot"):
        grasp_transforms(0.6, 0.2, robot=3)


def test_eq24_hand_errors():
    t_ref = make_transform(rot_z(0.3) @ rot_y(0.1), [0.15, 0.0, -0.10])
    r_e, p_e = hand_errors(t_ref, t_ref)
    assert r_e == pytest.approx(np.eye(3), abs=1e-12) and p_e == pytest.approx(np.zeros(3))
    delta_r = exp_so3([0.01, -0.02, 0.03])
    delta_p = np.array([0.004, -0.001, 0.002])
    t_meas = make_transform(delta_r.T @ t_ref[:3, :3], t_ref[:3, 3] - delta_p)
    r_e, p_e = hand_errors(t_ref, t_meas)
    assert log_so3(r_e) == pytest.approx([0.01, -0.02, 0.03], abs=1e-12)
    assert p_e == pytest.approx(delta_p, abs=1e-15)
