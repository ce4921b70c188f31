"""The pair frame (controller/pair_frame.py): the MPC of a pair along x serves a pair at any
heading, and a turning pair's rest geometry holds over the horizon."""

import math

import numpy as np
import pytest

from controller import planner as lp
from controller import scenarios
from controller.model import AXES
from controller.mpc import AxisReference, CentralizedController
from controller.pair_frame import (
    pair_frame,
    planned_yaw,
    references_to_frame,
    result_to_world,
    state_to_frame,
)
from controller.params import MpcParams


def _rot(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def _rotate_state(state, yaw):
    x, y = _rot(state["x"], state["y"], yaw)
    return {"x": x, "y": y}


def _straight_tick():
    spec = scenarios.scenario("symmetric")
    _, track = scenarios.walk_plan(spec)
    mpc = MpcParams()
    window = track.window(40, mpc.horizon_steps)
    refs = {ax: AxisReference(window[ax][0]) for ax in AXES}
    return spec, mpc, scenarios.initial_state(spec.pair), refs


@pytest.mark.parametrize("yaw", [0.7, -2.5, math.pi])
def test_a_rotated_pair_gets_the_rotated_plan(yaw: float) -> None:
    spec, mpc, state, refs = _straight_tick()
    straight = CentralizedController(spec.pair, mpc).step(state, refs)
    assert straight.ok
    # the same pair and references, turned by yaw about the world's origin
    state_w = _rotate_state(state, yaw)
    rx, ry = _rot(refs["x"].zmp_ref_m, refs["y"].zmp_ref_m, yaw)
    refs_w = {"x": AxisReference(rx), "y": AxisReference(ry)}
    n = mpc.horizon_steps
    centre = 0.5 * np.array([state_w["x"][0] + state_w["x"][3], state_w["y"][0] + state_w["y"][3]])
    frame = pair_frame(yaw, np.full(n, yaw), spec.pair.distance_m, spec.pair.sample_period_s, centre)
    turned = result_to_world(CentralizedController(spec.pair, mpc).step(
        state_to_frame(state_w, frame), references_to_frame(refs_w, frame)), frame)
    assert turned.ok
    want_next = _rotate_state({ax: straight.axes[ax].next_state for ax in AXES}, yaw)
    for ax in AXES:
        np.testing.assert_allclose(turned.axes[ax].next_state, want_next[ax], atol=1e-7)
    cx, cy = _rot(straight.axes["x"].predicted_com_m, straight.axes["y"].predicted_com_m, yaw)
    np.testing.assert_allclose(turned.axes["x"].predicted_com_m, cx, atol=1e-7)
    np.testing.assert_allclose(turned.axes["y"].predicted_com_m, cy, atol=1e-7)


def test_a_turning_pair_is_at_rest_in_its_frame() -> None:
    """Two robots L apart turning rigidly about their centre: in the pair frame robot 2 is
    robot 1 moved by L along x, at every horizon sample and in velocity."""
    L, period, omega, n = 0.8, 1 / 60, 0.3, 72
    centre = np.array([1.0, -2.0])
    yaw = 0.4 + omega * period * np.arange(n + 1)
    u = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    v = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    z1, z2 = centre - 0.5 * L * u, centre + 0.5 * L * u
    refs = {ax: AxisReference(np.stack([z1[1:, a], z2[1:, a]], axis=1)) for a, ax in enumerate(AXES)}
    frame = pair_frame(yaw[0], yaw[1:], L, period, centre)
    local = references_to_frame(refs, frame)
    np.testing.assert_allclose(local["x"].zmp_ref_m[:, 1] - local["x"].zmp_ref_m[:, 0], L, atol=1e-12)
    np.testing.assert_allclose(local["y"].zmp_ref_m[:, 1] - local["y"].zmp_ref_m[:, 0], 0.0, atol=1e-12)
    vel1, vel2 = -0.5 * L * omega * v[0], 0.5 * L * omega * v[0]
    state = {ax: np.array([z1[0, a], vel1[a], 0.0, z2[0, a], vel2[a], 0.0]) for a, ax in enumerate(AXES)}
    s = state_to_frame(state, frame)
    for ax in AXES:                         # robot 2's position less L, velocity equal
        assert s[ax][4] == pytest.approx(s[ax][1], abs=1e-9)
    assert s["x"][3] - s["x"][0] == pytest.approx(L, abs=1e-12)


def test_planned_heading_turns_with_the_feet() -> None:
    params = lp.PlannerParams(distance_m=0.8)
    plan = lp.initial_plan(params, (0.4, 0.0, 0.0))
    plan = lp.replan(plan, 0.0, lp.VelocityCommand(0.02, 0.0, 0.1), params)
    t = np.linspace(0.0, 3.0, 200)
    yaw = planned_yaw(plan, t)
    assert yaw[0] == pytest.approx(0.0)
    assert np.all(np.diff(yaw) >= -1e-12)               # turning one way, never back
    assert yaw[-1] > 0.04        # the first step starts after a longer double support
    last = plan.steps[-1].after
    torso = [math.atan2(sum(math.sin(f[2]) for f in last.feet[r]),
                        sum(math.cos(f[2]) for f in last.feet[r])) for r in (0, 1)]
    end = planned_yaw(plan, np.array([plan.steps[-1].land_s + 1.0]))[0]
    assert end == pytest.approx(math.remainder(torso[0], 2 * math.pi), abs=1e-9)
    assert math.remainder(end - (torso[1] - math.pi), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_the_pair_turns_no_faster_than_its_steps_can_follow() -> None:
    params = lp.PlannerParams(distance_m=0.8)
    cap = lp.max_pair_turn_rad(params)
    # each robot, L/2 from the centre, moves (L/2)·dθ sideways: at most its lateral budget
    # per step, which the soles' clearance at that relative yaw narrows
    assert cap <= min(params.max_turn_rad, params.max_lateral_m / 0.4)
    assert 0.4 * cap == pytest.approx(lp.lateral_budget_m(cap, params), rel=1e-6)
    plan = lp.replan(lp.initial_plan(params, (0.0, 0.0, 0.0)), 0.0,
                     lp.VelocityCommand(0.0, 0.0, 5.0), params)
    turns = [abs(math.remainder(st.after.pose[2] - st.before.pose[2], 2 * math.pi))
             for st in plan.steps]
    assert max(turns) <= cap + 1e-12


def test_the_rest_offsets_acceleration_enters_both_robots_zmp_references() -> None:
    """eq. 8–9 in rest coordinates: robot 2's ZMP moves by o + C₂,ö·ö, robot 1's by C₁,ö·ö
    (its share of robot 2's acceleration through the object); the references lose exactly
    that, sample by sample."""
    from controller.footsteps import swing_fraction
    from controller.model import coupled_zmp_model
    pair = scenarios.scenario("symmetric").pair
    L, T, n = pair.distance_m, pair.sample_period_s, 72
    t = np.arange(n + 1) * T
    delta = 0.1 * swing_fraction(t / (n * T))                  # a step's turn over the horizon
    gain = np.array([coupled_zmp_model(pair, ax).c[:, 5] for ax in AXES])
    frame = pair_frame(0.3, 0.3 + delta[1:], L, T, np.zeros(2), gain)
    s = t / (n * T)
    d1 = 0.1 * 6 * s * (1 - s) / (n * T)                       # δ̇, δ̈ of the smoothstep
    d2 = 0.1 * 6 * (1 - 2 * s) / (n * T) ** 2
    acc = L * np.stack([-np.sin(delta) * d2 - np.cos(delta) * d1**2,
                        np.cos(delta) * d2 - np.sin(delta) * d1**2], axis=1)
    inner = slice(2, n - 1)                                     # central differences there
    for a in (0, 1):
        np.testing.assert_allclose(frame.zmp_shift_m[inner, 0, a], gain[a, 0] * acc[inner, a],
                                   atol=2e-6)
        np.testing.assert_allclose(frame.zmp_shift_m[inner, 1, a] - frame.rest_m[inner, a],
                                   gain[a, 1] * acc[inner, a], atol=2e-6)
    refs = {ax: AxisReference(np.zeros((n, 2)), np.full((n, 2), -1.0), np.full((n, 2), 1.0))
            for ax in AXES}
    moved = references_to_frame(refs, frame)
    back = np.stack([_rot(moved["x"].zmp_ref_m, moved["y"].zmp_ref_m, 0.3)[a] for a in (0, 1)])
    shift = np.stack([_rot(frame.zmp_shift_m[1:, :, 0], frame.zmp_shift_m[1:, :, 1], 0.3)[a]
                      for a in (0, 1)])
    np.testing.assert_allclose(back, -shift, atol=1e-12)


def test_the_planned_heading_is_where_the_walkers_torso_points() -> None:
    """planned_yaw turns a swinging sole as robots.swing does (footsteps.swing_fraction), so
    the pair frame's heading is the mean yaw of the soles the robot side puts down."""
    from robots.swing import swing_sole_pose
    params = lp.PlannerParams(distance_m=0.78)
    plan = lp.replan(lp.initial_plan(params, (0.39, 0.0, 0.0)), 0.0,
                     lp.VelocityCommand(0.0, 0.0, 0.3), params)
    step = plan.steps[1]
    for phase in (0.2, 0.5, 0.8):
        when = step.lift_s + phase * (step.land_s - step.lift_s)
        torso = []
        for i in (0, 1):
            k = lp.SIDES.index(lp.swing_side(i, step.side))
            T = swing_sole_pose(step.before.feet[i][k], step.after.feet[i][k], phase, 0.02)
            yaws = [math.atan2(T[1, 0], T[0, 0]), step.before.feet[i][1 - k][2]]
            torso.append(math.atan2(sum(map(math.sin, yaws)), sum(map(math.cos, yaws))))
        want = math.atan2(math.sin(torso[0]) + math.sin(torso[1] - math.pi),
                          math.cos(torso[0]) + math.cos(torso[1] - math.pi))
        got = planned_yaw(plan, np.array([when]))[0]
        assert math.remainder(got - want, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
