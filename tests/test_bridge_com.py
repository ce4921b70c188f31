"""Com mode on the real-robot backends: the bridge's walker turns a CoM reference and footsteps
into the joint targets that reach our LoLA and NAOqi robot-end fakes. Checked on what the fakes
received, by forward kinematics: finite and within limits, the legs walking, the swing foot up
at mid-step, the CoM where it was commanded; stale commands → SAFE; bad references refused;
the hand offset. The stop's and the brace's foot: test_bridge_com_stop.py."""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Iterator

import numpy as np
from test_bridge import (
    SAFE_BUDGET_S,
    VALID_FOR_S,
    Streamer,
    naoqi_bridge,
    naoqi_outcome,
    run_scenario,
    time_entered,
)
from test_transport import wait_until

from robots.backends.lola import LolaBackend
from robots.backends.mock import STAND_POSE_RAD
from robots.backends.sim import SimBackend, SimClock
from robots.bridge import ARM_JOINTS, Bridge, BridgeConfig, Safety
from robots.fakes import FakeLola, FakeNaoqi
from robots.kinematics import default_kinematics
from robots.nao_joints import JOINT_LIMITS_RAD, LOLA_JOINTS
from robots.nao_pair import nao_pair
from robots.sim import SimPair, SimParams
from robots.swing import sole_pose
from robots.wire import schemas

KIN = default_kinematics()
LO, HI = np.array(JOINT_LIMITS_RAD).T
STEP_M, SPEED_M_S = 0.04, 0.05
# (side, lift s, land s, steps of STEP_M ahead of the start) after the walk's t0
STEPS = (("L", 0.5, 0.9, 1), ("R", 1.1, 1.5, 2), ("L", 1.7, 2.1, 3), ("R", 2.3, 2.7, 3))
MOVE_S, END_S = (0.3, 2.7), 3.2            # the CoM moves 0.12 m between these; then holds
LATE_S = 0.08   # a sample's targets were sent at most this early (40 ms flaked once on a loaded machine)
LEGS = [LOLA_JOINTS.index(n) for n in ("LHipPitch", "LKneePitch", "RHipPitch", "RKneePitch")]


class ForwardWalk:
    """Robot ``robot`` walking forward (its own heading: robot 2 faces −x) from ``com0``: the
    commands a server would send at time t (monotonic) and the checks of the joints sent."""

    def __init__(self, robot: int, com0=(0.0, 0.0)) -> None:
        self.robot, self.t0 = robot, time.monotonic()
        yaw = 0.0 if robot == 1 else math.pi
        self.fwd = np.array([math.cos(yaw), math.sin(yaw)])
        self.com0 = np.asarray(com0, dtype=float)
        fk = KIN.forward(STAND_POSE_RAD)              # where the fakes start: the feet around
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        self.start = {s: np.array([*(self.com0 + rot @ (fk.pose(f)[:2, 3] - fk.com_in_torso_m[:2])),
                                   yaw]) for s, f in (("L", "l_sole"), ("R", "r_sole"))}
        self.override: str | None = None              # "nan" / "far": the next commands are bad
        self.hand: tuple[float, float, float] | None = None   # hand_offset_m of every command
        self.bad_hand_every = 0                       # > 0: every n-th command's offset is NaN

    def foot(self, side: str, k: int) -> np.ndarray:
        return self.start[side] + [*(k * STEP_M * self.fwd), 0.0]

    def com(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """CoM position and velocity ``u`` s after t0."""
        a = min(max((u - MOVE_S[0]) / (MOVE_S[1] - MOVE_S[0]), 0.0), 1.0)
        moving = MOVE_S[0] < u < MOVE_S[1]
        return (self.com0 + a * SPEED_M_S * (MOVE_S[1] - MOVE_S[0]) * self.fwd,
                SPEED_M_S * self.fwd if moving else np.zeros(2))

    def command(self, seq: int) -> schemas.RobotCommand:
        now = time.monotonic()
        u = now - self.t0
        pos, vel = self.com(u)
        if self.override == "nan":
            pos = (float("nan"), pos[1])
        elif self.override == "far":
            pos = pos + 0.5 * self.fwd                 # half a metre ahead of the feet
        steps = [schemas.Footstep(side=side, x_m=float(x), y_m=float(y), yaw_rad=float(
                    math.remainder(yaw, 2 * math.pi)), t_s=land - u, lift_t_s=lift - u)
                 for side, lift, land, k in STEPS if lift > u
                 for x, y, yaw in [self.foot(side, k)]]
        t = time.time()
        hand = self.hand
        if self.bad_hand_every and seq % self.bad_hand_every == 0:
            hand = (float("nan"), 0.0, 0.0)
        return schemas.RobotCommand(
            robot=self.robot, seq=seq, stamp_s=t, valid_until_s=t + VALID_FOR_S, mode="com",
            com_ref=schemas.ComRef(pos_m=(float(pos[0]), float(pos[1])),
                                   vel_m_s=(float(vel[0]), float(vel[1]))),
            footsteps=steps, stiffness=[0.9] * 25, hand_offset_m=hand)

    def feet_at(self, u: float) -> dict[str, np.ndarray]:
        """Where each foot stands ``u`` s after t0 (a swinging foot: where it lifted)."""
        out = dict(self.start)
        for side, _, land, k in STEPS:
            if land <= u:
                out[side] = self.foot(side, k)
        return out

    def stance(self, u: float, margin_s: float = 0.04) -> str | None:
        """A foot surely on the floor at ``u`` (None near a lift-off or a landing)."""
        near = {side for side, lift, land, _ in STEPS if lift - margin_s < u < land + margin_s}
        free = [s for s in ("L", "R") if s not in near]
        return free[0] if free else None

    def check(self, samples: list[tuple[float, list[float]]]) -> dict:
        """Measures of the joint targets ``samples`` [(u s after t0, 25 angles)]: the newest
        the robot end had received at u, so sent by the bridge a little earlier."""
        q = np.array([s[1] for s in samples])
        out = {"n": len(q), "finite": bool(np.isfinite(q).all()),
               "in_limits": bool(np.all(q >= LO - 1e-6) and np.all(q <= HI + 1e-6)),
               "leg_range_rad": float(np.min(np.ptp(q[:, LEGS], axis=0)))}
        walk_err, final_err, final_z = [], [], []
        for u, qs in samples:
            side = self.stance(u)
            if side is None or not 0.1 <= u <= END_S:
                continue
            x, y, yaw = self.feet_at(u)[side]
            fk = KIN.forward(np.array(qs))
            T = sole_pose(x, y, 0.0, yaw) @ np.linalg.inv(fk.pose(f"{side.lower()}_sole"))
            com = fk.com(T)
            err = min(float(np.linalg.norm(com[:2] - self.com(tau)[0]))    # sent up to
                      for tau in np.linspace(u - LATE_S, u, 9))              # LATE_S earlier
            (final_err if u > MOVE_S[1] + 0.2 else walk_err).append(err)
            if u > MOVE_S[1] + 0.2:
                final_z.append(float(com[2]))
        out["com_err_walk_m"] = max(walk_err)
        out["com_err_final_m"] = max(final_err)
        out["com_z_final_m"] = float(np.mean(final_z))
        apex = []      # swing sole above the stance sole at mid-step: the highest sample of the
        for side, lift, land, _ in STEPS:          # middle fifth (a loaded machine samples sparsely)
            u_mid, half = 0.5 * (lift + land), 0.1 * (land - lift)
            near = [s for s in samples if abs(s[0] - u_mid) <= half] or \
                [min(samples, key=lambda s: abs(s[0] - u_mid))]
            swing, stance = ("l_sole", "r_sole") if side == "L" else ("r_sole", "l_sole")
            apex.append(max(float(fk.pose(swing)[2, 3] - fk.pose(stance)[2, 3])
                            for fk in (KIN.forward(np.array(qs)) for _, qs in near)))
        out["apex_m"] = apex
        return out


def assert_walked(m: dict) -> None:
    assert m["n"] > 100 and m["finite"] and m["in_limits"], m
    assert m["leg_range_rad"] > 0.05, m                      # hips and knees really move
    assert all(abs(a - 0.02) < 0.003 for a in m["apex_m"]), m  # 2 cm step height at mid-step
    assert m["com_err_walk_m"] < 0.003, m
    assert m["com_err_final_m"] < 0.0015, m
    assert abs(m["com_z_final_m"] - 0.26) < 0.002, m


@contextlib.contextmanager
def lola_bridge() -> Iterator[tuple[FakeLola, Bridge]]:
    """Robot 1's bridge on the LoLA backend against the fake robot end, IDLE."""
    with FakeLola() as fake:
        bridge = Bridge(LolaBackend(fake.socket_path), BridgeConfig(robot=1))
        bridge.start()
        try:
            assert wait_until(lambda: bridge.state is Safety.IDLE)
            yield fake, bridge
            assert fake.nonfinite == 0 and fake.malformed == 0
        finally:
            bridge.stop()


def stream_walk(fake: FakeLola, bridge: Bridge, walk: ForwardWalk) -> tuple[list, list]:
    """Stream the walk's commands to the bridge until END_S, then stop: the samples [(u s after
    t0, the 25 joint targets the fake had received at u)] and all the fake had received."""
    marks = []

    def make(seq: int) -> schemas.RobotCommand:
        marks.append((time.monotonic() - walk.t0, len(fake.received)))
        return walk.command(seq)
    with Streamer(bridge.submit, make=make):
        assert wait_until(lambda: bridge.state is Safety.WALKING)
        time.sleep(END_S - (time.monotonic() - walk.t0))
    received = list(fake.received)
    return [(u, received[n - 1]["Position"]) for u, n in marks if n > 0], received


def test_com_mode_walks_the_lola_robot_and_stops_safe_when_commands_go_stale() -> None:
    with lola_bridge() as (fake, bridge):
        walk = ForwardWalk(1, com0=(0.1, 0.02))
        samples, received = stream_walk(fake, bridge, walk)
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        assert time_entered(bridge, Safety.SAFE) - bridge.cmd_deadline <= SAFE_BUDGET_S
        assert "watchdog" in bridge.stop_reason
        time.sleep(0.15)
        assert_walked(walk.check(samples))
        assert bridge.ik_failures == 0 and bridge.rejects.total == 0
        last = fake.received[-1]                   # SAFE: the legs hold, the arms let go
        legs = slice(7, 18)
        assert np.allclose(np.array(last["Position"])[legs],
                           np.array(received[-1]["Position"])[legs], atol=1e-5)
        arm_stiffness = np.array(last["Stiffness"])[ARM_JOINTS]
        assert arm_stiffness.max() <= bridge.cfg.arm_safe_stiffness + 1e-6


def test_com_mode_refuses_non_finite_and_holds_through_unreachable_references() -> None:
    with lola_bridge() as (fake, bridge):
        walk = ForwardWalk(1)
        walk.t0 += 100.0                           # stand: the walk is 100 s away
        with Streamer(bridge.submit, make=walk.command):
            assert wait_until(lambda: bridge.state is Safety.WALKING)
            time.sleep(bridge.cfg.walker.height_ramp_s + 0.1)    # a still posture
            walk.override = "nan"
            assert wait_until(lambda: bridge.rejects.by_code().get("invalid", 0) >= 3)
            assert bridge.state is Safety.WALKING  # the valid command before still holds
            walk.override = None
            time.sleep(0.1)
            n0 = len(fake.received)
            held = fake.received[-1]["Position"]
            walk.override = "far"
            assert wait_until(lambda: bridge.ik_failures >= 10)
            far = list(fake.received)[n0:]
            walk.override = None
            time.sleep(0.1)                        # the last far command has been replaced
            failures = bridge.ik_failures
            time.sleep(0.2)
            assert bridge.state is Safety.WALKING and bridge.ik_failures == failures
        assert len(far) >= 5 and all(np.allclose(m["Position"], held, atol=1e-5) for m in far)
        final = np.array(fake.received[-1]["Position"])
        assert np.isfinite(final).all() and np.allclose(final, held, atol=0.01)


def test_references_unreachable_for_two_seconds_stop_the_robot_and_say_why() -> None:
    """A robot side whose every IK solve fails holds its joints: it no longer follows its
    commands. Past ``ik_stuck_s`` (2 s) it stops safely, the reason in its state."""
    with lola_bridge() as (fake, bridge):
        walk = ForwardWalk(1)
        walk.t0 += 100.0                           # stand: the walk is 100 s away
        with Streamer(bridge.submit, make=walk.command):
            assert wait_until(lambda: bridge.state in (Safety.STANDING, Safety.WALKING))
            time.sleep(bridge.cfg.walker.height_ramp_s + 0.1)
            walk.override = "far"
            t_far = time.monotonic()
            assert wait_until(lambda: bridge.state is Safety.SAFE,
                              bridge.cfg.ik_stuck_s + 2.0), bridge.state
            stopped_after_s = time.monotonic() - t_far
        assert "IK unreachable" in bridge.stop_reason, bridge.stop_reason
        assert bridge.cfg.ik_stuck_s <= stopped_after_s <= bridge.cfg.ik_stuck_s + 1.0
        assert np.isfinite(np.array(fake.received[-1]["Position"])).all()


def lola_walk(hand=None, bad_hand_every: int = 0) -> tuple[ForwardWalk, list, Bridge]:
    """Robot 1 walks forward on the LoLA fake until its commands stop: the walk, the samples
    [(u s after t0, 25 joint targets the fake had received)] and the bridge."""
    with lola_bridge() as (fake, bridge):
        walk = ForwardWalk(1, com0=(0.1, 0.02))
        walk.hand, walk.bad_hand_every = hand, bad_hand_every
        samples, _ = stream_walk(fake, bridge, walk)
    return walk, samples, bridge


def test_com_mode_hand_offset_moves_both_hands_by_it_in_the_torso_frame() -> None:
    offset = np.array([0.02, -0.01, 0.015])            # forward, right, up (the torso frame)
    _, plain, _ = lola_walk()
    walk, shifted, bridge = lola_walk(tuple(offset), bad_hand_every=15)
    assert_walked(walk.check(shifted))                 # it walks as well with the hands moved
    assert bridge.ik_failures == 0
    assert bridge.rejects.by_code().get("invalid", 0) >= 5   # the NaN offsets: refused, …

    def hands(samples: list) -> tuple[np.ndarray, np.ndarray]:
        u = np.array([s[0] for s in samples])
        fk = [KIN.forward(np.array(q)) for _, q in samples]
        return u, np.array([[f.pose("l_hand")[:3, 3], f.pose("r_hand")[:3, 3]] for f in fk])
    (u0, h0), (u1, h1) = hands(plain), hands(shifted)
    keep = (u1 > 0.2) & (u1 < END_S)                   # the arms have got there (velocity limit)
    assert keep.sum() > 100
    nearest = np.abs(u1[keep, None] - u0[None, :]).argmin(axis=1)
    moved = h1[keep] - h0[nearest]                     # (n, 2 hands, 3) same time, same walk
    assert np.abs(moved - offset).max() < 1e-3, np.abs(moved - offset).max()   # … never applied
    assert np.ptp(h0[(u0 > 0.2) & (u0 < END_S)], axis=0).max() < 1e-3       # plain: hands held


@contextlib.contextmanager
def sim_bridge() -> Iterator[tuple[SimPair, SimClock, Bridge]]:
    """Robot 1's bridge on the kinematic simulator's backend (its clock running), IDLE."""
    sim = SimPair(SimParams(pair=nao_pair()))
    clock = SimClock(sim)
    clock.start()
    bridge = Bridge(SimBackend(clock, 1), BridgeConfig(robot=1))
    bridge.start()
    try:
        assert wait_until(lambda: bridge.state is Safety.IDLE)
        yield sim, clock, bridge
    finally:
        bridge.stop()
        clock.stop()


def test_the_simulator_does_not_apply_the_hand_offset() -> None:
    """Its arm springs are the compliant arms already: the offset would count twice."""
    with sim_bridge() as (sim, clock, bridge):
        with clock.lock:
            com, hands = sim.odometry_com(0)[0].copy(), sim.hand_targets(0)
        t = time.time()
        bridge.submit(schemas.RobotCommand(
            robot=1, seq=1, stamp_s=t, valid_until_s=t + VALID_FOR_S, mode="com",
            com_ref=schemas.ComRef(pos_m=(float(com[0]), float(com[1]))),
            hand_offset_m=(0.05, 0.03, -0.02)))
        assert wait_until(lambda: bridge.state is Safety.STANDING)    # no footsteps: standing
        time.sleep(0.1)
        with clock.lock:
            assert np.allclose(sim.hand_targets(0), hands, atol=1e-6)
            assert not sim.bodies[0].hand_offset_m.any()


def naoqi_com_scenario() -> None:
    """Run in a child process (libqi may abort at interpreter exit): prints a JSON result."""
    out: dict = {}
    with FakeNaoqi() as fake:
        bridge = naoqi_bridge(fake, 2)
        walk, marks = ForwardWalk(2, com0=(0.8, 0.0)), []

        def make(seq: int) -> schemas.RobotCommand:
            marks.append((time.monotonic() - walk.t0, len(fake.motion.calls)))
            return walk.command(seq)
        with Streamer(bridge.submit, make=make):
            wait_until(lambda: bridge.state is Safety.WALKING)
            time.sleep(END_S - (time.monotonic() - walk.t0))
        calls = list(fake.motion.calls)
        wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        t_safe = time_entered(bridge, Safety.SAFE)
        out["safe_after_deadline_s"] = None if t_safe is None else t_safe - bridge.cmd_deadline
        time.sleep(0.15)
        bridge.stop()
        angles = [(i, a) for i, (n, a) in enumerate(calls) if n == "setAngles"]
        out["all_joints_sent"] = all(list(a[0]) == list(LOLA_JOINTS) for _, a in angles)
        samples = []
        for u, n in marks:
            sent = [a for i, a in angles if i < n]
            if sent:
                samples.append((u, list(sent[-1][1])))
        out["walk"] = walk.check(samples)
        out["engine_calls"] = [n for n, _ in calls if n in ("move", "setFootSteps", "moveTo")]
        out["ik_failures"] = bridge.ik_failures
        out.update(naoqi_outcome(fake))
    print(json.dumps(out), flush=True)
    os._exit(0)


def test_com_mode_walks_the_naoqi_robot_with_joint_targets_not_its_walk_engine() -> None:
    out = run_scenario("test_bridge_com", "naoqi_com_scenario", timeout_s=60.0)
    assert out["all_joints_sent"] and out["engine_calls"] == [], out   # legs are ours
    assert_walked(out["walk"])
    assert out["ik_failures"] == 0 and out["nonfinite"] == 0, out
    assert out["safe_after_deadline_s"] is not None, out
    assert out["safe_after_deadline_s"] <= SAFE_BUDGET_S, out
    assert out["arm_stiffness"] <= BridgeConfig(1).arm_safe_stiffness + 1e-3, out
