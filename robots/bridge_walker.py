"""The bridge's com-mode walker driving: one :class:`~robots.com_walker.ComWalker` per walk.

A walker is anchored on the measured posture when com mode starts and turns the latest
reference into joints at every cycle (the backend must not do its own motion, see
:class:`~robots.backends.base.BackendCapabilities`). The command's ``hand_offset_m`` shifts
its hand targets unless the backend has a ``compliant_grasp`` (its springs are the compliant
arms: the offset would count twice). A 'hold' ends the walk (:meth:`WalkerDrive.end`).

A late command stream braces it (:meth:`WalkerDrive.brace`: no lifts, CoM held, a foot in the
air coming down at the stop's speed); fresh commands before the deadline release it
(:meth:`WalkerDrive.take`); a safe stop makes it permanent (:meth:`WalkerDrive.stop`). Every
method the stop path calls cannot raise: a failing walker is dropped, the last targets held.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from robots.backends.base import SensorFrame
from robots.com_reference import ComReference, WalkerParams
from robots.com_walker import ComWalker
from robots.nao_joints import JOINT_INDEX, N_JOINTS
from robots.wire import schemas

log = logging.getLogger("tandem.bridge")


class WalkerDrive:
    """Robot ``robot``'s walker at ``heading_rad``; feet come down over ``lower_s``."""

    def __init__(self, robot: int, heading_rad: float, params: WalkerParams,
                 lower_s: float) -> None:
        self.robot, self.heading_rad, self.params, self.lower_s = \
            robot, heading_rad, params, lower_s
        self.walker: ComWalker | None = None
        self.braces = 0                  # braces begun (a late stream)
        self.brace_times_s: list[float] = []   # when each began (the bridge's clock)
        self.releases = 0                # braces undone by fresh commands
        self._failures_done = 0
        self.failing_since_s: float | None = None   # the first of the failing solves in a row

    @property
    def ik_failures(self) -> int:
        """Com-mode IK solves whose joints were not used (the last finite ones were sent)."""
        return self._failures_done + (0 if self.walker is None else self.walker.failures)

    def reference(self, cmd: schemas.RobotCommand, recv_s: float, frame: SensorFrame | None,
                  compliant_grasp: bool) -> tuple[ComReference, ComWalker | None]:
        """A com command's checked reference and, if com mode starts with it, a new walker
        anchored on ``frame``'s posture. MessageRejected before anything changed."""
        try:
            ref = ComReference.from_command(cmd, recv_s, hand_offset=not compliant_grasp)
        except ValueError as exc:
            raise schemas.MessageRejected("invalid", str(exc)) from None
        if self.walker is not None or frame is None:
            return ref, None
        try:
            heading = self.heading_rad if ref.heading_rad is None else ref.heading_rad
            return ref, ComWalker(frame.joint_pos_rad, ref, heading, self.params)
        except ValueError as exc:
            raise schemas.MessageRejected("not_standing", str(exc)) from None

    def take(self, ref: ComReference, walker: ComWalker | None) -> None:
        """Start ``walker``, or give the running one ``ref`` (releasing a brace)."""
        if walker is not None:
            self.end()
            self.walker = walker
        elif self.walker is not None:
            if self.walker.braced:
                self.walker.release(ref.t_s, self.lower_s, ref)
                self.releases += 1
                log.info("robot %d: fresh commands, the brace is released", self.robot)
            else:
                self.walker.update(ref)

    def end(self) -> None:
        walker, self.walker = self.walker, None
        self.failing_since_s = None
        if walker is not None:
            self._failures_done += walker.failures

    def brace(self, t_s: float) -> None:
        """The stream is late: brace the walker (a no-op if braced or stopped). Cannot raise."""
        walker = self.walker
        if walker is None or walker.braced or walker.stopped:
            return
        try:
            side = walker.brace(t_s, self.lower_s)
        except Exception:                # noqa: BLE001 - the stop path goes on regardless
            log.exception("robot %d: bracing the walker failed", self.robot)
            return
        self.braces += 1
        self.brace_times_s.append(t_s)
        log.info("robot %d: commands late, bracing%s", self.robot,
                 "" if side is None else f" (the {side} foot comes down)")

    def stop(self, t_s: float) -> None:
        """A safe stop: keep the walker only to lower a foot in the air. Cannot raise."""
        walker = self.walker
        if walker is None:
            return
        try:
            side = walker.stop_in_place(t_s, self.lower_s)
        except Exception:                # noqa: BLE001 - the stop path goes on regardless
            log.exception("robot %d: stopping the walker in place failed", self.robot)
            side = None
        if side is None:
            self.end()
        else:
            log.info("robot %d: safe stop lowers the %s foot", self.robot, side)

    def down_at_s(self) -> float:
        """When the foot being lowered is down (-inf if none is)."""
        low = None if self.walker is None else self.walker.lowering
        return -math.inf if low is None else low[2] + low[3]

    def lowering_joints(self, t_s: float, held: np.ndarray) -> np.ndarray:
        """The stopped walker's joints, or ``held`` — and the walker dropped — if it fails
        (raises, an IK failure, non-finite). Cannot raise."""
        walker = self.walker
        try:
            if walker is None or not walker.stopped:
                raise ValueError("no stopped walker")
            before = walker.failures
            q = walker.joints(t_s)
            if walker.failures > before:
                raise ValueError(walker.last_error)
            if q.shape != held.shape or not np.isfinite(q).all():
                raise ValueError("non-finite joints")
            return q
        except Exception as exc:         # noqa: BLE001 - the stop path goes on regardless
            log.warning("robot %d: lowering the foot failed, holding the last targets: %s",
                        self.robot, exc)
            self.end()
            return held

    def joints(self, t_s: float) -> np.ndarray:
        """The walking walker's joints (the last finite ones on an IK failure)."""
        walker = self.walker
        assert walker is not None
        before = walker.failures
        q = walker.joints(t_s)
        if walker.failures > before:
            if self.failing_since_s is None:
                self.failing_since_s = t_s
            if walker.failures % 100 == 1:
                log.warning("robot %d: com-mode IK failed %d times, holding the last joints: %s",
                            self.robot, walker.failures, walker.last_error)
        elif self.failing_since_s is not None:
            if t_s - self.failing_since_s >= 0.1:
                log.info("robot %d: com-mode IK solves again after %.2f s of failures",
                         self.robot, t_s - self.failing_since_s)
            self.failing_since_s = None
        return q

    def stuck_s(self, t_s: float) -> float:
        """How long (s) every IK solve has failed, the joints held (0 while they succeed)."""
        if self.walker is None or self.failing_since_s is None:
            return 0.0
        return max(0.0, t_s - self.failing_since_s)

    @property
    def last_error(self) -> str:
        """Why the last IK solve failed ('' without a walker)."""
        return "" if self.walker is None else self.walker.last_error


def warm_up() -> None:
    """Run the walker's code once (a compiling IK costs its first call far more than a robot
    cycle): call it before a robot loop starts."""
    q = np.zeros(N_JOINTS)
    q[[JOINT_INDEX[n] for n in ("LKneePitch", "RKneePitch")]] = 0.9
    q[[JOINT_INDEX[n] for n in ("LHipPitch", "RHipPitch", "LAnklePitch", "RAnklePitch")]] = -0.45
    cmd = schemas.RobotCommand(robot=1, seq=0, stamp_s=1.0, valid_until_s=2.0, mode="com",
                               com_ref=schemas.ComRef(pos_m=(0.0, 0.0)))
    ComWalker(q, ComReference.from_command(cmd, 0.0), 0.0).joints(0.0)
