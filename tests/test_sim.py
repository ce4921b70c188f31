"""Kinematic simulator: tracking, springs, eq. 2 truth, sensors, disturbances, monitors, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.footsteps import GaitParams, plan_pace_walk
from controller.model import coupled_zmp_model
from robots.sim import DisturbanceParams, SimPair, SimParams
from robots.sim_body import BodyCommand
from robots.sim_estimation import RelativePoseEstimator
from robots.sim_physics import series_springs, signed_distance
from robots.sim_sensors import ENCODER_COUNT_RAD


@pytest.fixture(scope="module")
def params() -> SimParams:
    return SimParams()


def _offset(p: SimParams) -> float:
    return p.rest_distance_m - p.pair.distance_m


def test_lag_tracking_converges(params: SimParams) -> None:
    sim = SimPair(params)
    sim.apply_command(0, BodyCommand(com_pos_m=np.array([0.01, 0.0])))
    n_tau = int(round(params.lag_s / sim.period_s * 3))      # ~3 τ
    for _ in range(n_tau):
        sim.step()
    x = sim.state().robots[0].com_pos_m[0]
    expected = 0.01 * (1.0 - math.exp(-n_tau * sim.period_s / params.lag_s))
    assert x == pytest.approx(expected, rel=1e-9)
    for _ in range(60):
        sim.step()
    assert abs(sim.state().robots[0].com_pos_m[0] - 0.01) < 1e-6


def test_interaction_force_is_k_eq_times_offset(params: SimParams) -> None:
    sim = SimPair(params)
    sim.slip(1, 0.012)
    sim.step()
    s = sim.state()
    k_eq = params.pair.k_eq_n_per_m("x")
    assert s.rel_disp_m[0] == pytest.approx(0.012, abs=1e-12)
    assert s.spring_force_n[0] == pytest.approx(k_eq * 0.012, rel=1e-12)
    assert s.robots[0].hand_force_true_n[0] == pytest.approx(k_eq * 0.012, rel=1e-12)


def test_rigid_beyond_operational_space() -> None:
    spr = series_springs(0.08, 100.0, 100.0, 0.025, 5000.0)
    assert abs(spr.disp_m[0]) == pytest.approx(0.025 + (spr.force_n - 2.5) / 5000.0)
    assert spr.force_n > 100.0 * 0.025          # stiffer than K_eq Δ = 4 N would give
    assert spr.disp_m[0] - spr.disp_m[1] == pytest.approx(0.08)


@pytest.mark.parametrize("delta_m", [-0.02, 0.0, 0.015])
def test_true_zmp_equals_model_in_static_case(params: SimParams, delta_m: float) -> None:
    sim = SimPair(params)
    sim.slip(1, delta_m, 0.004)
    sim.step()
    pair = params.pair
    x = np.array([0.0, 0, 0, pair.distance_m + delta_m, 0, 0])
    y = np.array([0.0, 0, 0, pair.distance_y_m + 0.004, 0, 0])
    zx = coupled_zmp_model(pair, "x").zmp(x) + np.array([0.0, _offset(params)])
    zy = coupled_zmp_model(pair, "y").zmp(y)
    s = sim.state()
    for i in (0, 1):
        np.testing.assert_allclose(s.robots[i].zmp_true_m, [zx[i], zy[i]], atol=1e-12)


def test_encoders_are_quantized(params: SimParams) -> None:
    sim = SimPair(params)
    sim.step()
    r = sim.state().robots[0]
    counts = r.joint_angles_meas_rad / ENCODER_COUNT_RAD
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.abs(r.joint_angles_meas_rad - r.joint_angles_rad).max() <= ENCODER_COUNT_RAD / 2 + 1e-12
    assert np.abs(r.joint_angles_meas_rad - r.joint_angles_rad).max() > 0.0


def test_slip_moves_robot_and_estimator_sees_it(params: SimParams) -> None:
    sim = SimPair(params)
    est = RelativePoseEstimator(params.pair.object_length_m, params.pair.object_width_m,
                                params.grip_span_m)
    before = est.estimate(sim.measured_joints(0), sim.measured_joints(1)).com_offset_m
    feet_before = sim.state().robots[1].feet_in_world[:, 0, 3]
    sim.slip(1, 0.02)
    sim.step()
    s = sim.state()
    after = est.estimate(sim.measured_joints(0), sim.measured_joints(1)).com_offset_m
    np.testing.assert_allclose(s.robots[1].feet_in_world[:, 0, 3], feet_before + 0.02)
    assert s.robots[1].com_pos_m[0] == pytest.approx(params.rest_distance_m + 0.02)
    true_offset = s.robots[1].com_pos_m[:2] - s.robots[0].com_pos_m[:2]
    assert np.abs(after[:2] - true_offset).max() < 0.002
    assert after[0] - before[0] == pytest.approx(0.02, abs=0.002)
    checked = est.estimate(sim.measured_joints(0), sim.measured_joints(1), checked=True)
    np.testing.assert_allclose(checked.com_offset_m, after, atol=1e-12)


def test_the_compiled_estimate_is_the_checked_one_over_random_arm_postures(params: SimParams) -> None:
    """The tick's one compiled call (fk_kernels.relative_com_offset) gives what the validated
    eq. 21–22 functions give, pose and CoM offset, over 50 random postures of both robots."""
    sim = SimPair(params)
    est = RelativePoseEstimator(params.pair.object_length_m, params.pair.object_width_m,
                                params.grip_span_m)
    rng = np.random.default_rng(7)
    q0 = [sim.measured_joints(0), sim.measured_joints(1)]
    for _ in range(50):
        q1, q2 = (q + rng.uniform(-0.05, 0.05, q.shape) for q in q0)
        fast, checked = est.estimate(q1, q2), est.estimate(q1, q2, checked=True)
        np.testing.assert_allclose(fast.com_offset_m, checked.com_offset_m, atol=1e-12)
        np.testing.assert_allclose(fast.t_r1_r2, checked.t_r1_r2, atol=1e-12)
    with pytest.raises(ValueError, match="25 joint angles"):
        est.estimate(q0[0][:24], q0[1])


def test_landing_error_accumulates_as_staircase(params: SimParams) -> None:
    gait = GaitParams(single_support_s=0.2, initial_hold_s=0.1, final_hold_s=0.1)
    sim = SimPair(params.replace(disturbances=DisturbanceParams(step_error_m=(0.0, 0.004))))
    z = sim.state()
    zmp0 = ((z.robots[0].zmp_true_m[0], 0.0), (z.robots[1].zmp_true_m[0], 0.0))
    plan = plan_pace_walk(gait, zmp0, ([0.04] * 4, [0.04] * 4))
    steps = tuple(f for f in plan.footsteps if f.robot == 1)
    sim.apply_command(1, BodyCommand(footsteps=steps))
    offsets, times = [], []
    while sim.t_s < plan.duration_s:
        sim.step()
        offsets.append(sim.state().robots[1].world_offset_m[0])
        times.append(sim.t_s)
    offsets = np.array(offsets)
    jumps = np.flatnonzero(np.diff(offsets) > 1e-9)
    assert len(jumps) == len(steps)                      # one stair per landing
    np.testing.assert_allclose(np.diff(offsets)[jumps], 0.004, atol=1e-12)
    assert offsets[-1] == pytest.approx(0.004 * len(steps))
    lands = sorted(f.land_s for f in steps)
    for j, t_land in zip(jumps, lands):
        assert abs(times[j + 1] - t_land) <= sim.period_s + 1e-9
    assert sim.state().robots[0].world_offset_m[0] == 0.0


def test_resent_swing_does_not_restart_it(params: SimParams) -> None:
    """A command re-sending a step whose swing has begun (its lift time jittered past the
    simulator's clock) leaves the foot on its way: height keeps rising, no second lift."""
    gait = GaitParams(single_support_s=0.4, initial_hold_s=0.1, final_hold_s=0.1)
    sim = SimPair(params)
    z = sim.state()
    zmp0 = ((z.robots[0].zmp_true_m[0], 0.0), (z.robots[1].zmp_true_m[0], 0.0))
    first = next(f for f in plan_pace_walk(gait, zmp0, ([0.04] * 2, [0.04] * 2)).footsteps
                 if f.robot == 0)
    sim.apply_command(0, BodyCommand(footsteps=(first,)))
    side = 0 if first.side == "left" else 1
    while sim.t_s < first.lift_s + 0.1:
        sim.step()
    up = sim.state().robots[0].feet_in_world[side][2, 3]
    assert up > 0.005
    late = dataclasses.replace(first, lift_s=sim.t_s + 0.01, land_s=sim.t_s + 0.41)
    sim.apply_command(0, BodyCommand(footsteps=(late,)))
    sim.step()
    sim.step()
    assert sim.state().robots[0].feet_in_world[side][2, 3] > up - 1e-9


def test_dropped_commands_hold_the_last(params: SimParams) -> None:
    sim = SimPair(params)
    assert sim.apply_command(0, BodyCommand(com_pos_m=np.array([0.005, 0.0])))
    sim.drop_commands(0, 3)
    for _ in range(3):
        assert not sim.apply_command(0, BodyCommand(com_pos_m=np.array([0.03, 0.0])))
    for _ in range(60):
        sim.step()
    s = sim.state().robots[0]
    assert s.com_pos_m[0] == pytest.approx(0.005, abs=1e-6)
    assert s.commands_dropped == 3


def test_latency_delays_commands(params: SimParams) -> None:
    sim = SimPair(params.replace(disturbances=DisturbanceParams(latency_ticks=3)))
    sim.apply_command(0, BodyCommand(com_pos_m=np.array([0.01, 0.0])))
    for _ in range(3):
        sim.step()
        assert sim.state().robots[0].com_pos_m[0] == 0.0
    sim.step()
    assert sim.state().robots[0].com_pos_m[0] > 0.0


def test_zmp_outside_longer_than_fall_time_would_have_fallen(params: SimParams) -> None:
    sim = SimPair(params.replace(lag_s=0.0))
    sim.apply_command(0, BodyCommand(com_pos_m=np.array([0.2, 0.0])))
    sim.step()
    m = sim.state().robots[0].monitor
    assert m.zmp_margin_m < 0.0 and not m.would_have_fallen
    while sim.t_s < params.monitors.fall_time_s - 1e-9:
        sim.step()
        assert not sim.state().would_have_fallen
    sim.step()
    sim.step()
    s = sim.state()
    assert s.would_have_fallen and s.robots[0].monitor.would_have_fallen
    assert s.robots[0].monitor.arm_at_limit and s.robots[0].monitor.arm_limit_ticks > 0
    assert s.falls_simulated is False


def test_signed_distance() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert signed_distance(square, np.array([0.5, 0.2])) == pytest.approx(0.2)
    assert signed_distance(square, np.array([2.0, 0.5])) == pytest.approx(-1.0)
    assert signed_distance(square, np.array([2.0, 2.0])) == pytest.approx(-math.sqrt(2))


@pytest.mark.parametrize("cmd", [
    BodyCommand(com_pos_m=np.array([np.nan, 0.0])),
    BodyCommand(com_vel_m_s=np.array([0.0, np.inf])),
    BodyCommand(hand_offset_m=np.array([0.0, 0.0])),
    BodyCommand(joint_targets_rad={"NoSuchJoint": 0.0}),
    BodyCommand(joint_targets_rad={"LKneePitch": 0.3}),
    BodyCommand(joint_targets_rad={"HeadYaw": float("nan")}),
])
def test_bad_command_raises_and_changes_nothing(params: SimParams, cmd: BodyCommand) -> None:
    sim = SimPair(params)
    before = sim.state()
    with pytest.raises(ValueError):
        sim.apply_command(0, cmd)
    sim.step()
    ref = SimPair(params)
    ref.step()
    after, expected = sim.state(), ref.state()
    np.testing.assert_array_equal(after.robots[0].joint_angles_rad,
                                  expected.robots[0].joint_angles_rad)
    np.testing.assert_array_equal(after.robots[0].com_pos_m, before.robots[0].com_pos_m)


def test_out_of_limits_and_out_of_reach_are_clamped_and_reported(params: SimParams) -> None:
    sim = SimPair(params)
    sim.apply_command(0, BodyCommand(joint_targets_rad={"HeadYaw": 9.0}))
    assert sim.last_clamped == ("HeadYaw",)
    sim.apply_command(1, BodyCommand(com_pos_m=np.array([5.0, 3.0])))
    for _ in range(5):
        sim.step()
    s = sim.state()
    assert s.robots[0].joint_angles_rad[0] == pytest.approx(2.0857, abs=1e-3)
    assert np.all(np.isfinite(s.robots[1].joint_angles_rad))
    assert s.robots[1].ik_failures > 0 and not s.robots[1].ik_reachable
    assert "unreachable" in s.robots[1].ik_message


def test_a_command_without_acceleration_moves_the_true_zmp_by_the_commanded_acceleration(
        params: SimParams) -> None:
    """A robot side passes a NAO's CoM interface, position and velocity: the body takes the
    commanded velocity's change over the time between commands as its acceleration, so the
    true ZMP (eq. 2) is the moving robot's, not its CoM's."""
    p = params.replace(lag_s=0.0)
    sim = SimPair(p)
    dt, w, amp = sim.period_s, 2 * math.pi * 1.5, 0.02
    x2 = sim.state().robots[1].com_pos_m[0]
    for k in range(1, 31):
        t = k * dt
        sim.apply_command(0, BodyCommand(com_pos_m=np.array([amp * math.sin(w * t), 0.0]),
                                         com_vel_m_s=np.array([amp * w * math.cos(w * t), 0.0])))
        sim.step()
    acc = amp * w * (math.cos(w * t) - math.cos(w * (t - dt))) / dt
    assert abs(acc) > 1.0             # (z/g)·ẍ: centimetres of ZMP
    x1 = amp * math.sin(w * t)                      # Δ from the springs' rest spacing
    x2_model = x1 + p.pair.distance_m + (x2 - x1 - p.rest_distance_m)
    state = np.array([x1, amp * w * math.cos(w * t), acc, x2_model, 0.0, 0.0])
    zmp = coupled_zmp_model(p.pair, "x").zmp(state)[0]
    assert sim.state().robots[0].zmp_true_m[0] == pytest.approx(zmp, abs=1e-9)
