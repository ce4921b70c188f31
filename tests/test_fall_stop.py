"""A fall stops the pair, in physics (robots/physics through the ordinary bridges): a wrong leg
gain topples the robots and the server's own loop halts with "robot N fell" within 0.5 s of the
physics' fall; the console's banner says so; a fallen robot side refuses to re-arm until it is
up again; standing, walking, turning and slipping never trigger the detector (physics and the
kinematic simulator)."""

from __future__ import annotations

import math
import time

import numpy as np
from procs import WireNode

from robots.fall_detector import FallParams, tilt_rad
from robots.physics.model import PhysicsParams
from robots.physics.plant import MujocoPlant
from robots.safe_stop import ARM_JOINTS
from robots.wire import schemas, topics
from server.console.banner import pair_condition
from server.console.feed import Received, Snapshot
from server.live.links import LinkMonitor
from server.live.loop import ServerLoop
from server.pair.controller import make_command
from server.pair.setup import Setup
from server.runs.pair_run import pair_scenario, run_pair_scenario
from server.runs.physics_run import physics_scenario

HALT_BUDGET_S = 0.5
PAIR = "fall"


def wire(msg):
    """``msg`` as a receiver gets it: encoded and decoded, validated both ways."""
    return schemas.decode(schemas.kind_of(msg), schemas.encode(msg))


def test_a_wrong_leg_gain_topples_the_pair_and_the_server_halts_within_half_a_second():
    """The server's loop (ServerLoop, its wire messages through encode/decode) over the
    physics with the legs' gain at 2 %: the robots tip over from standing. The halt, with
    "robot N fell", comes within 0.5 s of the physics' fall (torso tilted beyond 0.5 rad or
    below 0.20 m), while the torso is still above the floor; the banner heads with the fall,
    and a release cannot resume the pair while a robot is down."""
    plant = MujocoPlant(PhysicsParams(leg_kp_scale=0.02))
    node = WireNode(PAIR)
    loop = ServerLoop(node, Setup(rel_source="arms"))
    loop.links.on_liveliness("sim", True)
    loop.links.on_liveliness("server", True)
    wall0, halted_s, statuses, ran = time.monotonic(), None, [], False
    try:
        for _ in range(int(round(2.5 / plant.period_s))):
            states = [wire(s) for s in plant.states()]
            for s in states:
                loop.links.on_state(s, time.monotonic())
            loop.tick()
            assert loop.outbox.flush()
            for key, msg in node.sent:
                if key.endswith("/cmd"):
                    plant.command(msg.robot, msg)
                elif key == topics.status_key(PAIR):
                    statuses.append(msg)
            node.sent.clear()
            ran |= loop.state == "RUNNING"
            if loop.state == "HALTED":
                halted_s = plant.t_s           # the time of the states that made the halt
                break
            plant.step()
            time.sleep(max(0.0, wall0 + plant.t_s - time.monotonic()))   # real time
        onset_s = plant.fell_at_s
        assert ran and onset_s is not None and halted_s is not None, (loop.state, loop.message)
        print(f"\nwrong leg gain: physics fall at {onset_s:.3f} s, robot sides' falls at "
              f"{[b.fall.fell_at_s for b in plant.bridges]} s, halt at {halted_s:.3f} s "
              f"(+{halted_s - onset_s:.3f} s): {loop.message}; torso heights "
              f"{[round(float(r.torso_in_world[2, 3]), 3) for r in plant.pair.state().robots]} m, FSR "
              f"totals {[round(sum(st.foot_force_n), 1) for st in states]} N")
        assert halted_s - onset_s <= HALT_BUDGET_S, (onset_s, halted_s)
        assert loop.message.startswith(("robot 1 fell (fall: ", "robot 2 fell (fall: ")), \
            loop.message
        fallen = [s for s in states if s.fallen]
        assert fallen and all(s.safety in ("STOPPING", "SAFE") for s in fallen), states
        assert min(r.torso_in_world[2, 3] for r in plant.pair.state().robots) > 0.15
        banner = pair_condition(Snapshot({s.robot: Received(s, 0.0) for s in states},
                                         Received(statuses[-1], 0.0), None),
                                {"server", "sim"})
        assert banner.level == "stop" and banner.stopped and "FELL" in banner.headline, banner
        assert "robot" in banner.reason and "fell" in banner.reason, banner
        loop.inbox.on_estop(schemas.EStop(seq=1, stamp_s=time.time(), operator="test",
                                          engage=False))
        for s in plant.states():
            loop.links.on_state(wire(s), time.monotonic())
        loop.tick()
        assert loop.state == "HALTED" and loop.message.startswith("cannot resume: robot"), \
            loop.message
        assert "fell" in loop.message
    finally:
        loop.outbox.close()


def shove(plant: MujocoPlant, robot: int, force_n: float, seconds: float) -> None:
    """Push robot ``robot``'s (1 or 2) torso sideways (world +y) for ``seconds``."""
    body = plant.pair.pm.root_body[robot - 1]
    plant.pair.data.xfrc_applied[body, :3] = (0.0, force_n, 0.0)
    for _ in range(int(round(seconds / plant.period_s))):
        plant.step()
    plant.pair.data.xfrc_applied[body, :3] = 0.0


def run_s(plant: MujocoPlant, seconds: float) -> None:
    for _ in range(int(round(seconds / plant.period_s))):
        plant.step()


def reset_physics(plant: MujocoPlant) -> None:
    """The simulator's reset (``tandem sim``'s SimControl reset): the start posture, the clock
    going on."""
    with plant.clock.lock:
        t_s, tick = plant.pair.t_s, plant.pair.tick
        plant.pair.reset()
        plant.pair.t_s, plant.pair.tick = t_s, tick
        plant.clock.snapshot = plant.pair.state()


def test_a_fallen_robot_side_stops_and_stays_down_until_it_is_up_again():
    """A 40 N shove topples robot 1 of a standing physics pair: its bridge stops (STOPPING,
    then SAFE: the safe stop's compliant arms), the fall is its stop reason and its wire state
    says ``fallen``; 'hold' and motion commands are refused while it lies there. After the
    simulation's reset it stands again; ``clear_after_s`` later the fall clears and 'hold'
    re-arms it. Robot 2 never reports a fall."""
    plant = MujocoPlant(PhysicsParams())
    b1, b2 = plant.bridges
    run_s(plant, 0.5)
    shove(plant, 1, 40.0, 0.25)
    run_s(plant, 1.5)
    s1 = wire(plant.states()[0])
    assert plant.fell_at_s is not None and b1.fall.fell_at_s is not None
    assert b1.fall.fell_at_s - plant.fell_at_s <= 0.05, (plant.fell_at_s, b1.fall)
    print(f"\nshove: physics fall at {plant.fell_at_s:.3f} s, robot side's at "
          f"{b1.fall.fell_at_s:.3f} s: {b1.fall.reason}")
    assert s1.fallen and s1.safety == "SAFE" and s1.stop_reason.startswith("fall: tilt ")
    assert [s for _, s, _ in b1.transitions][-2:] == ["STOPPING", "SAFE"]
    assert not b2.fallen and str(b2.state) == "IDLE" and not plant.states()[1].fallen
    arms = np.asarray(s1.joint_stiffness)[ARM_JOINTS]             # the stiffness last sent
    assert arms.max() <= b1.cfg.arm_safe_stiffness + 1e-9, arms   # the arms went compliant
    seq = 100

    def send(mode: str) -> None:
        nonlocal seq
        seq += 1
        plant.command(1, make_command(1, seq, mode, validity_s=30.0))
        plant.step()
    rejected = b1.rejects.total
    send("hold")
    assert str(b1.state) == "SAFE" and b1.rejects.total == rejected + 1
    reset_physics(plant)
    run_s(plant, 0.5 * FallParams().clear_after_s)
    send("hold")
    assert b1.fallen and str(b1.state) == "SAFE" and b1.rejects.total == rejected + 2
    run_s(plant, 0.6 * FallParams().clear_after_s)
    assert not b1.fallen and not wire(plant.states()[0]).fallen
    send("hold")
    assert str(b1.state) == "IDLE" and b1.rejects.total == rejected + 2
    assert not b2.fallen


def test_a_fallen_state_is_one_the_server_halts_on_and_the_wire_checks():
    """``fallen`` on the wire: an older message without it decodes as not fallen; a fallen
    robot side that says IDLE, STANDING or WALKING is refused; the server's link view names
    the fall before anything else (even a stale link)."""
    base = dict(robot=2, seq=3, stamp_s=1.0, joint_pos_rad=[0.0] * 25,
                joint_stiffness=[0.5] * 25)
    old = schemas.RobotState(**base, safety="WALKING")
    assert not wire(old).fallen
    for safety in ("IDLE", "STANDING", "WALKING"):
        try:
            schemas.encode(schemas.RobotState(**base, safety=safety, fallen=True))
        except schemas.MessageRejected as exc:
            assert exc.code == "invalid" and "fallen" in exc.reason
        else:
            raise AssertionError(f"a fallen {safety} state was encoded")
    down = wire(schemas.RobotState(**base, safety="SAFE", fallen=True,
                                   stop_reason="fall: tilt 1.20 rad > 0.50 rad"))
    links = LinkMonitor()
    links.on_liveliness("bridge2", True)
    links.on_state(down, 10.0)
    assert links.view(2, 10.0).problem() == "robot 2 fell (fall: tilt 1.20 rad > 0.50 rad)"
    assert links.view(2, 15.0).problem().startswith("robot 2 fell")          # stale too


def margins(acc: dict):
    """An ``observe`` for run_pair_scenario: the largest tilt and tilt rate, the smallest FSR
    total (in weights) and torso height the bridges measured, and whether any fall condition
    ever began (``pending``) or latched."""
    def observe(plant, truth) -> bool:
        for b in plant.bridges:
            f = b.last_frame
            acc["tilt"] = max(acc.get("tilt", 0.0), tilt_rad(f.imu_angles_rad))
            acc["rate"] = max(acc.get("rate", 0.0), math.hypot(*f.gyro_rad_s[:2]))
            acc["fsr"] = min(acc.get("fsr", 9.0), float(np.clip(f.fsr_n, 0, None).sum())
                             / b._weight_n)
            acc["z"] = min(acc.get("z", 9.0), float(f.torso_xyz_m[2]))
            acc["pending"] = acc.get("pending", False) or b.fall.pending_s is not None
            acc["fallen"] = acc.get("fallen", False) or b.fallen
        return False
    return observe


def test_standing_walking_turning_and_slipping_never_trigger_it():
    """Through the server's pair loop (it raises if a robot side stops): physics standing and
    walking ten steps with robot 2's 2 cm slip, and 8 s of the turn (walking while turning
    0.15 rad/s); the kinematic simulator's whole turn and slip. No fall condition ever begins;
    the tilt stays under the topple angle (measured 0.022–0.033 rad against 0.3 and 0.5)."""
    p = FallParams()
    runs = [("mujoco", physics_scenario("slip-recover", Setup()), None),
            ("mujoco", pair_scenario("turn"), 8.0),
            ("sim", pair_scenario("turn"), None),
            ("sim", pair_scenario("slip-recover"), None)]
    for plant, spec, duration_s in runs:
        acc: dict = {}
        res = run_pair_scenario(spec, plant, observe=margins(acc), duration_s=duration_s)
        assert not res.metrics.get("fell", False), (plant, spec.name, res.metrics)
        print(f"\n{plant} {spec.name} ({res.metrics['duration_s']:.1f} s): max tilt "
              f"{acc['tilt']:.3f} rad, max tilt rate {acc['rate']:.2f} rad/s, min FSR total "
              f"{acc['fsr']:.2f} weights, min torso height {acc['z']:.3f} m")
        assert not acc["pending"] and not acc["fallen"], (plant, spec.name, acc)
        assert acc["tilt"] < p.falling_tilt_rad and acc["z"] > p.min_torso_height_m + 0.05, acc
        assert acc["fsr"] > p.fsr_loss_fraction, (plant, spec.name, acc)
