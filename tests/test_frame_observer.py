"""The frame observer along and across the pair's axis, the FSM's realignment step and the
slip direction of the console's *Slip robot N* (issue 24 item 6): pure functions, no plant."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from controller import planner as lp
from controller.frame_observer import FrameObserverParams, FrameObserverState, observe_planar
from controller.sync_fsm import StepAdjustment, SyncParams, realignment
from robots.sim import slip_in_world_m
from robots.wire import schemas
from server.pair.setup import Setup

DT = 1 / 60
P = FrameObserverParams()
TURNED = (math.cos(0.7), math.sin(0.7))          # the pair's axis after a turn of 0.7 rad


def test_a_lateral_jump_is_taken_whole_in_the_world():
    """2 cm across a turned axis: a slip, ô moves 2 cm to the axis's left in the world."""
    s, corr, slip = observe_planar(FrameObserverState(), (0.0, 0.02), (0.0, 0.0), TURNED, P, DT)
    left = (-TURNED[1], TURNED[0])
    assert slip and s.slips == 1
    np.testing.assert_allclose(corr, np.multiply(left, 0.02), atol=1e-12)
    np.testing.assert_allclose(s.offset_xy_m, corr, atol=1e-12)
    np.testing.assert_allclose(s.in_pair_frame(TURNED), (0.0, 0.02), atol=1e-12)


def test_an_innovation_beyond_what_the_arms_can_measure_changes_nothing():
    """Arms gone compliant or off the object (after a stop) measure nothing of the pair: half a
    metre is refused, counted, and neither a slip nor a correction; 8 cm still is a slip."""
    s0 = FrameObserverState((0.01, 0.0), 2, (0.001, 0.0))
    s, corr, slip = observe_planar(s0, (0.5, 0.0), (0.0, 0.0), (1.0, 0.0), P, DT)
    assert not slip and corr == (0.0, 0.0)
    assert (s.offset_xy_m, s.slips, s.residual_m, s.refused) == ((0.01, 0.0), 2, (0.001, 0.0), 1)
    s, corr, slip = observe_planar(s0, (0.08, 0.0), (0.0, 0.0), (1.0, 0.0), P, DT)
    assert slip and s.slips == 3 and corr[0] == pytest.approx(0.08)
    with pytest.raises(ValueError, match="max_innovation_m"):
        FrameObserverParams(max_innovation_m=0.0)


def test_small_errors_are_filtered_with_each_axis_time_constant():
    s, corr, slip = observe_planar(FrameObserverState(), (0.002, 0.002), (0.0, 0.0), (1.0, 0.0),
                                   P, DT)
    assert not slip and s.slips == 0
    assert corr[0] == pytest.approx(0.002 * (1 - math.exp(-DT / P.time_constant_s)))
    assert corr[1] == pytest.approx(0.002 * (1 - math.exp(-DT / P.lateral_time_constant_s)))
    assert corr[1] < corr[0]                      # across: slower (the gait's sway)


def test_a_slow_drift_past_the_threshold_is_no_slip_but_a_jump_is():
    """The innovation grows 1 mm a tick to 2 cm (a tracking lag): filtered, never a slip; then
    it jumps by 6 mm in one tick: a slip."""
    s = FrameObserverState()
    for k in range(1, 21):
        s, _, slip = observe_planar(s, (0.0, 0.001 * k), (0.0, 0.0), (1.0, 0.0), P, DT)
        assert not slip, k
    assert s.in_pair_frame((1.0, 0.0))[1] > 0.0
    s, _, slip = observe_planar(s, (0.0, 0.026), (0.0, 0.0), (1.0, 0.0), P, DT)
    assert slip and s.slips == 1


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_is_refused(bad):
    for meas, axis in [((0.0, bad), (1.0, 0.0)), ((0.0, 0.0), (bad, 0.0))]:
        with pytest.raises(ValueError, match="finite"):
            observe_planar(FrameObserverState(), meas, (0.0, 0.0), axis, P, DT)


def test_realignment_steps_toward_where_the_feet_must_go_first():
    p = SyncParams(step_gain=0.0)
    assert realignment((0.0, 0.9 * p.realign_m), p) == 0
    # robot 2's feet 2 cm left of the plan (+y of the pair): it steps right (−y) first
    assert realignment((0.0, 0.02), p) == -1
    assert realignment((0.0, -0.02), p) == 1
    assert realignment((0.02, 0.0), p) in (-1, 1)
    with pytest.raises(ValueError, match="finite"):
        realignment((math.nan, 0.0), p)


@pytest.mark.parametrize("side", [1, -1])
def test_a_standing_pair_asked_to_realign_steps_in_place(side):
    """The planner's realignment: two steps of zero advance, the asked side first, the second
    closing; without the request it stays standing."""
    pp = Setup().planner_params()
    plan = lp.initial_plan(pp, (0.4, 0.0, 0.0))
    assert lp.replan(plan, 0.1, lp.StopCommand(), pp).steps == ()
    out = lp.replan(plan, 0.1, lp.StopCommand(), pp, StepAdjustment(realign_side=side))
    assert [st.side for st in out.steps] == [side, -side]
    assert [st.closing for st in out.steps] == [False, True]
    assert out.steps[-1].after.pose == plan.start.pose
    np.testing.assert_allclose(out.steps[-1].after.feet, plan.start.feet, atol=1e-12)


def test_a_slip_in_the_pairs_frame_follows_robot_1s_heading():
    torso = np.eye(4)
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    torso[:2, :2] = [[c, -s], [s, c]]                 # robot 1 facing +y
    np.testing.assert_allclose(slip_in_world_m(0.02, "along", torso), (0.0, 0.02), atol=1e-12)
    np.testing.assert_allclose(slip_in_world_m(0.02, "across", torso), (-0.02, 0.0), atol=1e-12)
    with pytest.raises(ValueError, match="direction"):
        slip_in_world_m(0.02, "up", torso)


def test_sim_control_carries_a_direction_and_refuses_others():
    msg = schemas.SimControl(seq=1, stamp_s=1.0, operator="op", action="slip", robot=2,
                             value=0.02, direction="across")
    assert schemas.decode("simctl", schemas.encode(msg)).direction == "across"
    assert schemas.SimControl(seq=1, stamp_s=1.0, operator="op", action="slip").direction == "along"
    fields = msgspec.structs.asdict(msg)
    assert schemas.decode("simctl", msgspec.msgpack.encode(fields)) == msg
    with pytest.raises(schemas.MessageRejected, match="direction"):
        schemas.decode("simctl", msgspec.msgpack.encode({**fields, "direction": "up"}))
