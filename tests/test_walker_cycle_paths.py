"""The com-mode walker's per-cycle shortcuts give what the general code gives, to the bit.

A torso rotation about z filled in place against its nested-list array; a reference made in
one step against its dataclass constructor; the hand points kept per reference against the sum
each cycle made, through new offsets, the same offset again, new upper-body joints and a stop;
a standing foot's sole pose kept while the foot's bytes are against the pose made each cycle;
the IK's soles and their mean yaw kept while the sole poses are the same against those each
cycle made.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robots.backends.mock import STAND_POSE_RAD
from robots.com_reference import ComReference
from robots.com_walker import ComWalker
from robots.kinematics import rot_z
from robots.nao_joints import JOINT_INDEX
from robots.swing import sole_pose
from robots.wire import schemas


def _command(pos, hand=None, joints=None, steps=(), heading=None) -> schemas.RobotCommand:
    return schemas.RobotCommand(
        robot=1, seq=1, stamp_s=1.0, valid_until_s=1.1, mode="com",
        com_ref=schemas.ComRef(pos_m=tuple(pos), vel_m_s=(0.01, -0.02), acc_m_s2=(0.1, 0.0),
                               heading_rad=heading),
        footsteps=list(steps), joint_pos_rad=None if joints is None else list(joints),
        hand_offset_m=None if hand is None else tuple(hand))


def test_rot_z_is_the_nested_array() -> None:
    rng = np.random.default_rng(3)
    for a in [0.0, -0.0, math.pi, -math.pi, 1e-300, math.nan, *rng.normal(0, 4, 200)]:
        c, s = math.cos(a), math.sin(a)
        ref = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        assert rot_z(a).tobytes() == ref.tobytes()
    assert rot_z(0.3) is not rot_z(0.3)                     # a new array each call


def test_reference_is_the_constructors() -> None:
    step = schemas.Footstep(side="L", x_m=0.05, y_m=0.05, yaw_rad=0.1, t_s=0.6, lift_t_s=0.2)
    q = np.array(STAND_POSE_RAD)
    for cmd, offset in ((_command((0.3, -0.1)), True),
                        (_command((0.3, -0.1), hand=(0.01, 0.0, -0.02), steps=[step]), True),
                        (_command((0.3, -0.1), hand=(0.01, 0.0, -0.02)), False),
                        (_command((0.0, 0.0), joints=q, heading=math.pi), True)):
        got = ComReference.from_command(cmd, 2.5, hand_offset=offset)
        made = ComReference(**{f.name: getattr(got, f.name) for f in dataclasses.fields(got)})
        assert type(got) is ComReference
        for f in dataclasses.fields(ComReference):
            a, b = getattr(got, f.name), getattr(made, f.name)
            assert type(a) is type(b) and (a.tobytes() == b.tobytes() and a.dtype == b.dtype
                                           if isinstance(a, np.ndarray) else a == b)
        assert vars(got).keys() == vars(made).keys()        # the same fields, in order
        assert list(vars(got)) == [f.name for f in dataclasses.fields(ComReference)]


def test_kept_hand_points_are_each_cycles_sum() -> None:
    q = np.array(STAND_POSE_RAD)
    w = ComWalker(q, ComReference.from_command(_command((0.3, -0.1)), 0.0), 0.0)
    raised = q.copy()
    raised[JOINT_INDEX["LShoulderPitch"]] -= 0.2
    cmds = [_command((0.3, -0.1), hand=(0.02, -0.01, 0.0)), _command((0.3, -0.1)),
            _command((0.3, -0.1), hand=(-0.0, 0.0, 0.03), joints=raised),
            _command((0.3, -0.1), hand=(0.01, 0.01, 0.01)),
            _command((0.3, -0.1), hand=(0.01, 0.01, 0.01)),             # the same offset again
            _command((0.3, -0.1), hand=(0.01, 0.01, 0.01), joints=q),   # new hands, same offset
            _command((0.3, -0.1), hand=(0.01, 0.01, -0.0)), _command((0.3, -0.1), hand=(0.01, 0.01, 0.0))]
    for i, cmd in enumerate(cmds):
        w.update(ComReference.from_command(cmd, 0.1 * (i + 1)))
        w.joints(0.1 * (i + 1) + 0.05)
        made = w._hands + w._ref.hand_offset_m
        assert w._hand_points.tobytes() == made.tobytes()
        left, right = w.hand_targets()
        assert left.tobytes() == (w._hands[0] + w._ref.hand_offset_m).tobytes()
        assert right.tobytes() == (w._hands[1] + w._ref.hand_offset_m).tobytes()
        left += 1.0                                          # the caller's copies
        assert w._hand_points.tobytes() == made.tobytes()
    w.stop_in_place(1.0, 0.2)                                # stopped: references ignored
    kept = w._hand_points.copy()
    w.update(ComReference.from_command(_command((0.3, -0.1), hand=(0.04, 0.0, 0.0)), 1.1))
    assert w._hand_points.tobytes() == kept.tobytes()
    assert w._hand_points.tobytes() == (w._hands + w._ref.hand_offset_m).tobytes()


def _stepping_walker() -> tuple[ComWalker, float]:
    """A standing walker whose left foot steps 4 cm forward (lift 0.1 s, land 0.5 s), and the
    foot's x before it (m)."""
    q = np.array(STAND_POSE_RAD)
    w = ComWalker(q, ComReference.from_command(_command((0.3, -0.1)), 0.0), 0.0)
    x, y, yaw = w.feet["left"].tolist()
    step = schemas.Footstep(side="L", x_m=x + 0.04, y_m=y, yaw_rad=yaw + 0.05, t_s=0.5,
                            lift_t_s=0.1)
    w.update(ComReference.from_command(_command((0.3, -0.1), steps=[step]), 0.0))
    return w, x


def test_kept_standing_soles_are_each_cycles_pose() -> None:
    """A standing foot's kept sole pose is ``sole_pose`` of the foot now, to the bit: through a
    step's lift-off and landing, a foot changed in place (its sign of zero too), read only."""
    w, x = _stepping_walker()

    def check() -> None:
        for side in ("left", "right"):
            if w.swinging == side:
                continue
            fx, fy, fyaw = w.feet[side].tolist()
            got = w.sole_pose(side)
            assert got.tobytes() == sole_pose(fx, fy, 0.0, fyaw).tobytes()
            assert not got.flags.writeable

    seen = set()
    for t in np.arange(0.0, 0.8, 0.05):
        w.joints(float(t))
        seen.add(w.swinging)
        check()
    assert seen == {None, "left"} and w.feet["left"][0] == x + 0.04      # lifted and landed
    w.feet["right"][1] = -0.0                                # changed in place
    check()
    w.feet["right"][1] = 0.0
    check()


def test_kept_ik_soles_are_each_cycles() -> None:
    """The IK's soles and their mean yaw, kept while the sole poses are the same arrays, are
    the poses and the yaw of each cycle, to the bit: standing, through a step's lift-off, swing
    and landing, a standing foot changed in place."""
    w, _ = _stepping_walker()

    def check(t: float) -> None:
        w.joints(t)
        left, right = w.sole_pose("left"), w.sole_pose("right")
        assert w._soles.tobytes() == np.array([left, right]).tobytes()
        assert w._soles_of[2] == math.atan2(left[1, 0] + right[1, 0], left[0, 0] + right[0, 0])

    seen = set()
    for t in np.arange(0.0, 0.8, 0.025):
        check(float(t))
        seen.add(w.swinging)
    assert seen == {None, "left"}
    w.feet["right"][1] += 0.01                               # changed in place
    check(0.8)
