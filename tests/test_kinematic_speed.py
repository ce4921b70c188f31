"""The kinematic plant's and the bridge's shortcuts give what the long way gives, to the bit."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from controller.footsteps import Footstep
from robots.backends.base import FSR_POS_LEFT_M, FSR_POS_RIGHT_M, Backend, SensorFrame
from robots.backends.sim import _SPLIT, _SPLITS, SimBackend, SimClock, feet_fsr, fsr_from_cop
from robots.bridge_targets import JOINT_HI_RAD, JOINT_LO_RAD, JOINT_VEL_MAX_RAD_S, JointTargets
from robots.ik import IKResult, IKTarget, NaoIK
from robots.ik_samples import sample_walking_target
from robots.sim import RobotSnapshot, SimPair, SimSnapshot
from robots.sim_body import BodyCommand, RobotBody, validate_command
from robots.sim_monitors import MonitorState
from robots.sim_params import DisturbanceParams, SimParams
from robots.sim_sensors import quantize_encoder
from robots.swing import absolute_footsteps, sole_pose, swing_sole_pose
from robots.wire import schemas


def _reference_fsr(cop: np.ndarray, force_n: float, pos: np.ndarray) -> np.ndarray:
    """fsr_from_cop as numpy wrote it (np.maximum, f.sum(), f * scale)."""
    x, y = float(cop[0]), float(cop[1])
    if not force_n > 0.0 or not (math.isfinite(x) and math.isfinite(y)):
        return np.zeros(4)
    f = np.maximum(_SPLIT[id(pos)] @ (x * force_n, y * force_n, force_n), 0.0)
    total = f.sum()
    return f * (force_n / total) if total > 0.0 else np.full(4, force_n / 4)


def test_the_fsr_split_is_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    for _ in range(20000):
        cop = rng.normal(0.0, 0.08, 2)
        force = float(rng.choice([0.0, -1.0, float(rng.uniform(0.0, 60.0))]))
        for pos in (FSR_POS_LEFT_M, FSR_POS_RIGHT_M):
            new, ref = fsr_from_cop(cop, force, pos), _reference_fsr(cop, force, pos)
            assert new.tobytes() == ref.tobytes()
    assert fsr_from_cop(np.array([math.nan, 0.0]), 10.0, FSR_POS_LEFT_M).tolist() == [0.0] * 4


def test_the_feet_pass_is_fsr_from_cop_in_the_ankle_frames_to_the_bit() -> None:
    rng = np.random.default_rng(13)
    for n in range(5000):
        feet = np.tile(np.eye(4), (2, 1, 1))
        for k in (0, 1):
            feet[k, :3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0] if n % 2 else \
                sole_pose(0.0, 0.0, 0.0, float(rng.normal()))[:3, :3]
            feet[k, :3, 3] = rng.normal(size=3) * 0.2
        contact = (bool(rng.random() < 0.8), bool(rng.random() < 0.8))
        cops = feet[:, :2, 3] + rng.normal(size=(2, 2)) * 0.05
        cops[rng.random(2) < 0.1] = math.nan
        force = float(rng.choice([0.0, -1.0, float(rng.uniform(0.0, 60.0))]))
        ref = np.zeros(8)
        for k, pos in enumerate((FSR_POS_LEFT_M, FSR_POS_RIGHT_M)):
            if contact[k]:
                local = feet[k, :2, :2].T @ (cops[k] - feet[k, :2, 3])
                ref[4 * k:4 * k + 4] = fsr_from_cop(local, force, pos)
        assert feet_fsr(feet, contact, cops, force, _SPLITS).tobytes() == ref.tobytes()


def _fields(obj: object) -> set[str]:
    return {f.name for f in dataclasses.fields(obj)}


def test_frozen_results_hold_every_field() -> None:
    sim = SimPair()
    sim.step()
    snap = sim.state()
    assert set(vars(snap)) == _fields(SimSnapshot)
    assert all(set(vars(r)) == _fields(RobotSnapshot) for r in snap.robots)
    res = sim.bodies[0].ik_result
    assert isinstance(res, IKResult) and set(vars(res)) == _fields(IKResult)
    assert set(vars(res.fk)) == _fields(res.fk)
    checked, _ = validate_command(BodyCommand(com_pos_m=np.zeros(2)), 0)
    assert set(vars(checked)) == _fields(BodyCommand)
    assert dataclasses.replace(checked, com_vel_m_s=np.ones(2)).com_vel_m_s.tolist() == [1, 1]
    assert all(set(vars(m)) == _fields(MonitorState) for m in sim.monitors)
    wire = schemas.Footstep(side="L", x_m=0.1, y_m=0.2, yaw_rad=0.3, t_s=0.9)
    (step,) = absolute_footsteps([wire], 0, 1.0)
    assert set(vars(step)) == _fields(Footstep) and step == Footstep(0, "left", 0.1, 0.2, 0.3,
                                                                     1.5, 1.9)
    clock = SimClock(sim)
    backend = SimBackend(clock, 1)
    backend.open()
    sent: list[BodyCommand] = []
    sim.apply_command = lambda robot, cmd: sent.append(cmd)
    backend.motion(None, [0.0, 0.0], [0.1, 0.0])
    assert set(vars(sent[0])) == _fields(BodyCommand)
    checked, _ = validate_command(sent[0], 0)        # the wire's values, made arrays here
    assert checked.com_vel_m_s.tolist() == [0.1, 0.0] and sent[0].footsteps is None


def test_the_snapshot_is_made_of_the_bodies_state() -> None:
    sim = SimPair()
    for _ in range(30):
        sim.step()
    snap = sim.state()
    for b, r in zip(sim.bodies, snap.robots):
        cw = b.com_world
        assert r.com_pos_m.tolist() == [*cw[0].tolist(), b.com_height_m]
        assert r.com_vel_m_s.tobytes() == cw[1].tobytes()
        assert r.com_acc_m_s2.tobytes() == cw[2].tobytes()
        assert r.feet_in_world.tobytes() == np.array([b.foot_pose(s) for s in
                                                      ("left", "right")]).tobytes()
        r.feet_in_world[:] = 0.0                     # a copy: the body's are untouched
        assert b.feet_in_world().any()
    c, s = math.cos(sim.object_yaw_rad), math.sin(sim.object_yaw_rad)
    obj = np.eye(4)
    obj[:2, :2] = [[c, -s], [s, c]]
    obj[:3, 3] = sim.object_pos
    assert snap.object_in_world.tobytes() == obj.tobytes()
    assert snap.object_in_world.flags.c_contiguous and snap.object_in_world.flags.writeable
    assert snap.would_have_fallen is any(mo.would_have_fallen for mo in sim.monitors)
    load = sim.object_pos + sim.load_x_on_table_m * np.array([c, s, 0.0])
    assert snap.load_position_m.tobytes() == load.tobytes()


def test_the_kept_truth_inputs_are_the_ones_made_again() -> None:
    """The load's share and masses and the bodies' stacked offsets the truth pass is given
    are, tick after tick, what they would be made again: through a slip, a landing error, a
    new load and new disturbance parameters."""
    sim = SimPair(SimParams(disturbances=DisturbanceParams(step_error_m=(0.01, 0.0))))
    sim.apply_command(0, BodyCommand(footsteps=(Footstep(0, "left", 0.05, 0.05, 0.0, 0.1, 0.4),)))
    for k in range(60):
        if k == 10:
            sim.slip(1, 0.02, -0.01)
        if k == 20:
            sim.set_load(2.5, 0.05)
        if k == 30:
            sim.set_disturbances(DisturbanceParams(latency_ticks=1))
        sim.step()
        kept = (*sim._load(), *sim._stacked())
        sim._load_of = sim._stacked_of = None
        made = (*sim._load(), *sim._stacked())
        assert [np.asarray(a).tobytes() for a in kept] == [np.asarray(a).tobytes() for a in made]
    assert sim.bodies[0].offset_m.any() and sim.bodies[1].offset_m.any()


def test_the_heading_is_the_circular_mean_as_sum_adds_it() -> None:
    """RobotBody.heading_rad's sums are sum()'s, from 0 left to right, to the bit: signed
    zeros and opposite yaws among the soles'."""
    rng = np.random.default_rng(6)
    body = RobotBody(0, 0.0, np.zeros(2), {"left": np.zeros(2), "right": np.zeros(2)})
    for k in range(3000):
        yaws = rng.uniform(-4.0, 4.0, 2) if k % 4 else rng.choice([0.0, -0.0, math.pi, -math.pi], 2)
        for side, yaw in zip(("left", "right"), yaws.tolist()):
            body.feet[side][2] = yaw
        expected = math.atan2(sum(math.sin(y) for y in yaws.tolist()),
                              sum(math.cos(y) for y in yaws.tolist()))
        assert np.array(body.heading_rad()).tobytes() == np.array(expected).tobytes()


def test_the_encoders_are_read_again_when_the_joints_change() -> None:
    sim = SimPair()
    for _ in range(6):
        sim.step()
        for i, b in enumerate(sim.bodies):
            ref = quantize_encoder(b.q)
            assert sim.measured_joints(i).tobytes() == ref.tobytes()


def test_a_kept_swing_pose_is_the_pose_made_again() -> None:
    sim = SimPair()
    body = sim.bodies[0]
    x, y, yaw = body.feet["left"].tolist()
    body.apply(BodyCommand(footsteps=(Footstep(0, "left", x + 0.04, y, yaw + 0.1, 0.05, 0.45),)))

    def made() -> np.ndarray:
        sw = body.swing["left"]
        end = (sw.step.x_m + body.offset_m[0], sw.step.y_m + body.offset_m[1], sw.step.yaw_rad)
        s = (body._t - sw.step.lift_s) / (sw.step.land_s - sw.step.lift_s)
        return swing_sole_pose(sw.start, end, s, body.step_height_m)

    swung = 0
    for k in range(20):
        sim.step()
        if k == 8:
            sim.slip(0, 0.01, -0.02)
        if body.swing["left"] is not None:
            swung += 1
            for _ in range(2):                         # made, then kept
                assert body.foot_pose("left").tobytes() == made().tobytes()
            assert body.feet_in_world()[0].tobytes() == made().tobytes()
            assert body.feet_in_world().tobytes() == np.array(
                [body.foot_pose(s) for s in ("left", "right")]).tobytes()
    assert swung > 10


class _Recorder(Backend):
    """A backend that records its footsteps and CoM references (the default motion)."""

    name = "recorder"

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def open(self) -> None: ...
    def close(self) -> None: ...
    def read(self, timeout_s: float): ...
    def _write(self, positions, stiffness) -> None: ...

    def footsteps(self, steps) -> None:
        self.calls.append(("footsteps", list(steps)))

    def set_com_ref(self, pos_m, vel_m_s) -> None:
        self.calls.append(("com", tuple(pos_m), tuple(vel_m_s)))


def test_the_default_motion_is_footsteps_then_the_com_reference() -> None:
    b = _Recorder()
    b.motion([], (1.0, 2.0), (0.1, 0.2))
    b.motion(None, (3.0, 4.0), (0.0, 0.0))
    b.motion([], None, None)
    assert b.calls == [("footsteps", []), ("com", (1.0, 2.0), (0.1, 0.2)),
                       ("com", (3.0, 4.0), (0.0, 0.0)), ("footsteps", [])]


def test_one_simulator_command_moves_the_robot_as_two() -> None:
    def steps(k: int) -> list[schemas.Footstep]:
        """One left step lifting 0.2 s after tick 3, landing 0.4 s later (times from now)."""
        ago = (k - 3) / 60.0
        return [] if k < 3 or ago >= 0.6 else [schemas.Footstep(
            side="L", x_m=0.05, y_m=0.05, yaw_rad=0.0, t_s=0.6 - ago,
            lift_t_s=max(0.0, 0.2 - ago))]
    pairs = []
    for merged in (True, False):
        sim = SimPair()
        clock = SimClock(sim)
        backend = SimBackend(clock, 1)
        for k in range(60):
            pos, vel = (0.001 * k, 0.0), (0.06, 0.0)
            if merged:
                backend.motion(steps(k), pos, vel)
            else:
                backend.footsteps(steps(k))
                backend.set_com_ref(pos, vel)
            clock.step_once()
            if k == 20:
                assert sim.bodies[0].swing["left"] is not None
        pairs.append(sim)
    a, b = pairs
    assert a.bodies[0].com.tobytes() == b.bodies[0].com.tobytes()
    assert a.bodies[0].feet_in_world().tobytes() == b.bodies[0].feet_in_world().tobytes()
    assert a.state().robots[0].joint_angles_rad.tobytes() == \
        b.state().robots[0].joint_angles_rad.tobytes()


@pytest.mark.parametrize("world", [False, True])
def test_the_array_entry_solves_as_solve(world: bool) -> None:
    """``NaoIK.solve_com`` of a target's arrays is ``solve`` of the target, to the bit, warm
    started or not; a bad array takes solve's checks and their message."""
    ik, rng = NaoIK(), np.random.default_rng(9)
    warm = None
    for _ in range(8):
        t = sample_walking_target(rng)
        hands = np.array([t.l_hand_in_torso_m, t.r_hand_in_torso_m])
        if world:
            hands = hands + [0.0, 0.0, 0.3]
        target = IKTarget(t.l_sole_in_world, t.r_sole_in_world,
                          None if world else hands[0], None if world else hands[1],
                          com_in_world_m=t.com_in_world_m,
                          torso_rot_in_world=t.torso_rot_in_world,
                          other_joints_rad={"HeadYaw": 0.2},
                          hands_in_world_m=hands if world else None, balance_hip_yaw=True)
        a = ik.solve(target, warm_start=warm)
        b = ik.solve_com(np.array([t.l_sole_in_world, t.r_sole_in_world]), hands, world,
                         t.com_in_world_m, t.torso_rot_in_world, {"HeadYaw": 0.2},
                         warm_start=warm)
        for name in ("q", "torso_in_world", "hands_in_torso_m", "com_gain"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
        assert (a.reachable, a.clamped, a.com_err_m, a.sole_yaw_err_rad) == \
            (b.reachable, b.clamped, b.com_err_m, b.sole_yaw_err_rad)
        warm = a
    bad = np.array([t.l_sole_in_world, t.r_sole_in_world])
    bad[0, 0, 3] = math.nan
    with pytest.raises(ValueError, match="l_sole_in_world contains NaN"):
        ik.solve_com(bad, hands, world, t.com_in_world_m, t.torso_rot_in_world, {})
    with pytest.raises(ValueError, match="l_sole_in_world contains NaN"):   # in solve's order
        ik.solve_com(bad, hands, world, t.com_in_world_m, t.torso_rot_in_world, {"Neck": 0.1})
    with pytest.raises(ValueError, match="unknown NAO joint"):
        ik.solve_com(np.array([t.l_sole_in_world, t.r_sole_in_world]), hands, world,
                     t.com_in_world_m, t.torso_rot_in_world, {"Neck": 0.1})
    skew = t.torso_rot_in_world.copy()
    skew[0, 0] += 1e-3
    with pytest.raises(ValueError, match="torso_rot_in_world is not a rotation"):
        ik.solve_com(np.array([t.l_sole_in_world, t.r_sole_in_world]), hands, world,
                     t.com_in_world_m, skew, {})


def test_a_compiled_kernels_arrays_take_the_array_entry(monkeypatch) -> None:
    """Arrays whose float64 descriptor equals numpy's but is another object (as a compiled
    kernel returns them) are solved without :meth:`NaoIK.solve`'s checks; a byte-swapped one
    is not."""
    ik, t = NaoIK(), sample_walking_target(np.random.default_rng(4))
    same = pickle.loads(pickle.dumps(np.dtype(np.float64)))
    hands = np.array([t.l_hand_in_torso_m, t.r_hand_in_torso_m], dtype=same)
    assert hands.dtype is not np.dtype(np.float64)
    soles = np.array([t.l_sole_in_world, t.r_sole_in_world])
    expected = ik.solve_com(soles, hands.astype(float), False, t.com_in_world_m,
                            t.torso_rot_in_world, {})

    def checks(*args, **kwargs):
        raise AssertionError("took solve's checks")
    monkeypatch.setattr(NaoIK, "solve", checks)
    got = ik.solve_com(soles, hands, False, t.com_in_world_m, t.torso_rot_in_world, {})
    assert got.q.tobytes() == expected.q.tobytes()
    with pytest.raises(AssertionError, match="checks"):
        ik.solve_com(soles, hands.astype(">f8"), False, t.com_in_world_m,
                     t.torso_rot_in_world, {})


def _reference_limited(q_rad: np.ndarray, t_last: float, q: np.ndarray, k: np.ndarray,
                       t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """JointTargets.limited as np.clip writes it."""
    step = JOINT_VEL_MAX_RAD_S * float(np.clip(t_s - t_last, 1e-3, 0.05))
    return (np.clip(np.clip(q, q_rad - step, q_rad + step), JOINT_LO_RAD, JOINT_HI_RAD),
            np.clip(k, 0.0, 1.0))


def test_held_targets_are_limited_as_any() -> None:
    """Held targets (limited once already) come back as limiting them gives, to the bit,
    with new targets, a copy changed in place, signed zeros and bounds among them."""
    rng = np.random.default_rng(13)
    q0 = rng.uniform(JOINT_LO_RAD - 0.3, JOINT_HI_RAD + 0.3)
    q0[:3] = (-0.0, JOINT_LO_RAD[3], 0.0)
    frame = SensorFrame(stamp_s=0.0, joint_pos_rad=q0, joint_stiffness=np.full(25, 1.2))
    out, t = JointTargets(), 0.0
    for i in range(300):
        q, k = out.held(frame, t)
        before, t_last = out.q_rad.copy(), out.t_s
        kind = i % 5
        if kind == 1:
            q = q + rng.normal(0.0, 0.05, 25)
        elif kind == 2:
            q[4] += 0.3                       # the held copy changed in place
        elif kind == 3:
            k = np.where(rng.random(25) < 0.5, -0.0, k)
        t += float(rng.choice([0.0, 0.01, 1 / 60]))
        got = out.limited(q, k, t)
        want = _reference_limited(before, t_last, q, k, t)
        assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()
        out.sent(*got, t)
