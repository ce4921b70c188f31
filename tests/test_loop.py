"""The server loop in process, on a stand-in for the Zenoh node: what its commands carry."""

from __future__ import annotations

import math
import time

import msgspec
import pytest
from procs import WireNode

from controller.compliance import shoulder_from_hand
from robots.nao_joints import L_SHOULDER_PITCH, R_SHOULDER_PITCH
from robots.wire import schemas, topics
from server.live.diagnostics import DiagInputs, build_diag
from server.live.loop import ServerLoop, ServerState
from server.pair.setup import Setup

PAIR = "loop"


def robot_state(robot: int, seq: int, force_n: float, shoulder_rad: float) -> schemas.RobotState:
    q = [0.0] * schemas.N_JOINTS
    q[9], q[10], q[11], q[14], q[15], q[16] = -0.45, 0.9, -0.45, -0.45, 0.9, -0.45
    q[L_SHOULDER_PITCH] = q[R_SHOULDER_PITCH] = shoulder_rad
    return schemas.RobotState(robot=robot, seq=seq, stamp_s=time.time(), joint_pos_rad=q,
                              joint_stiffness=[0.8] * 25, safety="WALKING", walking=True,
                              hand_force_n=(force_n, 0.0))


def test_com_commands_carry_the_compliant_hand_offset_in_each_robots_own_frame() -> None:
    """The object pushes both robots' hands along the world's +x by 1.2 N (beyond the 1 N
    deadband), while the pair walks. In its own frame that is +1.2 N for robot 1 (facing +x)
    and −1.2 N for robot 2 (facing −x): the Fig. 15 feedforward K_p2 F (1/50 m/N) moves robot
    1's hands forward and robot 2's back — both along the world's +x, yielding to the push.
    The robots' arms follow the offsets they were sent (their shoulder pitch is the level-hand
    arm's for it), so the shoulder-error loop sees no error and the offset stays K_p2 F."""
    setup = Setup()
    node = WireNode(PAIR)
    loop = ServerLoop(node, setup)
    loop.links.on_liveliness("sim", True)
    heading = {1: 0.0, 2: math.pi}
    force_world_n = 1.2
    own = {r: force_world_n * math.cos(heading[r]) for r in (1, 2)}
    sent_x = {1: 0.0, 2: 0.0}                          # the last hand offset each robot got
    loop.inbox.on_goal(schemas.Goal(seq=1, stamp_s=time.time(), operator="test",
                                    velocity=(0.03, 0.0, 0.0)))
    for k in range(1, 31):
        for r in (1, 2):
            shoulder = shoulder_from_hand(setup.arm.nominal_hand_x_m + sent_x[r])
            loop.links.on_state(robot_state(r, k, own[r], shoulder), time.monotonic())
        loop.tick()
        assert loop.outbox.flush()
        commands = [m for key, m in node.sent if key.endswith("/cmd")]
        for m in commands[-2:]:
            if m.mode == "com":
                sent_x[m.robot] = m.hand_offset_m[0]
    assert loop.state == "RUNNING", loop.message
    com = {r: [m for key, m in node.sent if key == topics.cmd_key(PAIR, r) and m.mode == "com"]
           for r in (1, 2)}
    assert all(len(c) >= 20 for c in com.values())
    assert any(m.footsteps for m in com[1])                         # walking
    for r in (1, 2):
        for m in com[r]:
            x, y, z = m.hand_offset_m
            assert math.isfinite(x) and x != 0.0 and y == 0.0 and z == 0.0
            assert x == pytest.approx(setup.arm.kp2_m_per_n * own[r])   # own frame: ±24 mm
            assert x * math.cos(heading[r]) > 0.0                        # world: along the push
    holds = [m for key, m in node.sent if key.endswith("/cmd") and m.mode == "hold"]
    assert holds and all(m.hand_offset_m is None for m in holds)


def _walk_offsets(states_for) -> dict[int, list[float]]:
    """Run the loop walking for 60 ticks with ``states_for(robot, tick)`` as the robots'
    states; the hand offsets each robot's com commands carried."""
    node = WireNode(PAIR)
    loop = ServerLoop(node, Setup())
    loop.links.on_liveliness("sim", True)
    loop.inbox.on_goal(schemas.Goal(seq=1, stamp_s=time.time(), operator="test",
                                    velocity=(0.03, 0.0, 0.0)))
    for k in range(1, 61):
        for r in (1, 2):
            loop.links.on_state(states_for(r, k), time.monotonic())
        loop.tick()
        assert loop.outbox.flush()      # as at 60 Hz: each tick's commands go out (latest wins)
    assert loop.state == "RUNNING", loop.message
    return {r: [m.hand_offset_m[0] for key, m in node.sent
                if key == topics.cmd_key(PAIR, r) and m.mode == "com"] for r in (1, 2)}


def test_no_force_and_motors_on_target_keep_the_hands_still() -> None:
    """A NAO's arm holds a posture of its own IK (shoulder 1.40 rad), not the compliance
    model's nominal 1.25 rad. With its motors on target (joint_target_rad = joint_pos_rad) and
    no force, Fig. 15's error is zero: the hands stay put (the model's shoulder alone would read
    a 0.15 rad error and drive the hands to the 25 mm limit)."""
    def state(r, k):
        st = robot_state(r, k, 0.0, 1.40)
        return msgspec.structs.replace(st, joint_target_rad=list(st.joint_pos_rad))
    offsets = _walk_offsets(state)
    for r in (1, 2):
        assert len(offsets[r]) >= 40 and all(x == 0.0 for x in offsets[r])


def test_a_lagging_shoulder_motor_moves_the_hands() -> None:
    """The object holds the arms up: both shoulder motors 0.1 rad short of their target
    (measured 1.30 rad, commanded 1.40): the Fig. 15 loop yields, moving the hands steadily
    one way (until the 25 mm limit), the same for both robots (their own frames)."""
    def state(r, k):
        st = robot_state(r, k, 0.0, 1.30)
        q_d = list(st.joint_pos_rad)
        q_d[L_SHOULDER_PITCH] = q_d[R_SHOULDER_PITCH] = 1.40
        return msgspec.structs.replace(st, joint_target_rad=q_d)
    offsets = _walk_offsets(state)
    for r in (1, 2):
        x = offsets[r]
        assert abs(x[-1]) > 0.01 and abs(x[-1]) <= Setup().arm.max_displacement_m + 1e-12
        assert all(abs(b) >= abs(a) - 1e-12 for a, b in zip(x, x[1:]))    # monotone
        assert x[-1] * offsets[1][-1] > 0.0


def test_the_carried_mass_estimate_rebuilds_the_model_once_past_its_deadband() -> None:
    """Both robot sides report 7.36 N each on the hands (a 1.5 kg table, centred): eq. 29 moves
    the server's m0 from 1.0 kg to ≈ 1.5 kg by one rebuild off the tick; the same readings then
    rebuild nothing more (the 0.1 kg deadband), and Diag carries the estimate. The operator's
    set m0 stays beside it; ``m0_from_estimate`` 0 gives the model the set m0 back, 1 the
    estimate again."""
    from server.live.loop import MASS_REBUILD_KG
    node = WireNode(PAIR)
    loop = ServerLoop(node, Setup())
    assert loop.setup.pair.load_mass_kg == pytest.approx(1.0)
    loop.links.on_liveliness("sim", True)
    force = 0.75 * 9.81

    sent = [0]                         # the robot sides' state seq, rising

    def run(ticks: int) -> None:
        for _ in range(ticks):
            sent[0] += 1
            for r in (1, 2):
                st = msgspec.structs.replace(robot_state(r, sent[0], 0.0, 1.25),
                                             hand_force_z_n=force)
                loop.links.on_state(st, time.monotonic())
            loop.tick()
            time.sleep(0.002)
    run(300)
    for _ in range(1000):              # the rebuild's process starts, builds, hands it back
        if not loop.rebuilding:
            break
        run(1)
        time.sleep(0.01)
    assert loop.state == "RUNNING", loop.message
    assert loop.setup.pair.load_mass_kg == pytest.approx(1.5, abs=MASS_REBUILD_KG)
    assert loop.setup.pair.load_share_robot1 == pytest.approx(0.5, abs=0.01)
    assert loop.values["m0_kg"] == 1.0                 # the operator's set m0 is kept beside it
    assert loop.values["m0_from_estimate"] == 1.0
    rebuilt = loop.setup
    run(100)
    assert loop.setup is rebuilt                       # inside the deadband: no more rebuilds

    def settle_rebuild() -> None:
        for _ in range(300):
            run(1)
            if not loop.rebuilding:
                return
            time.sleep(0.01)
    # the operator takes m0 back: the model uses the set 1.0 kg and the estimate rebuilds nothing
    loop.inbox.on_params(schemas.Params(seq=1, stamp_s=time.time(), operator="test",
                                        values={"m0_from_estimate": 0.0}))
    settle_rebuild()
    assert not loop.setup.mass_from_estimate
    assert loop.setup.pair.load_mass_kg == pytest.approx(1.0)
    run(100)
    assert loop.setup.pair.load_mass_kg == pytest.approx(1.0)
    # and hands it to the estimate again: the model is the estimate at once, the set m0 stays
    loop.inbox.on_params(schemas.Params(seq=2, stamp_s=time.time(), operator="test",
                                        values={"m0_from_estimate": 1.0}))
    settle_rebuild()
    assert loop.setup.mass_from_estimate
    assert loop.setup.pair.load_mass_kg == pytest.approx(1.5, abs=MASS_REBUILD_KG)
    assert loop.values["m0_kg"] == 1.0
    t_next = loop.ctrl.plan.t_s + 1 / 60       # the next tick's time (the loop runs on wall time)
    diag = build_diag(loop.ctrl.tick(t_next, 1 / 60, tuple(
        msgspec.structs.replace(robot_state(r, 9999, 0.0, 1.25), hand_force_z_n=force)
        for r in (1, 2))), DiagInputs(1, time.time(), t_next, 0.0, loop.setup,
                                      loop.ctrl.stability, {}))
    assert diag.mass_est_kg == pytest.approx(1.5, abs=0.02)


def test_a_halted_server_publishes_what_it_applied_and_its_pole() -> None:
    """Diag goes out while HALTED too (no robots): a halted console can confirm a change."""
    from controller.stability import stability_report
    node = WireNode(PAIR)
    loop = ServerLoop(node, Setup())
    loop._halt(ServerState.HALTED, "robot 1: state stale (214 ms)")
    loop.inbox.on_params(schemas.Params(seq=1, stamp_s=time.time(), operator="test",
                                        values={"m0_kg": 0.7, "k1_n_per_m": 150.0,
                                                "fsm_eps3_m": 0.015}))
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and (loop._pending_setup is not None or
                                           loop.setup.pair.load_mass_kg != 0.7):
        loop.tick()
        time.sleep(0.01)
    for _ in range(30):                               # > IDLE_DIAG_PERIOD_S of ticks
        loop.tick()
        time.sleep(0.01)
    assert loop.outbox.flush()
    assert loop.state == "HALTED"
    assert loop.setup.sync.eps3_m == 0.015 and loop.setup.pair.robot1.stiffness_x_n_per_m == 150.0
    diags = [m for k, m in node.sent if k == topics.diag_key(PAIR)]
    assert diags, "no Diag while halted"
    last = diags[-1]
    assert last.robots == [] and last.params["m0_kg"] == 0.7 and last.params["fsm_eps3_m"] == 0.015
    rep = stability_report(loop.setup.pair, loop.setup.mpc)
    assert last.dominant_pole_abs == pytest.approx(rep.magnitude, abs=1e-12)
    assert last.k_eq_n_per_m == pytest.approx(150.0 * 100.0 / 250.0)
    assert last.last_command.startswith("params")
