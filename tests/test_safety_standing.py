"""STANDING: a robot side armed and commanded with its feet planted (issue 24 item 7). A real
:class:`~robots.bridge.Bridge` on the mock robot (the bridge's walker) and on the kinematic
simulator (a backend of its own motion), commanded the way the server commands a standing pair
(a 60 Hz stream of com-mode commands without footsteps), says STANDING, then WALKING once a
step is commanded, then STANDING again after it has landed; a walk engine's velocity walks, a
zero one stands; the watchdog and a lost server stop a STANDING robot exactly as a WALKING
one. Timing is only the issue's safety budget (SAFE within 250 ms of the missed deadline) and
loose bounds on when a step lands."""

from __future__ import annotations

import math
import time
import typing

from test_bridge import SAFE_BUDGET_S, VALID_FOR_S, Streamer, time_entered
from test_bridge_com import ForwardWalk, sim_bridge
from test_transport import wait_until

from robots.backends.mock import MockBackend
from robots.bridge import Bridge, BridgeConfig, Safety
from robots.safety import ARMED, COMMANDED
from robots.wire import schemas
from robots.wire.fields import ARMED_SAFETY

COM0 = (0.1, 0.02)
LIFT_IN_S, LAND_IN_S = 0.25, 0.65        # the commanded step, from when it is first commanded


class StandThenStep:
    """Robot 1's com-mode stream: the CoM held at COM0, no footsteps, until :meth:`step` plans
    one step in place of the left foot (lift, land: monotonic s), sent until it lifts (the
    server's plan drops a step once lifted)."""

    def __init__(self) -> None:
        self.feet = ForwardWalk(1, com0=COM0).start      # where the mock's feet stand
        self.lift_s = self.land_s = None

    def step(self) -> None:
        now = time.monotonic()
        self.land_s = now + LAND_IN_S
        self.lift_s = now + LIFT_IN_S

    def command(self, seq: int) -> schemas.RobotCommand:
        now = time.monotonic()
        steps = []
        if self.lift_s is not None and self.lift_s > now:
            x, y, yaw = self.feet["L"]
            steps = [schemas.Footstep(side="L", x_m=float(x), y_m=float(y), yaw_rad=float(yaw),
                                      t_s=self.land_s - now, lift_t_s=self.lift_s - now)]
        t = time.time()
        return schemas.RobotCommand(
            robot=1, seq=seq, stamp_s=t, valid_until_s=t + VALID_FOR_S, mode="com",
            com_ref=schemas.ComRef(pos_m=COM0), footsteps=steps, stiffness=[0.9] * 25)


def states(bridge: Bridge) -> list[Safety]:
    return [s for _, s, _ in bridge.transitions]


def mock_bridge() -> Bridge:
    bridge = Bridge(MockBackend(), BridgeConfig(robot=1))
    bridge.start()
    assert wait_until(lambda: bridge.state is Safety.IDLE)
    return bridge


def test_the_wire_and_the_machine_name_the_same_states() -> None:
    assert set(typing.get_args(schemas.SafetyName)) == {str(s) for s in Safety}
    assert ARMED_SAFETY == {"IDLE", "STANDING", "WALKING"} and ARMED == ARMED_SAFETY
    assert COMMANDED == {Safety.STANDING, Safety.WALKING}
    base = dict(robot=1, seq=1, stamp_s=1.0, joint_pos_rad=[0.0] * 25, joint_stiffness=[0.5] * 25)
    msg = schemas.decode("state", schemas.encode(schemas.RobotState(**base, safety="STANDING")))
    assert msg.safety == "STANDING"
    try:                                   # a fallen robot side is never armed, STANDING neither
        schemas.encode(schemas.RobotState(**base, safety="STANDING", fallen=True))
    except schemas.MessageRejected as exc:
        assert exc.code == "invalid" and "fallen" in exc.reason
    else:
        raise AssertionError("a fallen STANDING state was encoded")


def test_com_commands_without_footsteps_stand_a_step_walks_and_its_landing_stands_again() -> None:
    bridge = mock_bridge()
    try:
        plan = StandThenStep()
        with Streamer(bridge.submit, make=plan.command):
            assert wait_until(lambda: bridge.state is Safety.STANDING)
            time.sleep(0.4)                       # the pair stands under a command stream
            assert states(bridge) == [Safety.IDLE, Safety.STANDING], bridge.transitions
            assert bridge._walker is not None and bridge._walker.swinging is None
            state = bridge.make_state(bridge.last_frame)
            assert state.safety == "STANDING" and schemas.encode(state)
            plan.step()
            assert wait_until(lambda: bridge.state is Safety.WALKING, 1.0)
            t_walk = time_entered(bridge, Safety.WALKING)
            assert t_walk < plan.lift_s, (t_walk, plan.lift_s)   # pending is walking already
            assert wait_until(lambda: bridge._walker.swinging == "left", 1.0)
            assert bridge.state is Safety.WALKING
            assert wait_until(lambda: bridge.state is Safety.STANDING, 2.0)
            t_stand = time_entered(bridge, Safety.STANDING, t_walk)
            assert plan.land_s - 0.05 <= t_stand <= plan.land_s + 0.2, (t_stand, plan.land_s)
            time.sleep(0.2)                       # still commanded, still standing
            assert bridge.state is Safety.STANDING and bridge._walker.swinging is None
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        assert states(bridge) == [Safety.IDLE, Safety.STANDING, Safety.WALKING,
                                  Safety.STANDING, Safety.STOPPING, Safety.SAFE], bridge.transitions
        assert "watchdog" in bridge.stop_reason
        assert bridge.ik_failures == 0 and bridge.rejects.total == 0
    finally:
        bridge.stop()


def test_the_watchdog_stops_a_standing_robot_as_a_walking_one() -> None:
    bridge = mock_bridge()
    try:
        plan = StandThenStep()
        with Streamer(bridge.submit, make=plan.command):
            assert wait_until(lambda: bridge.state is Safety.STANDING)
            time.sleep(0.3)
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        t_safe = time_entered(bridge, Safety.SAFE)
        assert t_safe - bridge.cmd_deadline <= SAFE_BUDGET_S, t_safe - bridge.cmd_deadline
        assert states(bridge) == [Safety.IDLE, Safety.STANDING, Safety.STOPPING, Safety.SAFE]
        assert "watchdog" in bridge.stop_reason
        assert bridge._walker is None           # dropped at SAFE, as after a walk
    finally:
        bridge.stop()


def test_a_lost_server_stops_a_standing_robot() -> None:
    bridge = mock_bridge()
    try:
        with Streamer(bridge.submit, make=StandThenStep().command):
            assert wait_until(lambda: bridge.state is Safety.STANDING)
            bridge.safety.post_server_lost()
            assert wait_until(lambda: bridge.state is Safety.SAFE, 1.0)
        assert bridge.stop_reason == "server liveliness lost"
        assert Safety.WALKING not in states(bridge)
    finally:
        bridge.stop()


def test_walk_engine_velocity_and_footsteps_walk_a_zero_velocity_stands() -> None:
    bridge = mock_bridge()
    vel, step = [(0.0, 0.0, 0.0)], []         # the walk velocity; (lift, land) monotonic s

    def make(seq: int) -> schemas.RobotCommand:
        now, t = time.monotonic(), time.time()
        steps = [schemas.Footstep(side="R", x_m=0.0, y_m=-0.05, yaw_rad=0.0, t_s=land - now,
                                  lift_t_s=lift - now) for lift, land in step if lift > now]
        return schemas.RobotCommand(robot=1, seq=seq, stamp_s=t, valid_until_s=t + VALID_FOR_S,
                                    mode="walk", walk_vel=vel[0], footsteps=steps)
    try:
        with Streamer(bridge.submit, make=make):
            assert wait_until(lambda: bridge.state is Safety.STANDING)
            time.sleep(0.1)
            assert bridge.state is Safety.STANDING      # a zero velocity is no walk
            vel[0] = (0.1, 0.0, 0.0)
            assert wait_until(lambda: bridge.state is Safety.WALKING, 1.0)
            vel[0] = (0.0, 0.0, 0.0)
            assert wait_until(lambda: bridge.state is Safety.STANDING, 1.0)
            t0 = time.monotonic()
            step.append((t0 + LIFT_IN_S, t0 + LAND_IN_S))   # footsteps for the walk engine
            assert wait_until(lambda: bridge.state is Safety.WALKING, 1.0)
            assert wait_until(lambda: bridge.state is Safety.STANDING, 2.0)
            t_stand = time_entered(bridge, Safety.STANDING, t0)
            assert t0 + LAND_IN_S - 0.05 <= t_stand <= t0 + LAND_IN_S + 0.2, t_stand - t0
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        assert states(bridge) == [Safety.IDLE, Safety.STANDING, Safety.WALKING, Safety.STANDING,
                                  Safety.WALKING, Safety.STANDING, Safety.STOPPING, Safety.SAFE]
        assert bridge.backend.walk_calls[-1] == (0.0, 0.0, 0.0) and bridge.backend.footstep_calls
    finally:
        bridge.stop()


def test_the_simulator_given_footsteps_walks_until_their_landing() -> None:
    """A backend of its own motion (the kinematic simulator): the server's standing stream
    (com mode, no footsteps) is STANDING; a step given is WALKING until its commanded landing."""
    with sim_bridge() as (sim, clock, bridge):
        with clock.lock:
            com = sim.odometry_com(0)[0].copy()
            foot = sim.state().robots[0].feet_in_world[0].copy()     # the left sole
        step: list[tuple[float, float]] = []       # (lift, land) monotonic s

        def make(seq: int) -> schemas.RobotCommand:
            now, t = time.monotonic(), time.time()
            steps = [schemas.Footstep(side="L", x_m=float(foot[0, 3]), y_m=float(foot[1, 3]),
                                      yaw_rad=math.atan2(foot[1, 0], foot[0, 0]), t_s=land - now,
                                      lift_t_s=lift - now) for lift, land in step if lift > now]
            return schemas.RobotCommand(
                robot=1, seq=seq, stamp_s=t, valid_until_s=t + VALID_FOR_S, mode="com",
                com_ref=schemas.ComRef(pos_m=(float(com[0]), float(com[1]))), footsteps=steps)
        with Streamer(bridge.submit, make=make):
            assert wait_until(lambda: bridge.state is Safety.STANDING)
            time.sleep(0.3)
            assert states(bridge) == [Safety.IDLE, Safety.STANDING], bridge.transitions
            t0 = time.monotonic()
            step.append((t0 + LIFT_IN_S, t0 + LAND_IN_S))
            assert wait_until(lambda: bridge.state is Safety.WALKING, 1.0)
            time.sleep(LIFT_IN_S + 0.1)          # lifted: no longer sent, still the robot's
            assert bridge.state is Safety.WALKING
            assert wait_until(lambda: bridge.state is Safety.STANDING, 2.0)
            t_stand = time_entered(bridge, Safety.STANDING, t0)
            assert t0 + LAND_IN_S - 0.05 <= t_stand <= t0 + LAND_IN_S + 0.2, t_stand - t0
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        assert "watchdog" in bridge.stop_reason
