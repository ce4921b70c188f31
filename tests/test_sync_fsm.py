"""Synchronization FSM (§7, Fig. 7): states, signs of the adjustments, hysteresis, validation."""

import math

import pytest

from controller.sync_fsm import NO_ADJUSTMENT, StepAdjustment, SyncParams, SyncState, classify, update

P = SyncParams()   # ε2 = −2 cm, ε1 = −1 cm, ε3 = +1 cm, ε4 = +2 cm


@pytest.mark.parametrize("rp_err_m, expected", [
    (0.0, SyncState.NOMINAL), (-0.009, SyncState.NOMINAL), (0.009, SyncState.NOMINAL),
    (-0.015, SyncState.TOO_CLOSE), (-0.025, SyncState.ARMS_COMPRESSED),
    (0.015, SyncState.TOO_FAR), (0.025, SyncState.ARMS_EXTENDED),
])
def test_each_state_is_reached_from_nominal_for_its_error(rp_err_m, expected):
    state, _ = update(SyncState.NOMINAL, rp_err_m, P)
    assert state is expected
    assert int(state) == {"NOMINAL": 1, "TOO_CLOSE": 2, "ARMS_COMPRESSED": 3, "TOO_FAR": 4,
                          "ARMS_EXTENDED": 5}[expected.name]


def test_state_1_no_compensation():
    assert update(SyncState.NOMINAL, 0.004, P)[1] == NO_ADJUSTMENT


def test_state_2_too_close_robot2_bigger_robot1_smaller():
    _, adj = update(SyncState.NOMINAL, -0.015, P)
    assert adj.robot2_delta_m > 0 and adj.robot1_delta_m < 0
    assert not adj.robot1_stop and not adj.robot2_stop
    assert adj.robot2_delta_m == pytest.approx(P.step_gain * 0.015)
    # Walking forward at 4 cm: robot 1's step shortens, robot 2 (walking backward in front)
    # moves further along +x unless ALMotion's backward clip −4 cm already binds.
    assert adj.step_along_axis_m(0, 0.03, P) < 0.03
    assert adj.step_along_axis_m(1, 0.03, P) > 0.03


def test_state_3_arms_compressed_robot2_bigger_robot1_stops():
    _, adj = update(SyncState.NOMINAL, -0.03, P)
    assert adj.robot2_delta_m > 0 and adj.robot1_stop and not adj.robot2_stop
    assert adj.step_along_axis_m(0, 0.03, P) == 0.0


def test_state_4_too_far_robot2_smaller_robot1_bigger():
    _, adj = update(SyncState.NOMINAL, 0.015, P)
    assert adj.robot2_delta_m < 0 and adj.robot1_delta_m > 0
    assert not adj.robot1_stop and not adj.robot2_stop


def test_state_5_arms_extended_robot2_stops_robot1_faster():
    _, adj = update(SyncState.NOMINAL, 0.03, P)
    assert adj.robot2_stop and not adj.robot1_stop and adj.robot1_delta_m > 0
    assert adj.step_along_axis_m(1, 0.03, P) == 0.0
    assert adj.step_along_axis_m(0, 0.03, P) > 0.03


def test_change_is_capped():
    _, adj = update(SyncState.NOMINAL, 0.4, P)
    assert adj.robot1_delta_m == pytest.approx(P.max_step_change_m)


def test_robot1_leading_flips_who_speeds_up():
    # Pair walking toward robot 1's side: too close → robot 1 (leading) steps further −x.
    _, adj = update(SyncState.NOMINAL, -0.015, P, leading_robot=1)
    assert adj.robot1_delta_m < 0 and adj.robot2_delta_m > 0
    _, adj = update(SyncState.NOMINAL, -0.03, P, leading_robot=1)
    assert adj.robot2_stop and not adj.robot1_stop


def test_step_clip_uses_own_frame_limits():
    adj = StepAdjustment(robot1_delta_m=0.2, robot2_delta_m=0.2)
    assert adj.step_along_axis_m(0, 0.04, P) == pytest.approx(P.step_limits.x_max_m)
    # Robot 2 walks backward in its own frame: +axis is its own −x, clipped at −4 cm.
    assert adj.step_along_axis_m(1, 0.04, P) == pytest.approx(-P.step_limits.x_min_m)


def test_hysteresis_prevents_chattering_at_a_threshold():
    state = SyncState.NOMINAL
    states = []
    for k in range(40):   # noisy error hovering around ε1 ± 1 mm
        err = P.eps1_m + (0.001 if k % 2 else -0.001)
        state, _ = update(state, err, P)
        states.append(state)
    assert states[0] is SyncState.TOO_CLOSE
    assert all(s is SyncState.TOO_CLOSE for s in states)
    # Leaves only once the error is back by more than the hysteresis.
    assert update(state, P.eps1_m + P.hysteresis_m + 1e-4, P)[0] is SyncState.NOMINAL


def test_without_hysteresis_it_would_chatter():
    p = SyncParams(hysteresis_m=0.0)
    state, changes = SyncState.NOMINAL, 0
    for k in range(10):
        new, _ = update(state, p.eps1_m + (0.001 if k % 2 else -0.001), p)
        changes += new is not state
        state = new
    assert changes == 10


def test_hysteresis_between_outer_states_and_direct_jumps():
    state, _ = update(SyncState.NOMINAL, -0.03, P)
    assert state is SyncState.ARMS_COMPRESSED
    assert update(state, P.eps2_m + 0.001, P)[0] is SyncState.ARMS_COMPRESSED
    assert update(state, P.eps2_m + 0.003, P)[0] is SyncState.TOO_CLOSE
    assert update(state, 0.0, P)[0] is SyncState.NOMINAL
    assert update(state, 0.03, P)[0] is SyncState.ARMS_EXTENDED   # opposite side at once


def test_classify_matches_thresholds():
    assert classify(P.eps1_m, P) is SyncState.NOMINAL          # strict inequalities
    assert classify(P.eps1_m - 1e-6, P) is SyncState.TOO_CLOSE


@pytest.mark.parametrize("kwargs", [
    dict(eps1_m=-0.03),                      # ε1 < ε2
    dict(eps3_m=0.03),                       # ε3 > ε4
    dict(eps1_m=0.0),                        # ε1 not < 0
    dict(eps3_m=0.0),
    dict(eps1_m=math.nan),
    dict(hysteresis_m=0.01),                 # ≥ the 1 cm gap between thresholds
    dict(max_step_change_m=-0.01),
])
def test_invalid_params_raise(kwargs):
    with pytest.raises(ValueError):
        SyncParams(**kwargs)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "0.1", None])
def test_non_finite_error_raises(bad):
    with pytest.raises(ValueError):
        update(SyncState.NOMINAL, bad, P)
