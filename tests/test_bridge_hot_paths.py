"""The robot side's per-cycle shortcuts give what the general code gives, to the bit.

A bridge cycle's checks and small sums run on Python floats or in one compiled call where the
general path makes several numpy calls: the IK's one-call target check against its checks one by
one, the FSR totals, clips and CoPs against ``np.clip`` and numpy's sums, a sole's pose against
its nested-list array, the send's finiteness and range checks, a command's stiffness
array made once per command against one made each cycle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots import bridge_state
from robots.backends.base import (
    FSR_POS_LEFT_M,
    FSR_POS_RIGHT_M,
    Backend,
    BackendError,
    SensorFrame,
    all_finite,
    cop_floats,
    cop_from_fsr,
    fsr_total_n,
)
from robots.backends.mock import MockBackend
from robots.bridge import Bridge, BridgeConfig
from robots.bridge_targets import JOINT_HI_RAD, JOINT_LO_RAD, JOINT_VEL_MAX_RAD_S, JointTargets
from robots.fall_detector import sample_of
from robots.force_observer import hand_force_xy_n, hand_force_z_n, stance_geometry
from robots.ik import NaoIK, _mean_yaw_error
from robots.ik_samples import sample_walking_target
from robots.kinematics import default_kinematics
from robots.swing import sole_pose
from robots.wire import schemas


def test_all_finite_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    for values in ([], [1.0, 2.0], [1e308, 1e308], [math.inf], [-math.inf, math.inf],
                   [math.nan, 0.0], rng.normal(size=25).tolist()):
        assert all_finite(values) == bool(np.isfinite(np.array(values, dtype=float)).all())


def test_sums_and_clips_are_numpys() -> None:
    rng = np.random.default_rng(1)
    for _ in range(2000):
        fsr = rng.normal(size=8) * rng.uniform(0.0, 80.0)
        cop_l, cop_r, f_l, f_r = cop_from_fsr(fsr)
        assert f_l == float(np.clip(fsr[:4], 0.0, None).sum())
        assert f_r == float(np.clip(fsr[4:], 0.0, None).sum())
        s = sample_of(0.5, fsr[:2], fsr[:3], fsr, None)
        assert s.fsr_total_n == float(np.clip(fsr, 0.0, None).sum())
        force = hand_force_z_n(np.abs(fsr) + 10.0, 1.0)
        total = float(np.clip(np.abs(fsr) + 10.0, 0.0, None).sum())
        assert force == float(np.clip(total - 9.81, -1e3, 1e3))


def test_fsr_totals_and_cops_are_numpys() -> None:
    """The FSR total's pairwise float sum and the CoPs of one clip are numpy's, to the bit."""
    rng = np.random.default_rng(4)
    for k in range(20000):
        fsr = rng.normal(size=8) * 10.0 ** rng.uniform(-3.0, 3.0, size=8)
        if k % 5 == 0:
            fsr[rng.integers(0, 8, size=3)] = rng.choice([0.0, -0.0, 1.0])
        clipped = np.clip(fsr, 0.0, None)
        assert fsr_total_n(fsr) == float(clipped.sum())
        cop_l, cop_r, f_l, f_r = cop_from_fsr(fsr)
        for cop, part, pos in ((cop_l, clipped[:4], FSR_POS_LEFT_M),
                               (cop_r, clipped[4:], FSR_POS_RIGHT_M)):
            if cop is None:
                assert part.sum() < 1.0
            else:
                assert cop.tobytes() == (np.clip(part, 0.0, None) @ pos / part.sum()).tobytes()
    assert fsr_total_n(np.arange(5.0) - 1.0) == 6.0          # not eight: numpy's sum
    strided = np.arange(16.0)[::2] - 3.0                      # eight, not contiguous
    assert fsr_total_n(strided) == float(np.clip(strided, 0.0, None).sum())
    assert cop_floats(strided.tolist() + [9.0]) == cop_floats(strided.copy())   # its first eight
    with pytest.raises(ValueError):
        cop_floats(np.ones(7))


def test_sole_pose_is_the_nested_array() -> None:
    for x, y, z, yaw in ((0.1, -0.05, 0.02, 0.3), (0.0, 0.0, 0.0, 0.0), (1.0, 2.0, 0.0, -2.9)):
        c, s = math.cos(yaw), math.sin(yaw)
        ref = np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, z],
                        [0.0, 0.0, 0.0, 1.0]])
        assert sole_pose(x, y, z, yaw).tobytes() == ref.tobytes()


def test_limited_is_clipped() -> None:
    """The compiled limits are np.clip's, to the bit: signed zeros meeting each other (a hand's
    0.0 bound, a last target one step away), NaNs and bounds in every position."""
    rng = np.random.default_rng(2)
    out = JointTargets()
    for trial in range(400):
        dt = (0.0, 0.004, 0.02, 1.0)[trial % 4]
        out.q_rad, out.k, out.t_s = rng.uniform(-1.0, 1.0, 25), np.full(25, 0.5), 1.0
        q, k = rng.uniform(-3.0, 3.0, 25), rng.uniform(-0.5, 1.5, 25)
        step = JOINT_VEL_MAX_RAD_S * float(np.clip((1.0 + dt) - 1.0, 1e-3, 0.05))
        at = rng.integers(0, 25, size=6)
        q[at[:3]] = rng.choice([-0.0, 0.0, math.nan], size=3)
        out.q_rad[at[3]] = step[at[3]]                 # its lower step bound is 0.0
        q[at[3]] = rng.choice([-0.0, 0.0])
        q[at[4]], q[at[5]] = JOINT_LO_RAD[at[4]], JOINT_HI_RAD[at[5]]
        k[at[:4]] = rng.choice([-0.0, 0.0, 1.0, math.nan], size=4)
        got_q, got_k = out.limited(q, k, 1.0 + dt)
        want = np.clip(np.clip(q, out.q_rad - step, out.q_rad + step), JOINT_LO_RAD, JOINT_HI_RAD)
        assert got_q.tobytes() == want.tobytes()
        assert got_k.tobytes() == np.clip(k, 0.0, 1.0).tobytes()
    ints = np.ones(25, dtype=np.int64)                 # not float64: converted, then limited
    assert out.limited(out.q_rad, ints, 2.0)[1].tobytes() == np.ones(25).tobytes()
    with pytest.raises(ValueError):
        out.limited(np.zeros(24), np.zeros(25), 2.0)


def test_state_vectors_are_clipped_as_np_clip() -> None:
    """The state message's one compiled clip of its vectors is numpy's minimum of maximum of
    each, to the bit (signed zeros on a 0.0 bound, NaNs, values on the bounds), and takes lists,
    other dtypes and absent targets or hands' force."""
    rng = np.random.default_rng(6)
    a_max, f_max = bridge_state.ANGLE_MAX_RAD, bridge_state.FORCE_MAX_N

    def clip(a: np.ndarray, lo: float, hi: float) -> bytes:
        return np.minimum(np.maximum(a, lo), hi).tobytes()

    for _ in range(2000):
        q, k, targets = rng.uniform(-8.0, 8.0, (3, 25))
        hand = rng.uniform(-2e3, 2e3, 3)
        for a in (q, k, targets):
            a[rng.integers(0, 25, size=5)] = rng.choice([-0.0, 0.0, math.nan, 1.0, 6.28], size=5)
        hand[rng.integers(0, 3)] = rng.choice([-0.0, math.nan, 1e3, -1e3])
        frame = SensorFrame(0.0, q, k, hand_force_n=hand)
        got = [np.array(v) for v in bridge_state._in_ranges(frame, targets)]
        assert [g.tobytes() for g in got] == [
            clip(q, -a_max, a_max), clip(k, 0.0, 1.0), clip(targets, -a_max, a_max),
            clip(hand, -f_max, f_max)]
    frame = SensorFrame(0.0, [2, -7], np.array([2, -1]))
    assert bridge_state._in_ranges(frame, None) == ([2.0, -6.28], [1.0, 0.0], None, None)


def test_held_targets_with_a_commands_same_stiffness_limit_as_the_long_way() -> None:
    """The held joints with a fresh stiffness array equal to the last one sent take the
    shortcut and give what limiting them gives (signed zeros and the bounds among them)."""
    rng = np.random.default_rng(5)
    frame = SensorFrame(0.0, rng.uniform(-1.0, 1.0, 25), rng.uniform(-0.5, 1.5, 25))
    frame.joint_stiffness[:4] = -0.0, 0.0, 1.0, 1.5
    out = JointTargets()
    for cycle in range(4):
        q, k = out.held(frame, 0.01 * cycle)
        stiffness = np.array(frame.joint_stiffness.tolist() if cycle == 0 else out.k.tolist())
        shortcut = out._unchanged(q, stiffness)
        got_q, got_k = out.limited(q, stiffness, 0.01 * cycle + 0.004)
        assert shortcut == (cycle > 0)
        step = JOINT_VEL_MAX_RAD_S * 0.01
        want = np.clip(np.clip(q, out.q_rad - step, out.q_rad + step), JOINT_LO_RAD, JOINT_HI_RAD)
        assert got_q.tobytes() == want.tobytes()
        assert got_k.tobytes() == np.clip(stiffness, 0.0, 1.0).tobytes()
        out.sent(got_q, got_k, 0.01 * cycle + 0.004)


@pytest.mark.parametrize("world", [False, True])
def test_ik_one_call_check_solves_as_the_long_way(world: bool) -> None:
    """The same target as C-contiguous float64 arrays (the one-call check) and as lists (the
    checks one by one) gives the same solution, to the bit."""
    ik, rng = NaoIK(), np.random.default_rng(3)
    for _ in range(5):
        t = sample_walking_target(rng)
        if world:
            hands = np.array([t.l_hand_in_torso_m, t.r_hand_in_torso_m]) + [0.0, 0.0, 0.3]
            t = type(t)(t.l_sole_in_world, t.r_sole_in_world, None, None,
                        com_in_world_m=t.com_in_world_m, torso_rot_in_world=t.torso_rot_in_world,
                        hands_in_world_m=hands, balance_hip_yaw=True)
        listed = type(t)(*(None if v is None else (np.asarray(v).tolist()
                                                   if isinstance(v, np.ndarray) else v)
                           for v in (getattr(t, f) for f in t.__dataclass_fields__)))
        a, b = ik.solve(t), ik.solve(listed)
        assert a.q.tobytes() == b.q.tobytes()
        assert a.torso_in_world.tobytes() == b.torso_in_world.tobytes()
        assert a.com_err_m == b.com_err_m


def test_kernel_yaw_error_is_numpys() -> None:
    """The kernel's mean sole yaw error is within 1e-12 rad of numpy's (the balancing keeps a
    result on the kernel's only when it is within the tolerance by 1e-9 rad more)."""
    ik, rng = NaoIK(), np.random.default_rng(5)
    diffs = []
    for _ in range(300):
        t = sample_walking_target(rng, foot_yaw_spread_rad=0.3, torso_pitch_max_rad=0.2)
        res = ik.solve(t)
        soles = np.array((t.l_sole_in_world, t.r_sole_in_world))
        diffs.append(res.sole_yaw_err_rad - _mean_yaw_error(res, soles))
    assert np.isfinite(diffs).all() and np.abs(diffs).max() < 1e-12


def test_ik_one_call_check_refuses_as_the_long_way() -> None:
    ik, rng = NaoIK(), np.random.default_rng(4)
    t = sample_walking_target(rng)
    bad = t.l_sole_in_world.copy()
    bad[0, 3] = math.nan
    with pytest.raises(ValueError, match="l_sole_in_world contains NaN"):
        ik.solve(type(t)(bad, t.r_sole_in_world, t.l_hand_in_torso_m, t.r_hand_in_torso_m,
                         com_in_world_m=t.com_in_world_m))
    tilted = t.r_sole_in_world.copy()
    tilted[:3, :3] *= 1.1
    with pytest.raises(ValueError, match="r_sole_in_world: the 3x3 block is not a rotation"):
        ik.solve(type(t)(t.l_sole_in_world, tilted, t.l_hand_in_torso_m, t.r_hand_in_torso_m,
                         com_in_world_m=t.com_in_world_m))
    with pytest.raises(ValueError, match="com_in_world_m contains NaN"):
        ik.solve(type(t)(t.l_sole_in_world, t.r_sole_in_world, t.l_hand_in_torso_m,
                         t.r_hand_in_torso_m, com_in_world_m=np.array([0.0, math.inf, 0.2])))


class _Recorder(Backend):
    name = "recorder"

    def __init__(self, arrays: bool) -> None:
        self.writes_arrays = arrays
        self.written: list[tuple[object, object]] = []

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def read(self, timeout_s: float) -> SensorFrame:
        raise BackendError("no frames")

    def _write(self, positions, stiffness) -> None:
        self.written.append((positions, stiffness))


@pytest.mark.parametrize("arrays", [False, True])
def test_send_checks_then_writes_lists_or_arrays(arrays: bool) -> None:
    b = _Recorder(arrays)
    q, k = np.linspace(-1.0, 1.0, 25), np.full(25, 0.7)
    b.send(q, k)
    pos, stiff = b.written[-1]
    assert isinstance(pos, np.ndarray if arrays else list)
    assert np.asarray(pos).tobytes() == q.tobytes() and np.asarray(stiff).tobytes() == k.tobytes()
    for bad_q, bad_k in ((np.full(25, math.nan), k), (q, np.full(25, math.inf)),
                         (np.full(25, 1e308), np.full(25, 1.5)), (q, np.full(25, -0.1))):
        with pytest.raises(BackendError):
            b.send(bad_q, bad_k)
    b.send(np.full(25, 1e308), k)          # finite, though its sum overflows
    assert len(b.written) == 2


def test_a_commands_stiffness_is_its_array_made_once() -> None:
    """The active command's stiffness is ``np.array(cmd.stiffness)`` to the bit, made once for
    the command, anew for the next one (equal values or not), None without one."""
    modes = Bridge(MockBackend(), BridgeConfig(1)).modes
    assert modes.stiffness() is None

    def joints(seq: int, stiffness: list[float] | None) -> schemas.RobotCommand:
        return schemas.RobotCommand(robot=1, seq=seq, stamp_s=1.0, valid_until_s=1.1,
                                    mode="joints", joint_pos_rad=[0.0] * 25, stiffness=stiffness)

    values = [0.9] * 24 + [-0.0]
    modes.active = first = joints(1, values)
    k = modes.stiffness()
    assert k.dtype == np.float64 and k.tobytes() == np.array(first.stiffness).tobytes()
    assert modes.stiffness() is k
    modes.active = joints(2, list(values))
    again = modes.stiffness()
    assert again is not k and again.tobytes() == k.tobytes()
    modes.active = joints(3, None)
    assert modes.stiffness() is None
    modes.active = first
    assert modes.stiffness().tobytes() == k.tobytes()
    modes.end_motion()
    assert modes.stiffness() is None


def test_horizontal_hand_force_from_a_stance_is_the_fk_poses_arithmetic() -> None:
    """The force observer's F_h from a posture's stance geometry (its FK's poses read once, the
    feet's CoP in one compiled pass) is eq. 2 inverted on the FK's poses and the FSRs' CoPs
    as arrays with numpy, to the bit."""
    rng = np.random.default_rng(8)
    kin = default_kinematics()
    for _ in range(1000):
        fk = kin.forward(rng.uniform(-0.3, 0.3, 25))
        fsr = rng.uniform(0.0, 40.0, 8)
        fsr[rng.integers(0, 8, size=4) if rng.random() < 0.3 else []] = 0.0
        mass = rng.uniform(3.0, 6.0)
        cop_l, cop_r, f_l, f_r = cop_from_fsr(fsr)
        total, weight = f_l + f_r, mass * 9.81
        p = np.zeros(3)
        for cop, force, sole in ((cop_l, f_l, "l_sole"), (cop_r, f_r, "r_sole")):
            if cop is not None:
                t = fk.pose(sole)
                p = p + (force / total) * (t[:3, :3] @ np.array([*cop, 0.0]) + t[:3, 3])
        c = fk.com_in_torso_m
        h = 0.5 * (fk.pose("l_hand")[:3, 3] + fk.pose("r_hand")[:3, 3])
        carried = max(0.0, total - weight)
        want = (total * (p[:2] - c[:2]) - carried * (h[:2] - c[:2])) / (c[2] - p[2])
        got = hand_force_xy_n(fsr, stance_geometry(fk), mass, 9.81)
        if total < 0.5 * weight or not c[2] - p[2] > 0.05:
            assert got is None
        else:
            assert got == tuple(np.clip(want, -1e3, 1e3).tolist())
