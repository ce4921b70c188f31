"""The bridge's command modes: what each accepted command does to the robot's safety state.

``stop`` begins a safe stop. ``hold`` re-arms a SAFE robot (IDLE), and stops a commanded one
(STANDING or WALKING) there; it is refused while the e-stop or a fall is latched, or the stop is
not over. The active modes need an armed robot (IDLE, STANDING or WALKING; an IDLE one becomes
STANDING): ``walk`` (the backend's walk engine, if it has one), ``joints`` (a ramp to them,
:mod:`robots.bridge_targets`) and ``com`` — the bridge's walker makes the joints
(:mod:`robots.bridge_walker`) unless the backend does its own motion, which then gets the
footsteps and the CoM reference. A refused command raises
:class:`~robots.wire.schemas.MessageRejected` before anything changed.

Whether a commanded robot walks or stands is :meth:`CommandModes.walking`, asked once per robot
cycle (:meth:`robots.safety.SafetyMachine.settle`): the walker's foot in the air or its steps
pending, a non-zero walk-engine velocity, or footsteps given to the backend that have not landed
by their commanded times. Joint mode alone never walks (robots/safety.py).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from robots.backends.base import Backend, SensorFrame
from robots.bridge_targets import JointTargets
from robots.bridge_walker import WalkerDrive
from robots.command_intake import CommandIntake
from robots.fall_detector import FallState
from robots.safety import ARMED, COMMANDED, Safety, SafetyMachine
from robots.swing import footstep_times
from robots.wire import schemas

WALKS = "walking"     # CommandModes.walking's reason when it is not asked why


class CommandModes:
    """One robot's commands applied to its ``safety`` machine, ``drive``, joint targets
    ``out`` and ``backend``; ``stop(reason)`` is the bridge's safe stop."""

    def __init__(self, backend: Backend, safety: SafetyMachine, intake: CommandIntake,
                 drive: WalkerDrive, out: JointTargets, stop: Callable[[str], None]) -> None:
        self.backend, self.caps = backend, backend.capabilities
        self.safety, self.intake, self.drive, self.out, self.stop = \
            safety, intake, drive, out, stop
        self.active: schemas.RobotCommand | None = None   # the active command (None: none)
        self.walk_vel: tuple[float, float, float] | None = None   # the walk engine's, last given
        self._steps: list[tuple[float, float]] = []   # (lift s, land s) of footsteps given to
        #                                               the backend, on the bridge's clock
        self._stiffness: tuple[schemas.RobotCommand | None, np.ndarray | None] = (None, None)

    def end_motion(self) -> None:
        """Forget the active command and the motion it gave (a stop, a 'hold'). Cannot raise."""
        self.active = None
        self.walk_vel = None
        self._steps = []

    def stiffness(self) -> np.ndarray | None:
        """The active command's stiffness (0..1, LoLA order) as an array, made once per command
        (a robot cycles more often than commands come) and not to be changed in place; None
        without an active command or its stiffness."""
        cmd = self.active
        if cmd is None or cmd.stiffness is None:
            return None
        of, k = self._stiffness
        if of is not cmd:
            k = np.array(cmd.stiffness)
            self._stiffness = (cmd, k)
        return k

    def walking(self, now_s: float, why: bool = True) -> str | None:
        """Why the robot walks at ``now_s``, or None: its feet are planted, no step pending —
        the walker's (com mode), the walk engine's velocity, the backend's footsteps by their
        commanded landings. Joint targets never count (they are a posture). Without ``why``
        the reason is the constant :data:`WALKS` (a transition that is not taken needs none)."""
        walker = self.drive.walker
        if walker is not None and not walker.stopped:
            if walker.swinging is not None:
                return f"the {walker.swinging} foot lifts" if why else WALKS
            if walker.pending:
                return f"{len(walker.pending)} steps pending" if why else WALKS
        if self.walk_vel is not None and any(v != 0.0 for v in self.walk_vel):
            return f"walk velocity {self.walk_vel}" if why else WALKS
        if self._steps:
            self._steps = [s for s in self._steps if s[1] > now_s]
        if self._steps:
            if not why:
                return WALKS
            return f"{len(self._steps)} footsteps given, the last landing at " \
                f"{max(land for _, land in self._steps):.2f} s"
        return None

    def _given(self, steps: list[schemas.Footstep], recv_s: float, now_s: float) -> None:
        """The backend was given ``steps`` (times from ``recv_s``, as the walker reads them):
        they replace the steps not lifted by ``now_s``; one lifted is the robot's own until it
        lands."""
        kept = [s for s in self._steps if s[0] <= now_s < s[1]]
        self._steps = kept + footstep_times(steps, recv_s)

    def accept(self, cmd: schemas.RobotCommand, recv_s: float, now_s: float,
               frame: SensorFrame | None, fall: FallState) -> None:
        """Apply ``cmd``, received at ``recv_s`` (the bridge's clock, s), at ``now_s``;
        ``frame``: the last sensor frame (a com walk starts from its posture), ``fall``: the
        fall latch. Raises MessageRejected (nothing changed) if the state refuses it."""
        sm = self.safety
        deadline = self.intake.deadline_of(cmd, recv_s, now_s)
        if cmd.mode == "walk" and cmd.walk_vel is not None and not self.caps.walk_engine:
            raise schemas.MessageRejected("unsupported", f"{self.backend.name} cannot walk")
        if cmd.mode == "stop":
            self.intake.take_seq(cmd)
            self.stop("stop command")
            return
        if cmd.mode == "hold":
            if sm.estop_latched:
                raise schemas.MessageRejected("estop", "e-stop latched: release it first")
            if fall.fallen:
                raise schemas.MessageRejected(
                    "fallen", f"{fall.reason}: stand the robot up (or reset the "
                    "simulation); it re-arms once upright on its feet")
            if sm.state is Safety.STOPPING:
                raise schemas.MessageRejected("not_armed", "still stopping")
            self.intake.take_seq(cmd)
            if sm.state in COMMANDED:
                self.backend.stop_walk()
            if sm.state is Safety.SAFE or sm.state in COMMANDED:
                self.out.ramp = None
                self.drive.end()
                self.end_motion()
                sm.stop_reason = ""
                sm.to(Safety.IDLE, "hold command")
            return
        if sm.state not in ARMED:
            raise schemas.MessageRejected("not_armed", f"{sm.state}: send 'hold' to re-arm")
        walks = cmd.mode == "com" and not self.caps.own_motion    # the walker makes the joints
        ref, walker = (self.drive.reference(cmd, recv_s, frame, self.caps.compliant_grasp)
                       if walks else (None, None))
        self.intake.take(cmd, recv_s, deadline)
        if walker is not None and self.active is not None and self.active.mode == "walk":
            self.backend.stop_walk()             # com mode starts: the walker takes the legs
            self.walk_vel, self._steps = None, []
        if ref is not None and (walker is not None or self.drive.walker is not None):
            self.drive.take(ref, walker)
            self.out.ramp = None
        else:
            self.drive.end()
        self.active = cmd
        if ref is None and cmd.joint_pos_rad is not None:
            self.out.aim(cmd.joint_pos_rad, recv_s, self.intake.period_s)   # previous → new
        if cmd.walk_vel is not None and self.caps.walk_engine:
            self.backend.walk(*cmd.walk_vel)
            self.walk_vel = tuple(cmd.walk_vel)
        give = ref is None and (cmd.footsteps or (cmd.mode == "com" and self.caps.own_motion))
        com = cmd.com_ref
        if com is not None and cmd.mode == "com" and self.caps.own_motion \
                and sm.state is Safety.IDLE:
            self.backend.anchor_com(com.pos_m)        # a com walk starts on it
        if give or com is not None:   # com mode: the footsteps replace the plan
            self.backend.motion(cmd.footsteps if give else None,
                                None if com is None else com.pos_m,
                                None if com is None else com.vel_m_s)
        if give:
            self._given(cmd.footsteps, recv_s, now_s)
        if sm.state is Safety.IDLE:                   # armed and commanded: the cycle settles
            sm.to(Safety.STANDING, f"command {cmd.seq} ({cmd.mode})")   # whether it walks
