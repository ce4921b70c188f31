"""The thin robot-side process: commands in, joint targets to a backend, state out — and safety.

One :class:`Bridge` per robot runs the cycle (read, inputs, watchdog, send, publish) and
composes the concerns, each its own module: :mod:`robots.bridge_config` (its settings),
:mod:`robots.safety` (the state machine DISCONNECTED → IDLE → STANDING ⇄ WALKING → STOPPING →
SAFE, the e-stop latch), :mod:`robots.command_intake` (seq, deadlines),
:mod:`robots.bridge_commands` (what each command mode does, whether it walks or stands),
:mod:`robots.bridge_walker` (com mode: the walker that makes the joints, its brace),
:mod:`robots.bridge_targets` (the targets sent, their ramp and limits), :mod:`robots.safe_stop`
(the stop's arm compliance) and :mod:`robots.bridge_state` (the frame made finite, the state
message). The backend says what it can do
(:class:`~robots.backends.base.BackendCapabilities`); nothing here looks at its name.

A stop: commands late by ``brace_after_s`` brace the walker (no lift-off, CoM held, the swing
foot starting down over ``stop_lower_s``; a fresh command releases it); the command deadline
turns the brace into the stop (STOPPING: the arms' stiffness ramps over ``stop_ramp_s``); SAFE
once the ramp is over and the foot is down. The stop path cannot raise. The timing budget and
its derivation: docs/safety.md.

``clock`` (default ``time.monotonic``) is the time of deadlines, receipts and the walker; the
physics passes its simulated time (``robots.physics.plant``, ``server.app.sim_node``), so the robot
side's motion stays consistent with the physics even when the computer falls behind.
"""

from __future__ import annotations

import gc
import logging
import threading
import time
from typing import Callable

import numpy as np

from controller.params import GRAVITY_M_S2
from robots import fall_detector
from robots.backends.base import Backend, NonFiniteTarget, SensorFrame
from robots.bridge_commands import CommandModes
from robots.bridge_config import BridgeConfig
from robots.bridge_state import make_finite, robot_state
from robots.bridge_targets import JointTargets
from robots.bridge_walker import WalkerDrive, warm_up
from robots.com_walker import ComWalker
from robots.command_intake import CommandIntake
from robots.nao_model import default_model
from robots.safe_stop import ARM_JOINTS, StopRamp, compliant_arms
from robots.safety import COMMANDED, Safety, SafetyMachine
from robots.wire import schemas, topics
from robots.wire.link import RobotLink
from robots.wire.mailboxes import CommandQueue, RejectCounter

log = logging.getLogger("tandem.bridge")

__all__ = ["ARM_JOINTS", "Bridge", "BridgeConfig", "Safety"]   # importers' names stay here


class Bridge:
    """One robot's bridge around a ``backend``; ``node`` (optional) connects it to Zenoh."""

    def __init__(self, backend: Backend, config: BridgeConfig,
                 node: RobotLink | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``clock``: the monotonic time (s) of deadlines, receipts and the walker (a
        simulated pair passes its simulated time)."""
        self.backend = backend
        self.caps = backend.capabilities
        self.cfg = config
        self.node = node
        self.clock = clock
        self.rejects = node.rejects if node is not None else RejectCounter()
        self.commands = CommandQueue(clock=clock)
        self.safety = SafetyMachine(config.robot, clock)
        self.intake = CommandIntake(config.max_validity_s)
        self.drive = WalkerDrive(config.robot, config.heading, config.walker, config.stop_lower_s)
        self.stop_ramp = StopRamp()
        self.out = JointTargets()
        self.modes = CommandModes(backend, self.safety, self.intake, self.drive, self.out,
                                  self.safe_stop)
        self._seq = 0
        self.send_refused = 0
        self.sensor_nonfinite = 0
        self._frame: SensorFrame | None = None
        self._robot_mass_kg = default_model().total_mass      # the force observer's tare
        self._weight_n = self._robot_mass_kg * GRAVITY_M_S2   # the fall detector's FSR unit
        self.fall = fall_detector.FallState()
        self._reconnect_at = 0.0
        self._world_epoch = 0                # SensorFrame.world_epoch last seen
        self._stop_event = threading.Event()
        self._thread: threading.Thread | None = None
        if not self.caps.own_motion:
            warm_up()                            # the first IK solve is not in a robot cycle
        if node is not None:
            self.commands = node.command_queue(topics.cmd_key(config.pair, config.robot),
                                               expect_robot=config.robot, clock=clock)
            node.subscribe(topics.estop_key(config.pair), "estop", self.estop,
                           expect_robot=config.robot)
            node.liveliness(self._on_liveliness)

    # --- views -----------------------------------------------------------------------------
    @property
    def state(self) -> Safety:
        return self.safety.state

    @property
    def transitions(self) -> list[tuple[float, Safety, str]]:
        """(clock s, state, reason) of every state entered."""
        return self.safety.transitions

    @property
    def stop_reason(self) -> str:
        return self.safety.stop_reason

    @property
    def cmd_deadline(self) -> float:
        """The active command's deadline (clock s)."""
        return self.intake.deadline_s

    @property
    def last_frame(self) -> SensorFrame | None:
        """The sensor frame of the last cycle (None before the first, or when lost)."""
        return self._frame

    @property
    def _walker(self) -> ComWalker | None:
        return self.drive.walker

    @property
    def fallen(self) -> bool:
        """A fall is latched (:mod:`robots.fall_detector`): 'hold' cannot re-arm the robot."""
        return self.fall.fallen

    @property
    def ik_failures(self) -> int:
        """Com-mode IK solves whose joints were not used (the last finite ones were sent)."""
        return self.drive.ik_failures

    # --- inputs (any thread) ----------------------------------------------------------------
    def submit(self, cmd: schemas.RobotCommand) -> None:
        """Queue a command as if it came from Zenoh (already validated)."""
        self.commands.put(cmd)

    def estop(self, msg: schemas.EStop) -> None:
        """Engage or release the e-stop (applied at the next cycle)."""
        self.safety.post_estop(msg)

    def _on_liveliness(self, role: str, alive: bool) -> None:
        if role == self.cfg.server_role and not alive:
            self.safety.post_server_lost()

    # --- the stop -------------------------------------------------------------------------------
    def safe_stop(self, reason: str) -> None:
        """Begin a safe stop now. Cannot raise."""
        sm = self.safety
        try:
            if sm.state in (Safety.STOPPING, Safety.SAFE, Safety.DISCONNECTED):
                if sm.state is not Safety.DISCONNECTED:
                    sm.stop_reason = sm.stop_reason or reason
                return
            sm.stop_reason = reason
            now = self.clock()
            self.stop_ramp = StopRamp(now, None if self.out.k is None else self.out.k.copy())
            self.modes.end_motion()
            self.out.ramp = None
            self.drive.stop(now)
            sm.to(Safety.STOPPING, reason)
            try:
                self.backend.stop_walk()
            except BaseException:        # noqa: BLE001 - the stop path goes on regardless
                log.exception("stop_walk failed during safe stop")
        except BaseException:            # noqa: BLE001
            log.exception("safe stop bookkeeping failed")
            sm.state = Safety.STOPPING

    def _watch_fall(self, now: float, frame: SensorFrame) -> None:
        """Update the fall latch from ``frame``; a new fall stops the robot and becomes the
        stop's reason (also when it was already stopped). Cannot raise."""
        try:
            was = self.fall.fallen
            sample = fall_detector.sample_of(now, frame.imu_angles_rad, frame.gyro_rad_s,
                                             frame.fsr_n, frame.torso_xyz_m)
            self.fall = fall_detector.update(self.fall, sample, self.cfg.fall, self._weight_n)
            if self.fall.fallen and not was:
                log.warning("robot %d fell: %s", self.cfg.robot, self.fall.reason)
                self.safe_stop(self.fall.reason)
                if self.safety.state is not Safety.DISCONNECTED:
                    self.safety.stop_reason = self.fall.reason
            elif was and not self.fall.fallen:
                log.info("robot %d is up again: fall cleared, 'hold' re-arms it", self.cfg.robot)
        except Exception:                # noqa: BLE001 - a bad frame must not stop the cycle
            log.exception("fall detection failed")

    def _stop_done(self, now: float) -> bool:
        return self.stop_ramp.done(now, self.cfg.stop_ramp_s, self.drive.down_at_s())

    # --- command intake ---------------------------------------------------------------------
    def _handle_estop(self) -> None:
        msg = self.safety.take_estop()
        if msg is None:
            return
        if msg.engage:
            self.safe_stop(f"estop by {msg.operator}: {msg.reason}")
        else:
            log.info("robot %d: e-stop released by %s", self.cfg.robot, msg.operator)

    def _process_commands(self, now: float) -> None:
        for cmd, recv_s in self.commands.drain():
            try:
                self.modes.accept(cmd, recv_s, now, self._frame, self.fall)
            except schemas.MessageRejected as exc:
                self.rejects.count(topics.cmd_key(self.cfg.pair, self.cfg.robot), exc)
            except Exception as exc:     # noqa: BLE001 - a backend refusing a command → stop
                log.exception("command %d failed", cmd.seq)
                self.safe_stop(f"command failed: {exc}")

    # --- outputs -------------------------------------------------------------------------------
    def _targets(self, now: float, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray]:
        q, k = self.out.held(frame, now)                        # first frame: what is
        state = self.safety.state
        cmd = self.modes.active
        if state in COMMANDED and cmd is not None:
            if self.drive.walker is not None:
                q = self.drive.joints(now)
            elif self.out.ramp is not None:
                q = self.out.ramp.at(now)
            if cmd.stiffness is not None:
                k = self.modes.stiffness()
        elif state in (Safety.STOPPING, Safety.SAFE):
            if self.drive.walker is not None and state is Safety.STOPPING:
                q = self.drive.lowering_joints(now, q)              # a foot comes down
            ramp = self.stop_ramp
            k = compliant_arms(k, ramp.k0 if ramp.k0 is not None else k,
                               ramp.fraction(now, self.cfg.stop_ramp_s), self.cfg.arm_safe_stiffness)
        return self.out.limited(q, k, now)

    def _send(self, q: np.ndarray, k: np.ndarray, now: float) -> None:
        try:
            self.backend.send(q, k)              # never sends a non-finite value
        except NonFiniteTarget:
            self.send_refused += 1
            self.safe_stop("non-finite joint target refused")
            return
        self.out.sent(q, k, now)

    def make_state(self, frame: SensorFrame) -> schemas.RobotState:
        """The RobotState message for one sensor frame."""
        self._seq += 1
        walker_walks = self.safety.state in COMMANDED and self.drive.walker is not None
        return robot_state(
            frame, robot=self.cfg.robot, seq=self._seq, backend=self.backend.name,
            safety=str(self.safety.state), estop=self.safety.estop_latched,
            targets=None if self.caps.own_motion else self.out.q_rad, standing=not walker_walks,
            mass_kg=self._robot_mass_kg, last_cmd_seq=self.intake.last_seq,
            cmd_rejected=self.rejects.total, cmd_overflow=self.commands.overflow,
            stop_reason=self.safety.stop_reason, fallen=self.fall.fallen)

    # --- the cycle -----------------------------------------------------------------------------
    def step(self) -> None:
        """One robot cycle: read sensors, apply inputs and watchdog, send targets, publish."""
        sm = self.safety
        now = self.clock()
        if sm.state is Safety.DISCONNECTED and self._frame is None and now < self._reconnect_at:
            time.sleep(min(0.01, self._reconnect_at - now))
            return
        try:
            if sm.state is Safety.DISCONNECTED and self._frame is None:
                self.backend.open()
            frame = self.backend.read(self.cfg.read_timeout_s)
            self.sensor_nonfinite += make_finite(frame, self._frame)
        except Exception as exc:         # noqa: BLE001 - any backend failure: disconnected
            self._lost(exc)
            return
        now = self.clock()
        first = self._frame is None
        self._frame = frame
        if first:
            self.out.forget()
            was_connected = sm.was_connected
            if was_connected:                # a reconnect: keep holding, stay safe
                self.stop_ramp = StopRamp(now, frame.joint_stiffness.copy())
            sm.to(Safety.SAFE if was_connected else Safety.IDLE, "sensors")
        if frame.world_epoch != self._world_epoch:
            self._world_epoch = frame.world_epoch
            if not first:            # the world was reset: hold the posture it restarts in
                self.out.forget()
                self.safe_stop("simulation reset")
        self._watch_fall(now, frame)
        self._handle_estop()
        self._process_commands(now)
        if sm.take_server_lost() and sm.state in COMMANDED:     # STANDING as WALKING
            self.safe_stop("server liveliness lost")
        if sm.state in COMMANDED and self.intake.expired(now):
            self.safe_stop("watchdog: no valid command within its deadline")
        elif sm.state in COMMANDED and self.intake.late_s(now) >= self.cfg.brace_after_s:
            self.drive.brace(now)           # late: brace, reversibly, for the stop to come
        try:
            q, k = self._targets(now, frame)
            self._send(q, k, now)
        except Exception as exc:         # noqa: BLE001
            log.exception("sending targets failed")
            self.safe_stop(f"send failed: {exc}")
        if sm.state in COMMANDED and self.drive.stuck_s(now) >= self.cfg.ik_stuck_s:
            # the joints have been held this long: the robot no longer follows its commands
            self.safe_stop(f"com-mode IK unreachable for {self.cfg.ik_stuck_s:g} s: "
                           f"{self.drive.last_error}")
        # STANDING ⇄ WALKING: the walker is at ``now``; WALKING only asks whether
        sm.settle(self.modes.walking(now, why=sm.state is not Safety.WALKING))
        if sm.state is Safety.STOPPING and self._stop_done(now):
            sm.to(Safety.SAFE, sm.stop_reason)
            self.drive.end()
        self._publish(frame)

    def _publish(self, frame: SensorFrame) -> None:
        if self.node is None:
            return
        try:
            self.node.publish(topics.state_key(self.cfg.pair, self.cfg.robot),
                              self.make_state(frame), reliable=False)
        except Exception:                # noqa: BLE001 - a bad state message must not stop us
            log.exception("publishing state failed")

    def _lost(self, exc: Exception) -> None:
        if self.safety.state is not Safety.DISCONNECTED:
            log.warning("robot %d: backend lost: %s", self.cfg.robot, exc)
            self.safe_stop(f"backend lost: {exc}")
            self.drive.end()
            self.safety.to(Safety.DISCONNECTED, f"backend lost: {exc}")
        self._frame = None
        self._reconnect_at = self.clock() + self.cfg.reconnect_period_s
        try:
            self.backend.close()
        except BaseException:            # noqa: BLE001
            pass

    def run(self, stop: threading.Event | None = None, duration_s: float | None = None) -> None:
        """Cycle until ``stop`` is set or ``duration_s`` passed, then :meth:`shutdown`.

        Everything the interpreter holds when the cycle starts is frozen out of the garbage
        collector's full passes (``gc.freeze``; `tandem bridge` collects first): one full pass
        over a host process's models and modules can stall every thread for longer than a
        command's deadline (docs/fall-detection.md)."""
        gc.freeze()
        stop = stop or self._stop_event
        end = None if duration_s is None else self.clock() + duration_s
        try:
            while not stop.is_set() and (end is None or self.clock() < end):
                self.step()
        finally:
            self.shutdown()

    def start(self) -> None:
        """Run in a background thread (tests); :meth:`stop` ends it."""
        self._thread = threading.Thread(target=self.run, name=f"bridge{self.cfg.robot}",
                                        daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop_event.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def shutdown(self, cycles: int = 3) -> None:
        """Safe stop, send a few hold cycles, close the backend. Cannot raise."""
        try:
            self.safe_stop("shutdown")
            for _ in range(cycles):
                if self._frame is None or self.out.q_rad is None:
                    break
                frame = self._frame
                try:
                    frame = self.backend.read(self.cfg.read_timeout_s)
                except Exception:        # noqa: BLE001
                    pass
                q, k = self._targets(self.clock(), frame)
                self._send(q, k, self.clock())
        except BaseException:            # noqa: BLE001
            log.exception("shutdown stop cycles failed")
        try:
            self.backend.close()
        except BaseException:            # noqa: BLE001
            log.exception("closing the backend failed")
