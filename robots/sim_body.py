"""One simulated NAO: first-order tracking of its CoM command, swing feet, whole-body IK.

The robot tracks its commands in its own odometry frame; ``offset_m`` maps odometry to the
world and accumulates what the robot does not know about (slips, landing errors). The CoM state
(position, velocity, acceleration per axis) follows the commanded one through a first-order lag
x⁺ = x + α (x_cmd − x), α = 1 − exp(−dt/τ); being linear and time-invariant the lag commutes
with differentiation, so the three filtered components stay consistent derivatives as long as
the commanded ones are. A robot side passes a NAO's CoM interface, position and velocity only:
a command without an acceleration gets the commanded velocity's change since the previous
command over the time between them (the mean acceleration of the MPC's tick), so the true ZMP
x − (z/g) ẍ (eq. 2) is the ZMP of the motion the robot makes, not its CoM.
A foot swings from where it stands to its footstep target (+ offset) between the footstep's
lift and land times: horizontal smoothstep, height h (1 − cos 2πs)/2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from operator import attrgetter

import numpy as np

from controller.footsteps import Footstep, convex_hull, sole_corners, swing_fraction
from controller.frozen import frozen_from
from robots.backends.base import all_finite
from robots.com_reference import WalkerParams
from robots.ik import FREE_JOINTS, IKResult, NaoIK
from robots.nao_joints import JOINT_INDEX
from robots.nao_model import default_model
from robots.nao_pair import NAO_WALK_COM_HEIGHT_M
from robots.sim_sensors import sole_centres
from robots.swing import sole_pose, swing_sole_pose

SIDES = ("left", "right")
_LIFT_S = attrgetter("lift_s")
_ACCEPT = WalkerParams()            # the tolerances of an inexact solution the robot uses


@dataclass(frozen=True)
class BodyCommand:
    """What a robot is told (world/odometry axes, SI units); ``None`` keeps the last value.

    com_*: (2,) x/y CoM references (the MPC's ``AxisPlan.next_state``); footsteps: this
    robot's planned steps (replaces the pending ones); hand_offset_m: (3,) shift of the hands'
    reference w.r.t. the CoM (moves the springs' rest point); joint_targets_rad: the joints
    the IK leaves free (HeadYaw, HeadPitch, LHand, RHand)."""

    com_pos_m: np.ndarray | Sequence[float] | None = None   # validate_command makes arrays
    com_vel_m_s: np.ndarray | Sequence[float] | None = None
    com_acc_m_s2: np.ndarray | Sequence[float] | None = None
    footsteps: tuple[Footstep, ...] | None = None
    hand_offset_m: np.ndarray | None = None
    joint_targets_rad: Mapping[str, float] | None = None


def _vec(name: str, value: object, n: int) -> np.ndarray | None:
    """A copy of the command's ``name`` as a finite (n,) array, None for None."""
    if value is None:
        return None
    arr = np.array(value, dtype=float)                 # a copy
    if arr.shape != (n,):
        raise ValueError(f"BodyCommand.{name} must have shape ({n},), got {arr.shape}")
    if not all_finite(arr.tolist()):
        raise ValueError(f"BodyCommand.{name} contains NaN or inf: {arr.tolist()}")
    return arr


def _footsteps(steps: tuple[Footstep, ...], robot: int) -> tuple[Footstep, ...]:
    """``robot``'s footsteps of ``steps`` in the order of their lift-offs; ValueError for a
    non-finite one, one that lands before it lifts or an unknown side."""
    out = []
    finite = math.isfinite
    for fs in steps:
        if not (finite(fs.x_m) and finite(fs.y_m) and finite(fs.yaw_rad)
                and finite(fs.lift_s) and finite(fs.land_s)) or fs.land_s <= fs.lift_s \
                or fs.side not in SIDES:
            raise ValueError(f"bad footstep {fs}")
        if fs.robot == robot:
            out.append(fs)
    return tuple(sorted(out, key=_LIFT_S))


def _joint_targets(targets: Mapping[str, float]) -> tuple[dict[str, float], tuple[str, ...]]:
    """The free joints' ``targets`` clamped to their limits, and the names clamped;
    ValueError for unknown, IK-owned or non-finite ones."""
    model = default_model()
    joints, clamped = {}, []
    for name, value in targets.items():
        if name not in JOINT_INDEX:
            raise ValueError(f"unknown NAO joint name {name!r}")
        if name not in FREE_JOINTS:
            raise ValueError(f"joint {name!r} is set by the IK from the CoM/feet/hand "
                             f"targets; only {FREE_JOINTS} take joint targets")
        if not math.isfinite(float(value)):
            raise ValueError(f"joint target {name!r} is not finite: {value!r}")
        i = JOINT_INDEX[name]
        v = min(max(float(value), model.limits.lower[i]), model.limits.upper[i])
        if v != float(value):
            clamped.append(name)
        joints[name] = v
    return joints, tuple(clamped)


def validate_command(cmd: BodyCommand, robot: int) -> tuple[BodyCommand, tuple[str, ...]]:
    """A checked copy of ``cmd`` with free-joint targets clamped to the limits, and the names
    clamped. ValueError for non-finite values, bad shapes, unknown or IK-owned joints."""
    pos, vel = _vec("com_pos_m", cmd.com_pos_m, 2), _vec("com_vel_m_s", cmd.com_vel_m_s, 2)
    acc, hand = _vec("com_acc_m_s2", cmd.com_acc_m_s2, 2), _vec("hand_offset_m", cmd.hand_offset_m, 3)
    steps = None if cmd.footsteps is None else _footsteps(cmd.footsteps, robot)
    joints, clamped = (None, ()) if cmd.joint_targets_rad is None else \
        _joint_targets(cmd.joint_targets_rad)
    return frozen_from(BodyCommand, {
        "com_pos_m": pos, "com_vel_m_s": vel, "com_acc_m_s2": acc, "footsteps": steps,
        "hand_offset_m": hand, "joint_targets_rad": joints}), clamped


@dataclass
class _Swing:
    step: Footstep
    start: np.ndarray   # (3,) x, y, yaw in the world


@dataclass
class RobotBody:
    """Kinematic state of one robot. ``yaw_rad``: heading (robot 2 faces robot 1: π)."""

    robot: int
    yaw_rad: float
    com_xy_m: np.ndarray                 # initial CoM (2,) in the world
    feet_xy_m: dict[str, np.ndarray]     # initial ankle (x, y) per side
    lag_s: float = 0.03
    com_height_m: float = NAO_WALK_COM_HEIGHT_M
    step_height_m: float = 0.02
    ik: NaoIK = field(default_factory=NaoIK)

    def __post_init__(self) -> None:
        self.com = np.zeros((3, 2))                       # odometry frame
        self.com[0] = self.com_xy_m
        self.cmd = self.com.copy()
        self.offset_m = np.zeros(2)
        self.feet = {s: np.array([*self.feet_xy_m[s], self.yaw_rad], dtype=float) for s in SIDES}
        self.swing: dict[str, _Swing | None] = {s: None for s in SIDES}
        self.pending: list[Footstep] = []
        self.hand_offset_m = np.zeros(3)
        self.free_joints: dict[str, float] = {}
        self.ik_result: IKResult | None = None
        self.q = np.zeros(len(JOINT_INDEX))
        self.ik_failures = 0
        self.ik_inexact = 0                       # used, within the walker's tolerances
        self.ik_last_error: str | None = None
        self._ik_heading = self.yaw_rad           # the heading of the last IK solve
        self._t = 0.0
        self._vel_cmd_s: float | None = None       # when the last commanded velocity came
        self._contact: tuple[list[np.ndarray | None], np.ndarray] | None = None
        self._centres_of: list | None = None       # the soles contact_soles was made of
        self._centres: tuple[np.ndarray, np.ndarray] | None = None
        self._stance_of: tuple | None = None        # the contact geometry _stance was made with
        self._stance: dict[str, np.ndarray] = {}    # standing soles' poses (feet_in_world)
        self._stance_both: np.ndarray | None = None  # both of them (2, 4, 4), if both stand
        self._swing_poses: dict[str, tuple] = {}     # per side: (swing, t, offset, its pose)
        self._soles_of: tuple | None = None          # what _soles' array was made of

    # --- commands and disturbances ------------------------------------------------------
    def apply(self, cmd: BodyCommand) -> None:
        """Take a validated command (see :func:`validate_command`)."""
        acc = cmd.com_acc_m_s2
        if acc is None and cmd.com_vel_m_s is not None and self._vel_cmd_s is not None \
                and self._t > self._vel_cmd_s:
            acc = (cmd.com_vel_m_s - self.cmd[1]) / (self._t - self._vel_cmd_s)
        if cmd.com_vel_m_s is not None and (acc is not None or self._vel_cmd_s is None
                                            or self._t > self._vel_cmd_s):
            self._vel_cmd_s = self._t
        for row, v in enumerate((cmd.com_pos_m, cmd.com_vel_m_s, acc)):
            if v is not None:
                self.cmd[row] = v
        if cmd.footsteps is not None:    # steps already lifted are not re-triggered; one due
            # now (a late robot side) lifts, a re-sent copy of a swing in the air is dropped;
            # validated, they are in the order of their lift-offs
            self.pending = [f for f in cmd.footsteps if f.lift_s >= self._t]
        if cmd.hand_offset_m is not None:
            self.hand_offset_m = cmd.hand_offset_m.copy()
        if cmd.joint_targets_rad is not None:
            self.free_joints.update(cmd.joint_targets_rad)

    def anchor(self, com_xy_m: np.ndarray) -> None:
        """Re-anchor the odometry with the CoM at ``com_xy_m`` (odometry x, y, m) where it is in
        the world: the robot does not move, its frame does (a com walk starts, as
        :func:`robots.com_reference.anchor_feet` anchors a walker on its first command)."""
        d = self.com[0] - np.asarray(com_xy_m, dtype=float)
        self.offset_m = self.offset_m + d
        self.com[0] = self.com[0] - d
        self.cmd[0] = self.cmd[0] - d

    def shift(self, d_xy_m: np.ndarray, feet: bool = True) -> None:
        """Move the robot in the world by ``d_xy_m`` without it knowing (a slip)."""
        self.offset_m = self.offset_m + d_xy_m
        self._contact = None
        if feet:
            for s in SIDES:
                self.feet[s][:2] += d_xy_m
                if self.swing[s] is not None:
                    self.swing[s].start[:2] += d_xy_m

    # --- one tick -----------------------------------------------------------------------
    def advance(self, t_s: float, dt_s: float, landing_error_m) -> list[tuple[str, float]]:
        """Track the CoM command and move the feet over (t_s, t_s + dt_s]; returns the
        landings (side, error in m). ``landing_error_m()`` draws a step-length error."""
        alpha = 1.0 if self.lag_s <= 0.0 else 1.0 - math.exp(-dt_s / self.lag_s)
        self.com += alpha * (self.cmd - self.com)
        t_new = t_s + dt_s
        landed = []
        while self.pending and self.pending[0].lift_s <= t_new:
            step = self.pending.pop(0)
            if self.swing[step.side] is not None:
                continue     # a foot in the air cannot lift (a re-sent copy of its swing)
            self.swing[step.side] = _Swing(step, self.feet[step.side].copy())
            self._contact = None
        for s in SIDES:
            sw = self.swing[s]
            if sw is not None and sw.step.land_s <= t_new:
                end = np.array([sw.step.x_m, sw.step.y_m]) + self.offset_m
                move = end - sw.start[:2]
                norm = float(np.hypot(*move))
                err = float(landing_error_m()) if norm > 1e-6 else 0.0
                d = err * move / norm if norm > 1e-6 else np.zeros(2)   # along the step
                self.feet[s] = np.array([*(end + d), sw.step.yaw_rad])
                self.offset_m = self.offset_m + d
                self.swing[s] = None
                self._contact = None
                landed.append((s, err))
        self._t = t_new
        self.yaw_rad = self.heading_rad()
        return landed

    def heading_rad(self) -> float:
        """The torso's heading (rad): the circular mean of both soles' yaws now (a swinging
        sole's yaw turning with its swing, along ``swing_fraction`` as the sole itself), so the
        torso turns as the feet do."""
        yaws = []
        for side in SIDES:
            sw = self.swing[side]
            if sw is None:
                yaws.append(float(self.feet[side][2]))
                continue
            h = float(swing_fraction((self._t - sw.step.lift_s) / (sw.step.land_s - sw.step.lift_s)))
            yaws.append(float(sw.start[2]) + h * math.remainder(sw.step.yaw_rad - sw.start[2],
                                                                2.0 * math.pi))
        (a, b) = yaws                   # the sums as sum() adds them: from 0, left to right
        return math.atan2(0.0 + math.sin(a) + math.sin(b), 0.0 + math.cos(a) + math.cos(b))

    def foot_pose(self, side: str) -> np.ndarray:
        """(4, 4) sole pose in the world now (swinging feet in the air); a swinging one's kept
        while its swing, the time and the offset (replaced, never changed in place) are."""
        return self._foot_pose(side).copy()

    def _foot_pose(self, side: str) -> np.ndarray:
        """:meth:`foot_pose`'s kept array itself (read-only: callers that copy it anyway)."""
        sw = self.swing[side]
        if sw is None:
            return self._standing_poses()[side]
        kept = self._swing_poses.get(side)
        if kept is None or kept[0] is not sw or kept[1] != self._t or kept[2] is not self.offset_m:
            s = (self._t - sw.step.lift_s) / (sw.step.land_s - sw.step.lift_s)
            end = (sw.step.x_m + self.offset_m[0], sw.step.y_m + self.offset_m[1],
                   sw.step.yaw_rad)
            kept = (sw, self._t, self.offset_m,
                    swing_sole_pose(sw.start, end, s, self.step_height_m))
            self._swing_poses[side] = kept
        return kept[3]

    def _standing_poses(self) -> dict[str, np.ndarray]:
        """The standing soles' poses, kept with :meth:`contact_geometry` until the feet move."""
        soles = self.contact_geometry()
        if self._stance_of is not soles:
            self._stance_of = soles
            self._stance = {s: sole_pose(self.feet[s][0], self.feet[s][1], 0.0, self.feet[s][2])
                            for s in SIDES if self.swing[s] is None}
            self._stance_both = np.array([self._stance[s] for s in SIDES]) \
                if len(self._stance) == 2 else None
        return self._stance

    def feet_in_world(self) -> np.ndarray:
        """(2, 4, 4) both soles' :meth:`foot_pose` (left, right)."""
        return self._soles().copy()

    def _soles(self) -> np.ndarray:
        """:meth:`feet_in_world`'s kept array itself (read-only), kept while the contacts
        (:meth:`contact_geometry`'s, made again when a foot lifts, lands or slips), the time
        and the offset (replaced, never changed in place) are."""
        kept = self._soles_of
        if kept is None or kept[0] is not self._contact or kept[1] != self._t \
                or kept[2] is not self.offset_m:
            stance = self._standing_poses()
            soles = self._stance_both if self._stance_both is not None else np.array(
                [stance[s] if s in stance else self._foot_pose(s) for s in SIDES])
            kept = self._soles_of = (self._contact, self._t, self.offset_m, soles)
        return kept[3]

    def in_contact(self, side: str) -> bool:
        return self.swing[side] is None

    def contact_geometry(self) -> tuple[list[np.ndarray | None], np.ndarray]:
        """Soles in contact (left, right; None in the air) and their CCW support polygon,
        cached until the feet move."""
        if self._contact is None:
            soles = [sole_corners(*self.feet[s], s) if self.in_contact(s) else None
                     for s in SIDES]
            pts = [c for c in soles if c is not None]
            hull = convex_hull(np.vstack(pts)) if pts else np.empty((0, 2))
            self._contact = (soles, hull)
        return self._contact

    def support_polygon(self) -> np.ndarray:
        return self.contact_geometry()[1]

    def contact_soles(self) -> tuple[np.ndarray, np.ndarray]:
        """Both soles' corners (2, 4, 2; zeros in the air) and centres (2, 2;
        ``sim_sensors.sole_centres``, nan in the air), cached with :meth:`contact_geometry`."""
        soles = self.contact_geometry()[0]
        if self._centres_of is not soles:
            self._centres_of = soles
            self._centres = (np.array([np.zeros((4, 2)) if c is None else c for c in soles]),
                             sole_centres(soles))
        return self._centres

    @property
    def com_world(self) -> np.ndarray:
        """(3, 2): CoM position (world), velocity and acceleration per axis."""
        out = self.com.copy()
        out[0] += self.offset_m
        return out

    def solve_ik(self, hands_world_m: np.ndarray) -> IKResult:
        """Joint angles realising the CoM, feet and the hands at ``hands_world_m`` (2, 3:
        left, right), the torso turned about the heading to where both legs' HipYawPitch agree
        (``IKTarget.balance_hip_yaw``). Failures keep the last finite joints and are counted; a
        solution off its targets by no more than a robot side's walker accepts
        (:meth:`WalkerParams.accepts`) is used and counted as inexact."""
        yaw = self.yaw_rad
        if self.ik_result is not None:           # last solve's torso yaw less the heading
            T = self.ik_result.torso_in_world
            yaw += math.remainder(math.atan2(T[1, 0], T[0, 0]) - self._ik_heading, 2.0 * math.pi)
        self._ik_heading = self.yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array((c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)).reshape(3, 3)
        x, y = (self.com[0] + self.offset_m).tolist()       # com_world's position
        com = np.array([x, y, self.com_height_m])
        res = self.ik_result
        try:
            res = self.ik.solve_com(self._soles(), np.asarray(hands_world_m), True, com, rot,
                                    self.free_joints, warm_start=res)
        except ValueError as exc:
            self.ik_failures += 1
            self.ik_last_error = str(exc)
            return self.ik_result
        if not all_finite(res.q.tolist()):
            self.ik_failures += 1
            self.ik_last_error = "non-finite IK solution discarded"
            return self.ik_result
        if not res.reachable:
            if not _ACCEPT.accepts(res):
                self.ik_failures += 1
            else:                  # within what a robot side's walker uses (ComWalker)
                self.ik_inexact += 1
            self.ik_last_error = (f"unreachable: foot {max(res.foot_pos_err_m):.4f} m, hand "
                                  f"{max(res.hand_pos_err_m):.4f} m, CoM {res.com_err_m:.4f} m"
                                  f", clamped {res.clamped}")
        self.ik_result = res
        self.q = res.q
        return res
