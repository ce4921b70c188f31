"""The thin robot-side process: commands in, joint targets to a backend, state out — and safety.

Safety is an explicit state machine owned here, not by the server::

    DISCONNECTED --first sensor frame--> IDLE --active command--> WALKING
    WALKING --deadline missed | 'stop' | server liveliness lost | e-stop--> STOPPING --ramp--> SAFE
    SAFE --'hold' command (re-arm, refused while e-stop is latched)--> IDLE
    any --backend lost--> DISCONNECTED --reconnected--> SAFE

Safe stop = stop walking in place, hold the posture (legs/head at their last targets, unchanged
stiffness; in com mode a foot in the air is put down first, see below) and make the arms
compliant (stiffness ramped to ``arm_safe_stiffness`` over ``stop_ramp_s``, targets following
the measured arm angles). A command's deadline is
``receipt + (valid_until_s - stamp_s)`` on this process's monotonic clock (robust to clock
offsets between machines), capped at ``max_validity_s``. The stop path cannot raise.

Com mode (CoM reference + footsteps) on any backend but the simulator (which does its own IK):
a :class:`~robots.com_walker.ComWalker`, anchored on the measured posture when com mode starts,
turns the latest reference into joints at every cycle; they take the same path as joint
targets (velocity clamp, limits, finite check). The command's ``hand_offset_m`` (the server's
compliant hand displacement, torso frame) shifts the walker's hand targets. A 'hold' ends the
walk, and the offset with it: the feet stay where they are (targets held), the next com command
anchors a new walker. A safe stop with a foot in the air keeps the walker through STOPPING on
its stop plan (:meth:`~robots.com_walker.ComWalker.stop_in_place`: no more steps, CoM frozen,
that foot lowered straight down over ``stop_lower_s``, shorter than ``stop_ramp_s`` so it is
down before SAFE) — its joints take the same path, the arms still go compliant — and drops it
at SAFE; a stop with both feet down drops it at once. If the walker fails during the stop
(raises, an IK failure), the last targets are held and it is logged. The simulator ignores
``hand_offset_m`` (see :class:`~robots.backends.sim.SimBackend`), and so does the walker on a
backend with ``compliant_grasp`` (the physics: its grip springs are the compliant arms).

``clock`` (default ``time.monotonic``) is the time of deadlines, receipts and the walker; the
physics passes its simulated time (``robots.physics.plant``, ``server.sim_node``), so the robot
side's motion stays consistent with the physics even when the computer falls behind.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import threading
import time
from typing import Any, Callable

import numpy as np

from robots.backends.base import Backend, SensorFrame, cop_from_fsr
from robots.com_walker import ComReference, ComWalker, WalkerParams, warm_up
from robots.force_observer import hand_force_xy_n, hand_force_z_n
from robots.kinematics import default_kinematics
from robots.nao_joints import ARM_JOINT_INDICES, JOINT_LIMITS_RAD, JOINT_VEL_LIMITS_RAD_S
from robots.nao_model import default_model
from server import schemas, transport

log = logging.getLogger("tandem.bridge")

ARM_JOINTS = np.array(ARM_JOINT_INDICES)
_LO = np.array([lo for lo, _ in JOINT_LIMITS_RAD])
_HI = np.array([hi for _, hi in JOINT_LIMITS_RAD])
_VMAX = np.array(JOINT_VEL_LIMITS_RAD_S)


class Safety(enum.StrEnum):
    DISCONNECTED = "DISCONNECTED"
    IDLE = "IDLE"
    WALKING = "WALKING"
    STOPPING = "STOPPING"
    SAFE = "SAFE"


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """Bridge settings; times in s, stiffness 0..1."""
    robot: int
    pair: str = "default"
    max_validity_s: float = 0.5          # a command is never trusted longer than this
    stop_ramp_s: float = 0.12            # STOPPING → SAFE (well within the 250 ms budget)
    stop_lower_s: float = 0.09           # com mode: a foot in the air is lowered over this
    arm_safe_stiffness: float = 0.1
    server_role: str = "server"          # its liveliness leaving triggers a safe stop
    read_timeout_s: float = 0.1
    reconnect_period_s: float = 0.5
    heading_rad: float | None = None     # com mode: odometry heading (None: robot 1 0, robot 2 π)
    walker: WalkerParams = WalkerParams()

    @property
    def heading(self) -> float:
        if self.heading_rad is not None:
            return self.heading_rad
        return 0.0 if self.robot == 1 else math.pi


class Bridge:
    """One robot's bridge around a ``backend``; ``node`` (optional) connects it to Zenoh."""

    def __init__(self, backend: Backend, config: BridgeConfig,
                 node: transport.Node | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``clock``: the monotonic time (s) of deadlines, receipts and the walker (a
        simulated pair passes its simulated time)."""
        self.backend = backend
        self.cfg = config
        self.node = node
        self.clock = clock
        self.rejects = node.rejects if node is not None else transport.RejectCounter()
        self.commands = transport.CommandQueue(clock=clock)
        self.transitions: list[tuple[float, Safety, str]] = []   # (monotonic s, state, reason)
        self._state = Safety.DISCONNECTED
        self._lock = threading.Lock()
        self._estop_latched = False
        self._estop_pending: schemas.EStop | None = None
        self._server_lost = False
        self._seq = 0
        self._last_cmd_seq = -1
        self._cmd: schemas.RobotCommand | None = None
        self.cmd_deadline = 0.0              # monotonic s; the active command's deadline
        self._interp: tuple[np.ndarray, np.ndarray, float, float] | None = None
        self._cmd_period = 1.0 / 60.0
        self._last_cmd_recv: float | None = None
        self._out_q: np.ndarray | None = None
        self._out_k: np.ndarray | None = None
        self._out_t = 0.0
        self._stop_t0 = 0.0
        self._stop_k0: np.ndarray | None = None
        self.stop_reason = ""
        self.send_refused = 0
        self.sensor_nonfinite = 0
        self._walker: ComWalker | None = None
        self._walker_failures_done = 0
        self._frame: SensorFrame | None = None
        self._robot_mass_kg = default_model().total_mass      # the force observer's tare
        self._reconnect_at = 0.0
        self._stop_event = threading.Event()
        self._thread: threading.Thread | None = None
        if backend.name != "sim":
            warm_up()                            # the first IK solve is not in a robot cycle
        if node is not None:
            self.commands = node.command_queue(transport.cmd_key(config.pair, config.robot),
                                               expect_robot=config.robot, clock=clock)
            node.subscribe(transport.estop_key(config.pair), "estop", self.estop,
                           expect_robot=config.robot)
            node.liveliness(self._on_liveliness)

    # --- inputs (any thread) ----------------------------------------------------------------
    @property
    def state(self) -> Safety:
        return self._state

    @property
    def last_frame(self) -> SensorFrame | None:
        """The sensor frame of the last cycle (None before the first, or when lost)."""
        return self._frame

    def submit(self, cmd: schemas.RobotCommand) -> None:
        """Queue a command as if it came from Zenoh (already validated)."""
        self.commands.put(cmd)

    def estop(self, msg: schemas.EStop) -> None:
        """Engage or release the e-stop (applied at the next cycle)."""
        with self._lock:
            self._estop_pending = msg

    def _on_liveliness(self, role: str, alive: bool) -> None:
        if role == self.cfg.server_role and not alive:
            self._server_lost = True

    # --- state machine -----------------------------------------------------------------------
    def _transition(self, new: Safety, reason: str) -> None:
        if new is not self._state:
            self._state = new
            self.transitions.append((self.clock(), new, reason))
            log.info("robot %d: %s (%s)", self.cfg.robot, new, reason)

    def safe_stop(self, reason: str) -> None:
        """Begin a safe stop now. Cannot raise."""
        try:
            if self._state in (Safety.STOPPING, Safety.SAFE, Safety.DISCONNECTED):
                if self._state is not Safety.DISCONNECTED:
                    self.stop_reason = self.stop_reason or reason
                return
            self.stop_reason = reason
            self._stop_t0 = self.clock()
            self._stop_k0 = None if self._out_k is None else self._out_k.copy()
            self._cmd = None
            self._interp = None
            self._stop_walker(self._stop_t0)
            self._transition(Safety.STOPPING, reason)
            try:
                self.backend.stop_walk()
            except BaseException:        # noqa: BLE001 - the stop path goes on regardless
                log.exception("stop_walk failed during safe stop")
        except BaseException:            # noqa: BLE001
            log.exception("safe stop bookkeeping failed")
            self._state = Safety.STOPPING

    def _reject(self, exc: schemas.MessageRejected) -> None:
        self.rejects.count(transport.cmd_key(self.cfg.pair, self.cfg.robot), exc)

    def _handle_estop(self) -> None:
        with self._lock:
            msg, self._estop_pending = self._estop_pending, None
        if msg is None:
            return
        if msg.engage:
            self._estop_latched = True
            self.safe_stop(f"estop by {msg.operator}: {msg.reason}")
        else:
            self._estop_latched = False
            log.info("robot %d: e-stop released by %s", self.cfg.robot, msg.operator)

    def _accept(self, cmd: schemas.RobotCommand, recv_s: float, now: float) -> None:
        if cmd.seq <= self._last_cmd_seq:
            raise schemas.MessageRejected("stale", f"seq {cmd.seq} <= {self._last_cmd_seq}")
        deadline = recv_s + min(cmd.valid_until_s - cmd.stamp_s, self.cfg.max_validity_s)
        if deadline <= now:
            raise schemas.MessageRejected("expired", f"seq {cmd.seq} arrived past its deadline")
        if cmd.mode == "walk" and cmd.walk_vel is not None and not self.backend.has_walk_engine:
            raise schemas.MessageRejected("unsupported", f"{self.backend.name} cannot walk")
        if cmd.mode == "stop":
            self._last_cmd_seq = cmd.seq
            self.safe_stop("stop command")
            return
        if cmd.mode == "hold":
            if self._estop_latched:
                raise schemas.MessageRejected("estop", "e-stop latched: release it first")
            if self._state is Safety.STOPPING:
                raise schemas.MessageRejected("not_armed", "still stopping")
            self._last_cmd_seq = cmd.seq
            if self._state is Safety.WALKING:
                self.backend.stop_walk()
            if self._state in (Safety.SAFE, Safety.WALKING):
                self._interp = None
                self._end_walk()
                self._cmd = None
                self.stop_reason = ""
                self._transition(Safety.IDLE, "hold command")
            return
        if self._state not in (Safety.IDLE, Safety.WALKING):
            raise schemas.MessageRejected("not_armed", f"{self._state}: send 'hold' to re-arm")
        ref, walker = self._walk_reference(cmd, recv_s)
        self._last_cmd_seq = cmd.seq
        if self._last_cmd_recv is not None:
            self._cmd_period = float(np.clip(0.8 * self._cmd_period
                                             + 0.2 * (recv_s - self._last_cmd_recv), 0.005, 0.05))
        self._last_cmd_recv = recv_s
        if walker is not None:                   # com mode starts: the walker takes the legs
            if self._cmd is not None and self._cmd.mode == "walk":
                self.backend.stop_walk()
            self._walker, self._interp = walker, None
        elif ref is not None and self._walker is not None:
            self._walker.update(ref)
        else:
            self._end_walk()
        self._cmd = cmd
        self.cmd_deadline = deadline
        if ref is None and cmd.joint_pos_rad is not None and self._out_q is not None:
            target = np.clip(np.array(cmd.joint_pos_rad), _LO, _HI)
            start = self._interp[1] if self._interp is not None else self._out_q.copy()
            self._interp = (start, target, recv_s, self._cmd_period)   # previous → new target
        if cmd.walk_vel is not None and self.backend.has_walk_engine:
            self.backend.walk(*cmd.walk_vel)
        if ref is None and (cmd.footsteps or (cmd.mode == "com" and self.backend.name == "sim")):
            self.backend.footsteps(cmd.footsteps)     # com mode: the list replaces the plan
        if cmd.com_ref is not None:
            self.backend.set_com_ref(cmd.com_ref.pos_m, cmd.com_ref.vel_m_s)
        self._transition(Safety.WALKING, f"command {cmd.seq} ({cmd.mode})")

    def _walk_reference(self, cmd: schemas.RobotCommand, recv_s: float
                        ) -> tuple[ComReference | None, ComWalker | None]:
        """A com command's checked reference (None if the walker does not take this command)
        and, if com mode starts with it, a new walker anchored on the measured posture.
        MessageRejected before anything changed."""
        if cmd.mode != "com" or self.backend.name == "sim":      # the simulator does its own IK
            return None, None
        try:
            ref = ComReference.from_command(cmd, recv_s)
        except ValueError as exc:
            raise schemas.MessageRejected("invalid", str(exc)) from None
        if self.backend.compliant_grasp:        # its springs are the compliant arms
            ref = dataclasses.replace(ref, hand_offset_m=np.zeros(3))
        if self._walker is not None or self._frame is None:
            return ref, None
        try:
            return ref, ComWalker(self._frame.joint_pos_rad, ref, self.cfg.heading,
                                  self.cfg.walker)
        except ValueError as exc:
            raise schemas.MessageRejected("not_standing", str(exc)) from None

    def _end_walk(self) -> None:
        walker, self._walker = self._walker, None
        if walker is not None:
            self._walker_failures_done += walker.failures

    def _stop_walker(self, t_s: float) -> None:
        """A safe stop: keep the walker only to lower a foot in the air. Cannot raise."""
        walker = self._walker
        if walker is None:
            return
        try:
            side = walker.stop_in_place(t_s, self.cfg.stop_lower_s)
        except Exception:                # noqa: BLE001 - the stop path goes on regardless
            log.exception("robot %d: stopping the walker in place failed", self.cfg.robot)
            side = None
        if side is None:
            self._end_walk()
        else:
            log.info("robot %d: safe stop lowers the %s foot", self.cfg.robot, side)

    def _lowering_joints(self, now: float, held: np.ndarray) -> np.ndarray:
        """The stopped walker's joints (STOPPING), or ``held`` — and the walker dropped — if it
        fails (raises, an IK failure, non-finite). Cannot raise."""
        walker = self._walker
        try:
            if walker is None or not walker.stopped:
                raise ValueError("no stopped walker")
            before = walker.failures
            q = walker.joints(now)
            if walker.failures > before:
                raise ValueError(walker.last_error)
            if q.shape != held.shape or not np.isfinite(q).all():
                raise ValueError("non-finite joints")
            return q
        except Exception as exc:         # noqa: BLE001 - the stop path goes on regardless
            log.warning("robot %d: lowering the foot failed, holding the last targets: %s",
                        self.cfg.robot, exc)
            self._end_walk()
            return held

    @property
    def ik_failures(self) -> int:
        """Com-mode IK solves whose joints were not used (the last finite ones were sent)."""
        return self._walker_failures_done + (0 if self._walker is None else self._walker.failures)

    def _walker_joints(self, now: float) -> np.ndarray:
        walker = self._walker
        assert walker is not None
        before = walker.failures
        q = walker.joints(now)
        if walker.failures > before and walker.failures % 100 == 1:
            log.warning("robot %d: com-mode IK failed %d times, holding the last joints: %s",
                        self.cfg.robot, walker.failures, walker.last_error)
        return q

    def _process_commands(self, now: float) -> None:
        for cmd, recv_s in self.commands.drain():
            try:
                self._accept(cmd, recv_s, now)
            except schemas.MessageRejected as exc:
                self._reject(exc)
            except Exception as exc:     # noqa: BLE001 - a backend refusing a command → stop
                log.exception("command %d failed", cmd.seq)
                self.safe_stop(f"command failed: {exc}")

    # --- outputs -------------------------------------------------------------------------------
    def _targets(self, now: float, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray]:
        if self._out_q is None or self._out_k is None:          # first frame: hold what is
            self._out_q, self._out_k = frame.joint_pos_rad.copy(), frame.joint_stiffness.copy()
            self._out_t = now
        q, k = self._out_q.copy(), self._out_k.copy()
        if self._state is Safety.WALKING and self._cmd is not None:
            if self._walker is not None:
                q = self._walker_joints(now)
            elif self._interp is not None:
                q0, q1, t0, period = self._interp
                q = q0 + (q1 - q0) * min(1.0, (now - t0) / period)
            if self._cmd.stiffness is not None:
                k = np.array(self._cmd.stiffness)
        elif self._state in (Safety.STOPPING, Safety.SAFE):
            if self._walker is not None and self._state is Safety.STOPPING:
                q = self._lowering_joints(now, q)                   # a foot comes down
            q[ARM_JOINTS] = frame.joint_pos_rad[ARM_JOINTS]         # arms follow: compliant
            k0 = self._stop_k0 if self._stop_k0 is not None else k
            a = min(1.0, (now - self._stop_t0) / self.cfg.stop_ramp_s)
            k[ARM_JOINTS] = k0[ARM_JOINTS] + a * (
                np.minimum(k0[ARM_JOINTS], self.cfg.arm_safe_stiffness) - k0[ARM_JOINTS])
        dt = float(np.clip(now - self._out_t, 1e-3, 0.05))
        step = _VMAX * dt
        q = np.clip(np.clip(q, self._out_q - step, self._out_q + step), _LO, _HI)
        return q, np.clip(k, 0.0, 1.0)

    def _send(self, q: np.ndarray, k: np.ndarray, now: float) -> None:
        if not (np.isfinite(q).all() and np.isfinite(k).all()):   # never send non-finite
            self.send_refused += 1
            self.safe_stop("non-finite joint target refused")
            return
        self.backend.send(q, k)
        self._out_q, self._out_k, self._out_t = q, k, now

    def _sanitize(self, frame: SensorFrame) -> SensorFrame:
        for f in dataclasses.fields(frame):
            value = getattr(frame, f.name)
            if isinstance(value, np.ndarray) and not np.isfinite(value).all():
                self.sensor_nonfinite += 1
                prev = None if self._frame is None else getattr(self._frame, f.name)
                fallback = prev if prev is not None and prev.shape == value.shape else None
                setattr(frame, f.name, fallback if fallback is not None else
                        np.nan_to_num(value, nan=0.0, posinf=0.0, neginf=0.0))
        return frame

    def make_state(self, frame: SensorFrame) -> schemas.RobotState:
        """The RobotState message for one sensor frame."""
        cop_l, cop_r, f_l, f_r = cop_from_fsr(frame.fsr_n)

        def tup(a: np.ndarray | None) -> Any:
            return None if a is None else tuple(float(x) for x in a)
        hand = None if frame.hand_force_n is None else np.clip(frame.hand_force_n, -1e3, 1e3)
        self._seq += 1
        return schemas.RobotState(
            robot=self.cfg.robot, seq=self._seq, stamp_s=time.time(),
            joint_pos_rad=[float(x) for x in np.clip(frame.joint_pos_rad, -6.28, 6.28)],
            joint_stiffness=[float(x) for x in np.clip(frame.joint_stiffness, 0.0, 1.0)],
            joint_target_rad=None if self._out_q is None or self.backend.name == "sim" else
            [float(x) for x in np.clip(self._out_q, -6.28, 6.28)],
            safety=str(self._state), backend=self.backend.name, com_pos_m=tup(frame.com_pos_m),
            com_vel_m_s=tup(frame.com_vel_m_s), torso_xyz_m=tup(frame.torso_xyz_m),
            torso_rpy_rad=tup(frame.torso_rpy_rad), imu_angles_rad=tup(frame.imu_angles_rad),
            gyro_rad_s=tup(frame.gyro_rad_s), cop_left_m=tup(cop_l), cop_right_m=tup(cop_r),
            foot_force_n=(f_l, f_r), walking=frame.walking, estop=self._estop_latched,
            # a backend that measures the hands' force (the physics) reports it; otherwise
            # the force observer estimates it from the FSRs (§8.2.1)
            hand_force_z_n=hand_force_z_n(frame.fsr_n, self._robot_mass_kg) if hand is None
            else -float(hand[2]),
            hand_force_n=self._hand_force_xy(frame) if hand is None else tup(hand[:2]),
            battery=frame.battery, last_cmd_seq=self._last_cmd_seq,
            cmd_rejected=self.rejects.total, cmd_overflow=self.commands.overflow,
            stop_reason=self.stop_reason[:256])

    def _hand_force_xy(self, frame: SensorFrame) -> tuple[float, float] | None:
        """The force observer's horizontal hand force (§8.2.1), only while standing: walking,
        the CoM's acceleration and the swing foot's contact make the CoP unreliable."""
        if frame.walking or (self._state is Safety.WALKING and self._walker is not None):
            return None
        fk = default_kinematics().forward(frame.joint_pos_rad)
        return hand_force_xy_n(frame.fsr_n, fk, self._robot_mass_kg)

    # --- the cycle -----------------------------------------------------------------------------
    def step(self) -> None:
        """One robot cycle: read sensors, apply inputs and watchdog, send targets, publish."""
        now = self.clock()
        if self._state is Safety.DISCONNECTED and self._frame is None and now < self._reconnect_at:
            time.sleep(min(0.01, self._reconnect_at - now))
            return
        try:
            if self._state is Safety.DISCONNECTED and self._frame is None:
                self.backend.open()
            frame = self._sanitize(self.backend.read(self.cfg.read_timeout_s))
        except Exception as exc:         # noqa: BLE001 - any backend failure: disconnected
            self._lost(exc)
            return
        now = self.clock()
        first = self._frame is None
        self._frame = frame
        if first:
            self._out_q = self._out_k = None
            was_connected = any(s is not Safety.DISCONNECTED for _, s, _ in self.transitions)
            if was_connected:                # a reconnect: keep holding, stay safe
                self._stop_t0, self._stop_k0 = now, frame.joint_stiffness.copy()
            self._transition(Safety.SAFE if was_connected else Safety.IDLE, "sensors")
        self._handle_estop()
        self._process_commands(now)
        if self._server_lost:
            self._server_lost = False
            if self._state is Safety.WALKING:
                self.safe_stop("server liveliness lost")
        if self._state is Safety.WALKING and now > self.cmd_deadline:
            self.safe_stop("watchdog: no valid command within its deadline")
        try:
            q, k = self._targets(now, frame)
            self._send(q, k, now)
        except Exception as exc:         # noqa: BLE001
            log.exception("sending targets failed")
            self.safe_stop(f"send failed: {exc}")
        if self._state is Safety.STOPPING and now - self._stop_t0 >= self.cfg.stop_ramp_s:
            self._transition(Safety.SAFE, self.stop_reason)
            self._end_walk()
        self._publish(frame)

    def _publish(self, frame: SensorFrame) -> None:
        if self.node is None:
            return
        try:
            self.node.publish(transport.state_key(self.cfg.pair, self.cfg.robot),
                              self.make_state(frame), reliable=False)
        except Exception:                # noqa: BLE001 - a bad state message must not stop us
            log.exception("publishing state failed")

    def _lost(self, exc: Exception) -> None:
        if self._state is not Safety.DISCONNECTED:
            log.warning("robot %d: backend lost: %s", self.cfg.robot, exc)
            self.safe_stop(f"backend lost: {exc}")
            self._end_walk()
            self._transition(Safety.DISCONNECTED, f"backend lost: {exc}")
        self._frame = None
        self._reconnect_at = self.clock() + self.cfg.reconnect_period_s
        try:
            self.backend.close()
        except BaseException:            # noqa: BLE001
            pass

    def run(self, stop: threading.Event | None = None, duration_s: float | None = None) -> None:
        """Cycle until ``stop`` is set or ``duration_s`` passed, then :meth:`shutdown`."""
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
                if self._frame is None or self._out_q is None:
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
