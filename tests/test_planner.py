"""Local footstep planner (§7, Fig. 6): goal and velocity following, turning about the object,
FSM adjustments on future steps only, obstacle refusals, per-step limits, MPC references."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.footsteps import GaitParams, plan_pace_walk, sample_plan
from controller.obstacles import ObstacleMap
from controller.planner import (
    GoalCommand,
    PlannerParams,
    PlannerStatus,
    StopCommand,
    VelocityCommand,
    initial_plan,
    limit_advance,
    max_pair_turn_rad,
    min_separation_m,
    relative_step,
    replan,
    swing_side,
    torso_target,
)
from controller.planner_refs import footsteps, reference_track, zmp_reference
from controller.sync_fsm import StepAdjustment, SyncParams, SyncState, update

P = PlannerParams()
L = P.distance_m
DT = 1.0 / 60.0
START = (L / 2, 0.0, 0.0)      # robot 1's torso at the origin, robot 2's at (L, 0)


def walk(command, t_end_s, params=P, plan=None, dt=DT, **kw):
    """Replan every tick until t_end_s; every step as it was when its double support began."""
    plan = plan or initial_plan(params, START)
    started = {}
    t = plan.t_s
    while t <= t_end_s + 1e-9:
        plan = replan(plan, t, command, params, **kw)
        for s in plan.steps:
            if s.t_start_s <= t:
                started.setdefault(s.index, s)
        t += dt
    return plan, [started[k] for k in sorted(started)]


def targets(cfg, params=P):
    return [torso_target(cfg.pose, cfg.offsets_m[i], i, params.distance_m) for i in (0, 1)]


def test_goal_one_metre_ahead_is_reached_in_pace_gait_with_a_closing_step():
    plan, steps = walk(GoalCommand(START[0] + 1.0, 0.0, 0.0), 25.0)
    assert plan.status is PlannerStatus.GOAL_REACHED
    assert plan.start.pose == pytest.approx((START[0] + 1.0, 0.0, 0.0), abs=1e-9)
    assert steps[-1].closing and not any(s.closing for s in steps[:-1])
    assert len(steps) == math.ceil(1.0 / P.max_advance_m) + 1
    t1, t2 = targets(plan.start)
    assert (t1[0], t2[0]) == pytest.approx((1.0, 1.0 + L))
    for s in steps:
        a1 = s.after.feet[0][0 if swing_side(0, s.side) == "left" else 1]
        a2 = s.after.feet[1][0 if swing_side(1, s.side) == "left" else 1]
        b1, b2 = targets(s.before)
        n1, n2 = targets(s.after)
        assert n1[0] - b1[0] == pytest.approx(n2[0] - b2[0])       # both advance equally
        # Pace gait: robot 1's left goes with robot 2's right, both on the same side (y).
        assert (swing_side(0, s.side), swing_side(1, s.side)) in (("left", "right"),
                                                                 ("right", "left"))
        assert np.sign(a1[1]) == np.sign(a2[1]) == s.side
    for i in (0, 1):                                              # feet side by side at the end
        left, right = plan.start.feet[i]
        assert left[0] == pytest.approx(right[0])
        assert abs(left[1] - right[1]) == pytest.approx(P.gait.step_width_m)


def test_velocity_command_walks_at_that_speed_on_average():
    vx, vy = 0.04, 0.02
    plan, steps = walk(VelocityCommand(vx, vy), 12.0)
    assert plan.status is PlannerStatus.WALKING
    steps = steps[: len(steps) // 2 * 2]                          # whole pairs of steps
    # from standing, the first step's double support is longer (start_double_support_s): the
    # walk's time is its steps' periods
    elapsed = steps[-1].land_s - (steps[0].lift_s - P.gait.double_support_s)
    x, y, _ = steps[-1].after.pose
    assert (x - START[0]) / elapsed == pytest.approx(vx, rel=1e-9)
    assert (y - START[1]) / elapsed == pytest.approx(vy, rel=1e-9)


def test_stop_command_closes_and_stands():
    plan, _ = walk(VelocityCommand(0.04), 2.0)
    plan, steps = walk(StopCommand(), 5.0, plan=plan)
    assert plan.status is PlannerStatus.STANDING and not plan.steps
    assert steps[-1].closing and sum(s.closing for s in steps) == 1
    for i in (0, 1):
        left, right = plan.start.feet[i]
        assert left[0] == pytest.approx(right[0])


def test_turn_keeps_robots_facing_each_other_across_the_object():
    wz = 0.1                   # within the turn the feet's lateral budget allows (not clipped)
    plan, steps = walk(VelocityCommand(0.0, 0.0, wz), 8.0)
    assert len(steps) > 8 and not plan.command_clipped
    for s in steps:
        (x1, y1, th1), (x2, y2, th2) = targets(s.after)
        assert math.hypot(x2 - x1, y2 - y1) == pytest.approx(L)
        assert math.cos(th2 - th1) == pytest.approx(-1.0)           # facing each other
        assert math.atan2(y2 - y1, x2 - x1) == pytest.approx(th1)   # along robot 1's heading
        assert s.after.pose[:2] == pytest.approx(START[:2])         # pivot: object's centre
        d = s.after.pose[2] - s.before.pose[2]
        assert d == pytest.approx(wz * P.gait.step_period_s)


def test_fsm_adjustment_changes_only_future_steps():
    plan, _ = walk(VelocityCommand(0.04), 1.5)
    t = plan.t_s + DT
    _, adj = update(SyncState.NOMINAL, -0.015, SyncParams())    # state 2: too close
    plain = replan(plan, t, VelocityCommand(0.04), P)
    changed = replan(plan, t, VelocityCommand(0.04), P, adjustment=adj)
    kept = [s for s in plain.steps if s.t_start_s <= t]
    assert kept and changed.steps[:len(kept)] == plain.steps[:len(kept)]
    first, nominal = changed.steps[len(kept)], plain.steps[len(kept)]
    assert first.t_start_s > t and first.adjusted
    (n1, n2), (a1, a2) = targets(nominal.after), targets(first.after)
    assert a1[0] - n1[0] == pytest.approx(adj.robot1_delta_m) and adj.robot1_delta_m < 0
    assert a2[0] - n2[0] == pytest.approx(adj.robot2_delta_m) and adj.robot2_delta_m > 0
    # Only the next step is changed; the robots then keep their new distance.
    later = changed.steps[len(kept) + 1]
    assert not later.adjusted
    t1, t2 = targets(later.after)
    assert t2[0] - t1[0] == pytest.approx(L + adj.robot2_delta_m - adj.robot1_delta_m)


def _next_future(plan, t, **kw):
    new = replan(plan, t, VelocityCommand(0.04), P, **kw)
    return new, next(s for s in new.steps if s.t_start_s > t)


def test_adjusted_step_hitting_an_obstacle_is_refused_and_reported():
    # 1.5 s into the walk, after the standing start's longer double support
    plan, _ = walk(VelocityCommand(0.04), 1.5 + P.start_double_support_s - P.gait.double_support_s)
    t = plan.t_s + DT
    adj = StepAdjustment(robot2_delta_m=0.01)
    _, nominal = _next_future(plan, t)
    k = 0 if swing_side(1, nominal.side) == "left" else 1
    ax, ay, _ = nominal.after.feet[1][k]
    # Robot 2 faces −x: its heel is 4.7 cm on the +x side of its ankle.
    box = ObstacleMap.from_boxes([(ax + 0.047 + 0.005, ay - 0.03, ax + 0.2, ay + 0.03)])
    free, free_step = _next_future(plan, t, adjustment=adj)
    assert free_step.adjusted and not free.refusals          # without the obstacle: taken
    new, step = _next_future(plan, t, adjustment=adj, obstacles=box)
    assert step == nominal and not step.adjusted             # original step kept
    assert len(new.refusals) == 1 and "original step kept" in new.refusals[0].reason
    assert new.refusals[0].collision.obstacle == 0
    assert new.status is PlannerStatus.WALKING


@pytest.mark.parametrize("box, what", [
    ((0.40, -0.08, 0.45, 0.08), "sole"),      # across the feet's path
    ((0.40, 0.20, 0.45, 0.25), "object"),     # only the 60 cm wide object reaches it
])
def test_path_into_an_obstacle_stops_the_pair(box, what):
    obstacles = ObstacleMap.from_boxes([box])
    plan, steps = walk(VelocityCommand(0.04), 20.0, obstacles=obstacles)
    assert plan.status is PlannerStatus.BLOCKED
    assert plan.refusals and "stopping the pair" in plan.refusals[0].reason
    assert what in plan.refusals[0].collision.what
    assert any(s.closing for s in steps)
    for f in footsteps(plan):
        assert obstacles.sole_hit(f.robot, f.side, f.x_m, f.y_m, f.yaw_rad) is None


@pytest.mark.parametrize("bad", [
    lambda: GoalCommand(math.nan, 0.0, 0.0),
    lambda: GoalCommand(1.0, 0.0, math.inf),
    lambda: VelocityCommand(math.nan),
    lambda: replan(initial_plan(P, START), math.nan, StopCommand(), P),
    lambda: replan(initial_plan(P, START, t_s=1.0), 0.5, StopCommand(), P),
    lambda: initial_plan(P, (math.nan, 0.0, 0.0)),
    lambda: PlannerParams(max_advance_m=0.05),        # beyond robot 2's 4 cm backward limit
])
def test_invalid_inputs_raise(bad):
    with pytest.raises(ValueError):
        bad()


def test_reference_track_matches_plan_pace_walk_for_a_straight_walk():
    gait = GaitParams(initial_hold_s=0.0)        # plan_pace_walk's first step: no longer start
    params = PlannerParams(gait=gait, start_double_support_s=0.0)
    plan, _ = walk(VelocityCommand(0.03 / gait.step_period_s), 0.0, params=params)
    reference = sample_plan(plan_pace_walk(gait, ((0.0, 0.0), (L, 0.0)), ([0.03] * 6,) * 2),
                            DT, gait.zmp_style)
    for t in (0.0, 0.5, 1.3):
        plan, _ = walk(VelocityCommand(0.03 / gait.step_period_s), t, params=params, plan=plan)
        track = reference_track(plan, params, DT, 72)
        k = round(plan.t_s / DT)
        assert track.zmp_ref_m.shape == (73, 2, 2)
        np.testing.assert_allclose(track.zmp_ref_m, reference.zmp_ref_m[k:k + 73], atol=1e-9)
        np.testing.assert_allclose(track.zmp_min_m, reference.zmp_min_m[k:k + 73], atol=1e-9)
        ds = reference.double_support[k:k + 74]
        # Samples may fall on either side of a phase boundary (float times): only there.
        for j in np.argwhere(track.double_support != ds[:73])[:, 0]:
            assert (ds[j] != ds[j + 1]).any() or (j > 0 and (ds[j] != ds[j - 1]).any())


@pytest.mark.parametrize("command", [VelocityCommand(0.03), VelocityCommand(0.02, 0.02, 0.2),
                                     GoalCommand(0.5, 0.1, 0.3)])
@pytest.mark.parametrize("style", ["smooth", "staircase"])
def test_zmp_reference_without_polygons_is_the_sampled_support_phases(command, style):
    """The tick's sampler (knots only) gives reference_track's references and phases, at
    every stage of a walk: starting, turning, stepping sideways, closing."""
    params = PlannerParams(gait=GaitParams(zmp_style=style))
    plan = initial_plan(params, START)
    for t in np.arange(0.0, 6.0, 0.37):
        plan = replan(plan, t, command, params)
        fast = zmp_reference(plan, params, DT, 100)
        full = reference_track(plan, params, DT, 100, bounds=False)
        np.testing.assert_array_equal(fast.zmp_ref_m, full.zmp_ref_m)
        np.testing.assert_array_equal(fast.double_support, full.double_support)
        assert np.all(fast.zmp_min_m == -np.inf) and np.all(fast.zmp_max_m == np.inf)


commands = st.builds(VelocityCommand, st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
                     st.floats(-1.5, 1.5)) | st.just(StopCommand()) | \
    st.builds(GoalCommand, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3.1, 3.1))
adjustments = st.builds(StepAdjustment, st.floats(-0.05, 0.05), st.floats(-0.05, 0.05),
                        st.booleans(), st.booleans())


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(commands, adjustments, st.floats(0.01, 0.7)), min_size=1,
                max_size=12))
def test_every_generated_step_respects_the_per_step_limits(script):
    plan, t = initial_plan(P, START), 0.0
    for command, adj, dt in script:
        t += dt
        plan = replan(plan, t, command, P, adjustment=adj)
        for s in plan.steps:
            for i in (0, 1):
                dx, dy, dth = relative_step(s, i)
                assert P.step_limits.x_min_m - 1e-9 <= dx <= P.step_limits.x_max_m + 1e-9
                assert P.min_foot_separation_m - 1e-9 <= abs(dy) <= P.max_foot_separation_m + 1e-9
                assert abs(dth) <= P.step_limits.yaw_max_rad + 1e-9
                side = swing_side(i, s.side)             # the soles keep their clearance
                near = min_separation_m(dx, dth, side, P.foot_clearance_m)
                assert abs(dy) >= min(near, P.max_foot_separation_m) - 1e-9
        track = reference_track(plan, P, DT, 30)
        assert np.all(np.isfinite(track.zmp_ref_m))


def test_fsm_stop_makes_the_robot_step_in_place_along_the_axis():
    plan, _ = walk(VelocityCommand(0.04), 1.5)
    t = plan.t_s + DT
    _, adj = update(SyncState.NOMINAL, -0.03, SyncParams())    # state 3: robot 1 stops
    new, step = _next_future(plan, t, adjustment=adj)
    (b1, b2), (a1, a2) = targets(step.before), targets(step.after)
    assert a1[0] == pytest.approx(b1[0])                         # robot 1 waits
    # robot 2 keeps going, farther than the pair's advance per step (0.04 m/s × the period)
    assert a2[0] - b2[0] > 0.04 * P.gait.step_period_s + 1e-3


def test_polygon_intersection_and_clearance():
    from controller.obstacles import polygons_intersect, rectangle
    a = rectangle(0.0, 0.0, 0.0, 1.0, 1.0)
    assert polygons_intersect(a, rectangle(0.65, 0.65, 0.7, 0.5, 0.5))
    assert not polygons_intersect(a, rectangle(0.7, 0.0, 0.0, 0.2, 0.2))
    assert polygons_intersect(a, rectangle(0.7, 0.0, 0.0, 0.2, 0.2), clearance_m=0.15)
    # Diagonal separation only visible along the rotated square's own edge normals.
    assert not polygons_intersect(a, rectangle(1.15, 1.15, math.pi / 4, 0.5, 0.5))


@pytest.mark.parametrize("bad", [
    lambda: ObstacleMap.from_boxes([(1.0, 0.0, 0.0, 1.0)]),
    lambda: ObstacleMap((np.array([[0, 0], [1, 0], [math.nan, 1]]),)),
    lambda: ObstacleMap((np.zeros((2, 2)),)),
    lambda: ObstacleMap(clearance_m=-0.1),
])
def test_invalid_obstacles_raise(bad):
    with pytest.raises(ValueError):
        bad()


NAO = PlannerParams(distance_m=0.78)        # the NAO pair's ZMP spacing (Setup.planner_params)
OMNI_COMMANDS = [GoalCommand(0.39, 0.0, math.pi / 2), GoalCommand(0.39, 0.0, -math.pi / 2),
                 GoalCommand(0.39, 0.25, 0.0), GoalCommand(0.89, 0.3, 0.8),
                 GoalCommand(0.09, -0.1, -0.6), VelocityCommand(0.10, 0.05, 0.3),
                 VelocityCommand(-0.10, -0.05, -0.3), VelocityCommand(0.0, 0.0, 0.3)]


def _nao_steps(command, t_end_s=32.0):
    plan = initial_plan(NAO, (0.39, 0.0, 0.0))
    plan, steps = walk(command, t_end_s, params=NAO, plan=plan, dt=0.1)
    return plan, steps


@pytest.mark.parametrize("command", OMNI_COMMANDS)
def test_turning_and_sideways_steps_stay_within_each_robots_limits(command):
    """A pair turning in place moves each robot (L/2)·dθ sideways per step while its feet
    turn: every step of either robot stays within ALMotion's x and θ limits and the feet's
    lateral range, its soles apart by the clearance at their relative yaw, and the feet keep
    up with their torso targets (a clipped leading foot's lag, not a drift)."""
    plan, steps = _nao_steps(command)
    assert len(steps) > 4
    lim = NAO.step_limits
    for s in steps:
        for i in (0, 1):
            dx, dy, dth = relative_step(s, i)
            assert lim.x_min_m - 1e-9 <= dx <= lim.x_max_m + 1e-9
            assert abs(dth) <= lim.yaw_max_rad + 1e-9
            near = min_separation_m(dx, dth, swing_side(i, s.side), NAO.foot_clearance_m)
            assert max(near, NAO.min_foot_separation_m) - 1e-9 <= abs(dy)
            assert abs(dy) <= NAO.max_foot_separation_m + 1e-9
            feet = s.after.feet[i]
            torso = torso_target(s.after.pose, s.after.offsets_m[i], i, NAO.distance_m)
            mid = np.mean([f[:2] for f in feet], axis=0)
            behind = np.array([math.cos(torso[2]), math.sin(torso[2])]) * 0.0315
            assert np.linalg.norm(mid + behind - np.array(torso[:2])) < 0.02
    if isinstance(command, GoalCommand):         # the closing step puts the feet under it
        assert plan.status is PlannerStatus.GOAL_REACHED
        for i in (0, 1):
            t1 = targets(plan.start, NAO)[i]
            mid = np.mean([f[:2] for f in plan.start.feet[i]], axis=0)
            u = np.array([math.cos(t1[2]), math.sin(t1[2])])
            assert np.linalg.norm(mid + 0.0315 * u - np.array(t1[:2])) < 1e-9


def test_the_advance_is_scaled_as_one_and_a_clipped_command_says_so():
    """A velocity command beyond the limits keeps its direction and is reported clipped with
    the speed planned; one within them is planned as it is."""
    t = NAO.gait.step_period_s
    slow, _ = _nao_steps(VelocityCommand(0.03, 0.01, 0.02), 3.0)
    assert not slow.command_clipped
    assert slow.planned_velocity == pytest.approx((0.03, 0.01, 0.02))
    fast, _ = _nao_steps(VelocityCommand(0.10, 0.05, 0.3), 3.0)
    assert fast.command_clipped
    vx, vy, wz = fast.planned_velocity
    assert vx / 0.10 == pytest.approx(vy / 0.05) == pytest.approx(wz / 0.3)
    dy, dth = vy * t, wz * t
    assert abs(dy) + 0.5 * NAO.distance_m * abs(dth) <= NAO.max_lateral_m + 1e-12
    assert limit_advance((0.0, 0.0, 1.0), NAO)[2] == pytest.approx(max_pair_turn_rad(NAO))
    ahead, _ = _nao_steps(VelocityCommand(0.10), 3.0)
    assert ahead.command_clipped and ahead.planned_velocity[0] == pytest.approx(NAO.max_advance_m / t)


def test_a_turning_plans_zmp_reference_lies_inside_the_rotated_soles():
    """The reference sits on the stance sole's centre in single support and moves between
    the soles in double support, for soles turned with the pair: inside the support polygon
    by at least 2 cm in single support (the sole's half-width is 4.4 cm) and inside it always."""
    from controller.planner_refs import support_phases
    from robots.sim_physics import signed_distance
    plan = initial_plan(NAO, (0.39, 0.0, 0.0))
    for t in np.arange(0.0, 12.0, 0.6):
        plan = replan(plan, t, GoalCommand(0.39, 0.1, 1.2), NAO)
        phases = support_phases(plan, NAO, plan.t_s + 1.2)
        for robot in phases:
            for ph in robot:
                if ph.t_end_s - ph.t_start_s <= 0:
                    continue
                for w in (0.0, 0.5, 1.0):
                    z = (1 - w) * ph.zmp_start + w * ph.zmp_end
                    margin = signed_distance(ph.polygon, z)
                    assert margin >= (0.02 if not ph.double_support else 0.015), (t, ph)
