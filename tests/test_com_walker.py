"""ComWalker: CoM references and footsteps → joints, checked by forward kinematics of the joints
it outputs (placed in the world by a stance foot whose pose the plan fixes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.backends.mock import STAND_POSE_RAD
from robots.com_reference import ComReference, anchor_feet
from robots.com_walker import LEG_JOINTS, UPPER_JOINTS, ComWalker
from robots.kinematics import default_kinematics
from robots.nao_joints import JOINT_LIMITS_RAD
from robots.swing import sole_pose
from robots.wire import schemas

KIN = default_kinematics()
LO, HI = np.array(JOINT_LIMITS_RAD).T


def com_command(pos, vel=(0.0, 0.0), steps=(), robot: int = 1,
                joints=None, hand=None) -> schemas.RobotCommand:
    return schemas.RobotCommand(
        robot=robot, seq=1, stamp_s=1.0, valid_until_s=1.1, mode="com",
        com_ref=schemas.ComRef(pos_m=tuple(pos), vel_m_s=tuple(vel)), footsteps=list(steps),
        joint_pos_rad=None if joints is None else list(joints),
        hand_offset_m=None if hand is None else tuple(hand))


def ref(t_s: float, pos, **kw) -> ComReference:
    return ComReference.from_command(com_command(pos, **kw), t_s)


def step(side: str, xyyaw, lift_t_s: float, t_s: float) -> schemas.Footstep:
    return schemas.Footstep(side=side, x_m=float(xyyaw[0]), y_m=float(xyyaw[1]),
                            yaw_rad=float(xyyaw[2]), t_s=t_s, lift_t_s=lift_t_s)


def in_world(q: np.ndarray, stance: str, stance_xyyaw) -> dict[str, np.ndarray]:
    """World CoM and soles of the joints ``q`` standing on ``stance`` at ``stance_xyyaw``."""
    fk = KIN.forward(q)
    frame = "l_sole" if stance == "left" else "r_sole"
    T = sole_pose(stance_xyyaw[0], stance_xyyaw[1], 0.0, stance_xyyaw[2]) @ np.linalg.inv(
        fk.pose(frame))
    return {"com": fk.com(T), "left": fk.pose("l_sole", T), "right": fk.pose("r_sole", T)}


def standing(robot: int = 1, com=(0.3, -0.1), t_s: float = 0.0) -> ComWalker:
    return ComWalker(STAND_POSE_RAD, ref(t_s, com, robot=robot), 0.0 if robot == 1 else math.pi)


def test_the_anchor_keeps_the_measured_posture() -> None:
    w = standing()
    q = w.joints(0.0)
    assert np.abs(q - STAND_POSE_RAD).max() < 1e-3 and w.failures == 0
    world = in_world(q, "left", w.feet["left"])
    assert np.allclose(world["com"][:2], [0.3, -0.1], atol=1e-4)
    assert np.allclose(world["right"][:2, 3], w.feet["right"][:2], atol=1e-4)
    fk = KIN.forward(STAND_POSE_RAD)                   # feet as measured around the CoM
    for side, frame in (("left", "l_sole"), ("right", "r_sole")):
        rel = fk.pose(frame)[:2, 3] - fk.com_in_torso_m[:2]
        assert np.allclose(w.feet[side], [0.3 + rel[0], -0.1 + rel[1], 0.0], atol=1e-9)


def test_robot_2_faces_robot_1() -> None:
    w = standing(robot=2, com=(0.8, 0.0))
    fk = KIN.forward(STAND_POSE_RAD)
    rel = fk.pose("l_sole")[:2, 3] - fk.com_in_torso_m[:2]        # ahead-left in its own frame
    assert np.allclose(w.feet["left"], [0.8 - rel[0], -rel[1], math.pi], atol=1e-9)
    assert w.feet["left"][1] < 0.0 < w.feet["right"][1]           # its left is the world's −y
    world = in_world(w.joints(0.0), "right", w.feet["right"])
    assert np.allclose(world["com"][:2], [0.8, 0.0], atol=1e-4)


def test_the_com_follows_the_reference_at_the_ramped_height_and_the_feet_stay() -> None:
    w = standing()
    feet = {s: w.feet[s].copy() for s in ("left", "right")}
    w.update(ref(1.0, (0.32, -0.09)))
    for t in np.arange(1.0, 2.0, 0.012):           # the height ramps over 1 s from the anchor
        q = w.joints(t)
    world = in_world(q, "left", feet["left"])
    assert np.allclose(world["com"], [0.32, -0.09, w.params.com_height_m], atol=5e-4)
    assert np.allclose(world["right"][:3, 3], [*feet["right"][:2], 0.0], atol=5e-4)
    assert np.allclose(world["right"][:3, 2], [0.0, 0.0, 1.0], atol=1e-3)   # flat
    assert w.failures == 0
    assert not np.allclose(q[LEG_JOINTS], STAND_POSE_RAD[LEG_JOINTS], atol=0.02)   # legs moved


def test_the_reference_is_extrapolated_by_its_velocity_for_a_bounded_time() -> None:
    w = standing()
    w.update(ref(2.0, (0.3, -0.1), vel=(0.1, -0.2)))
    assert np.allclose(w.com_target(2.05)[:2], [0.305, -0.11])
    cap = w.params.max_extrapolation_s
    assert np.allclose(w.com_target(9.0)[:2], [0.3 + 0.1 * cap, -0.1 - 0.2 * cap])
    world = in_world(w.joints(2.05), "left", w.feet["left"])
    assert np.allclose(world["com"][:2], [0.305, -0.11], atol=5e-4)


@pytest.mark.parametrize("robot", [1, 2])
def test_a_footstep_lifts_the_swing_foot_on_the_step_height_profile(robot: int) -> None:
    w = standing(robot=robot, com=(0.0, 0.0))
    swing, stance = ("left", "right") if robot == 1 else ("right", "left")
    fwd = 1.0 if robot == 1 else -1.0                    # robot 2 steps along −x (its forward)
    start, fixed = w.feet[swing].copy(), w.feet[stance].copy()
    target = start + [fwd * 0.04, 0.0, 0.0]
    side = "L" if swing == "left" else "R"
    w.update(ref(1.0, (0.0, 0.0), robot=robot, steps=[step(side, target, 0.1, 0.5)]))
    for t, s in ((1.1, 0.0), (1.2, 0.25), (1.3, 0.5), (1.4, 0.75)):
        world = in_world(w.joints(t), stance, fixed)
        h = 0.02 * 0.5 * (1 - math.cos(2 * math.pi * s))
        along = s * s * (3 - 2 * s) * 0.04 * fwd
        assert np.allclose(world[swing][:3, 3], [start[0] + along, start[1], h], atol=5e-4), t
        assert np.allclose(world[stance][:3, 3], [*fixed[:2], 0.0], atol=5e-4)
        assert w.swinging == swing
    w.joints(1.6)
    assert w.swinging is None
    assert np.allclose(w.feet[swing], target)
    world = in_world(w.joints(1.6), stance, fixed)
    assert np.allclose(world[swing][:3, 3], [*target[:2], 0.0], atol=5e-4)
    assert w.failures == 0


def test_stop_in_place_lowers_the_swing_foot_straight_down_and_freezes_the_com() -> None:
    w = standing(com=(0.0, 0.0))
    left, right = w.feet["left"].copy(), w.feet["right"].copy()
    w.update(ref(1.0, (0.0, 0.0), vel=(0.05, 0.0),
                 steps=[step("L", left + [0.04, 0, 0], 0.1, 0.5),
                        step("R", right + [0.04, 0, 0], 0.7, 1.1)]))
    q = w.joints(1.25)                                   # s = 0.375: up and moving
    at_stop = in_world(q, "right", right)
    assert at_stop["left"][2, 3] > 0.015
    com = w.com_target(1.25)
    assert w.stop_in_place(1.25, 0.1) == "left"
    assert w.stopped and w.swinging is None and w.pending == ()
    for t, s in ((1.25, 0.0), (1.275, 0.25), (1.3, 0.5), (1.35, 1.0), (1.6, 1.0), (2.5, 1.0)):
        world = in_world(w.joints(t), "right", right)
        h = at_stop["left"][2, 3] * (1.0 - s * s * (3.0 - 2.0 * s))
        assert np.allclose(world["left"][:3, 3], [*at_stop["left"][:2, 3], h], atol=5e-4), t
        assert np.allclose(world["left"][:3, :3], at_stop["left"][:3, :3], atol=5e-3), t
        assert np.allclose(world["com"], com, atol=5e-4), t      # frozen: no more velocity
        assert np.allclose(w.com_target(t), com)
        assert w.swinging is None, t                             # the right foot never lifts
    assert abs(in_world(w.joints(2.5), "right", right)["left"][2, 3]) < 5e-4
    w.update(ref(2.5, (0.1, 0.0), steps=[step("R", right + [0.04, 0, 0], 0.0, 0.4)]))
    assert w.pending == () and np.allclose(w.com_target(2.6), com)   # stopped stays stopped
    assert w.failures == 0
    with pytest.raises(ValueError):
        standing().stop_in_place(math.nan, 0.1)


def test_stop_in_place_with_both_feet_down_lowers_nothing() -> None:
    w = standing(com=(0.0, 0.0))
    w.update(ref(1.0, (0.0, 0.0), vel=(0.05, 0.0),
                 steps=[step("L", w.feet["left"] + [0.04, 0, 0], 0.3, 0.7)]))
    com = w.com_target(1.05)
    assert w.stop_in_place(1.05, 0.1) is None and w.pending == ()
    w.joints(1.5)
    assert w.swinging is None and np.allclose(w.com_target(1.5), com)


def test_a_resent_swing_is_not_stepped_twice_and_a_new_plan_replaces_the_old() -> None:
    w = standing(com=(0.0, 0.0))
    left, right = w.feet["left"].copy(), w.feet["right"].copy()
    first = step("L", left + [0.04, 0, 0], 0.1, 0.5)
    second = step("R", right + [0.08, 0, 0], 0.7, 1.1)
    w.update(ref(1.0, (0.0, 0.0), steps=[first, second]))
    w.joints(1.2)
    assert w.swinging == "left"
    # 20 ms later the server, a little behind, still sends the lifted step (lift 5 ms ahead)
    resent = step("L", left + [0.041, 0, 0], 0.005, 0.28)
    w.update(ref(1.22, (0.0, 0.0), steps=[resent, step("R", right + [0.06, 0, 0], 0.5, 0.9)]))
    assert [f.side for f in w.pending] == ["right"] and w.pending[0].x_m == pytest.approx(
        right[0] + 0.06)
    w.joints(1.6)
    assert w.swinging is None and np.allclose(w.feet["left"], left + [0.04, 0, 0])  # its own
    w.joints(1.95)
    assert w.swinging == "right"
    w.joints(2.2)
    assert w.swinging is None and np.allclose(w.feet["right"], right + [0.06, 0, 0])
    assert np.allclose(w.feet["left"], left + [0.04, 0, 0])                # not stepped again


def test_a_foot_lifts_only_from_double_support() -> None:
    w = standing(com=(0.0, 0.0))
    left, right = w.feet["left"].copy(), w.feet["right"].copy()
    w.update(ref(0.0, (0.0, 0.0), steps=[step("L", left + [0.04, 0, 0], 0.1, 0.5),
                                          step("R", right + [0.04, 0, 0], 0.3, 0.9)]))
    w.joints(0.4)
    assert w.swinging == "left"                    # the right lift (0.3 s) waits
    world = in_world(w.joints(0.45), "right", right)
    assert world["right"][2, 3] == pytest.approx(0.0, abs=5e-4)
    w.joints(0.7)                                  # lifted at 0.5 s, lands at 0.9 s: s = 0.5
    assert w.swinging == "right"
    world = in_world(w.joints(0.7), "left", left + [0.04, 0, 0])
    assert world["right"][2, 3] == pytest.approx(0.02, abs=5e-4)


def test_non_finite_references_are_refused() -> None:
    nan = float("nan")
    bad = [com_command((nan, 0.0)), com_command((0.0, 0.0), vel=(0.0, float("inf"))),
           com_command((0.0, 0.0), steps=[step("L", (nan, 0.0, 0.0), 0.1, 0.5)]),
           com_command((0.0, 0.0), joints=[nan] * 25),
           com_command((0.0, 0.0), steps=[step("L", (0.0, 0.0, 0.0), 0.5, 0.5)])]
    for cmd in bad:
        with pytest.raises(ValueError):
            ComReference.from_command(cmd, 0.0)
    cmd = com_command((0.0, 0.0))
    cmd.com_ref = None
    with pytest.raises(ValueError):
        ComReference.from_command(cmd, 0.0)
    with pytest.raises(ValueError):
        ComWalker(np.full(25, nan), ref(0.0, (0.0, 0.0)), 0.0)


def test_an_unreachable_reference_keeps_the_last_finite_joints_and_is_counted() -> None:
    w = standing()
    good = w.joints(0.0)
    w.update(ref(0.1, (0.8, -0.1)))                # the CoM half a metre ahead of the feet
    for t in (0.1, 0.12, 0.14):
        q = w.joints(t)
        assert np.array_equal(q, good) and np.isfinite(q).all()
    assert w.failures == 3 and w.last_error.startswith("unreachable")
    w.update(ref(0.2, (0.31, -0.1)))
    q = w.joints(0.2)
    assert w.failures == 3 and not np.array_equal(q, good)
    assert np.allclose(in_world(q, "left", w.feet["left"])["com"][:2], [0.31, -0.1], atol=5e-4)


def test_a_posture_not_standing_on_both_feet_is_no_anchor() -> None:
    q = STAND_POSE_RAD.copy()
    q[[9, 10, 11]] = (-0.9, 1.6, -0.7)             # left hip, knee, ankle pitch: foot lifted
    with pytest.raises(ValueError, match="not standing"):
        anchor_feet(KIN.forward(q), np.zeros(2), 0.0)


def test_arm_joint_targets_in_the_command_set_the_arms_and_the_hands() -> None:
    w = standing()
    arms = STAND_POSE_RAD.copy()
    arms[2:7] = (1.0, 0.3, -1.2, -0.8, 0.2)              # left arm …
    arms[18:23] = (1.0, -0.3, 1.2, 0.8, -0.2)            # … and the right one, mirrored
    arms[[0, 1, 23, 24]] = (0.2, -0.1, 0.7, 0.6)         # head and hands
    arms[LEG_JOINTS] = 0.0                               # ignored: the legs are the IK's
    w.update(ref(0.1, (0.3, -0.1), joints=arms))
    q = w.joints(0.1)
    assert np.allclose(q[UPPER_JOINTS], arms[UPPER_JOINTS], atol=1e-6)
    world = in_world(q, "left", w.feet["left"])
    assert np.allclose(world["com"][:2], [0.3, -0.1], atol=5e-4)   # the arms' mass included
    assert np.all(q >= LO - 1e-9) and np.all(q <= HI + 1e-9) and w.failures == 0


def hands_in_torso(q: np.ndarray) -> np.ndarray:
    fk = KIN.forward(q)
    return np.array([fk.pose("l_hand")[:3, 3], fk.pose("r_hand")[:3, 3]])


@pytest.mark.parametrize("robot", [1, 2])
def test_the_hand_offset_moves_both_hands_in_the_torso_frame_and_is_held(robot: int) -> None:
    com = (0.3, -0.1) if robot == 1 else (0.8, 0.0)
    w = standing(robot=robot, com=com)
    home = hands_in_torso(w.joints(0.0))
    offset = np.array([0.02, -0.01, 0.015])           # forward, to its right, up (own frame)
    w.update(ref(0.1, com, robot=robot, hand=offset))
    assert np.allclose(w.hand_offset_m, offset)
    for t in (0.1, 0.2, 0.3):                         # held between commands
        q = w.joints(t)
        assert np.allclose(hands_in_torso(q) - home, offset, atol=2e-4), t
        world = in_world(q, "left", w.feet["left"])
        assert np.allclose(world["com"][:2], com, atol=5e-4)      # the CoM stays put
    assert w.failures == 0
    w.update(ref(0.4, com, robot=robot))              # a command without one: no displacement
    assert np.allclose(hands_in_torso(w.joints(0.4)), home, atol=2e-4)
    assert not w.hand_offset_m.any()


def test_a_bad_hand_offset_is_refused() -> None:
    for hand in ((float("nan"), 0.0, 0.0), (0.0, 0.0, 0.2), (0.0, float("inf"), 0.0)):
        with pytest.raises(ValueError, match="hand_offset_m"):
            ComReference.from_command(com_command((0.0, 0.0), hand=hand), 0.0)
