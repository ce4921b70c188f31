"""Com-mode walking on a real NAO: the server's CoM reference and footsteps → 25 joint targets.

Pure (no clock, no I/O): the bridge passes the time. One :class:`ComWalker` keeps one robot's
footstep plan and feet and, at any time t, solves the whole-body IK (:class:`robots.ik.NaoIK`)
for the CoM extrapolated from the latest reference, c(t) = c + ċ τ + c̈ τ²/2 with
τ = t − t_recv (at most ``max_extrapolation_s``: a command late by a tick or two on a loaded
link continues the MPC's motion instead of freezing its acceleration), the stance soles flat
on the floor, the swinging sole on the shared step-height profile
(:func:`robots.swing.swing_sole_pose`), an upright torso turned about the mean yaw of the two
soles to where both legs' HipYawPitch agree (one motor drives both: the soles' relative yaw is
split between the legs, ``IKTarget.balance_hip_yaw``), and the hands where they were. The IK
places the torso so that the whole-body CoM — not the torso — is at c(t).

Frames. Everything is in the robot's odometry frame: the frame the server gives ``com_ref`` and
``footsteps`` in (the pair's world as this robot believes it, like the simulator's
``RobotBody`` without the slips it does not know about). A walker is anchored when com mode
starts: the measured posture (FK, soles on the floor z = 0) is placed with its CoM on the first
reference's CoM and its feet's heading at ``heading_rad`` — 0 for robot 1, π for robot 2, which
faces robot 1 (the simulator's convention). From then on it is open loop, as a walking engine's
odometry is. The CoM height ramps from the measured one to ``com_height_m`` (the MPC's z_c).

Feet. A command's footsteps replace the plan of steps not yet lifted; a swing once begun is
the robot's own (its re-sent copy is dropped). A foot lifts only from double support.

Stopping in place (:meth:`ComWalker.stop_in_place`, the bridge's safe stop): no further steps,
the CoM target frozen, a foot in the air lowered straight down (x, y, yaw kept, its height to 0
on a smoothstep), then both soles flat and held; later references are ignored. Bracing
(:meth:`ComWalker.brace`, a late command stream) is the same stop made reversible:
:meth:`ComWalker.release` resumes the swing from the phase where it paused and fades the braced
dips out over ``blend_s``; a stop while braced keeps the descent under way (docs/safety.md).

Hands: the hand points (torso frame) and ElbowYaw/WristYaw of the arm posture measured at the
anchor, or of the command's ``joint_pos_rad`` when it has one (which also sets head and hands),
both points shifted by the latest command's ``hand_offset_m`` — the server's compliant hand
displacement (Fig. 15) in the torso frame (upright here: x forward, y left, z up), held until
the next command replaces it (a command without one is no displacement). It ends with the
walker: a 'hold' or the end of a safe stop drops the walker, the next starts without an offset.

Its inputs (``WalkerParams``, ``ComReference``, ``anchor_feet``) are in :mod:`robots.com_reference`.

Failures — the IK raising, or a solution (finite: the IK's joints are clamped to their limits)
farther from its targets than :meth:`WalkerParams.accepts` takes (feet and CoM ``max_err_m`` /
``max_rot_err_rad``, hands ``max_hand_err_m``) — keep the last finite joints and are counted in
:attr:`ComWalker.failures` with :attr:`ComWalker.last_error`; the output is never non-finite.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controller.footsteps import Footstep
from robots.com_reference import ComReference, WalkerParams, anchor_feet
from robots.ik import FREE_JOINTS, IKParams, IKResult, NaoIK
from robots.kinematics import NaoKinematics, default_kinematics, rot_z
from robots.nao_joints import JOINT_INDEX, N_JOINTS
from robots.swing import sole_pose, swing_sole_pose

LEG_JOINTS = np.arange(JOINT_INDEX["LHipYawPitch"], JOINT_INDEX["RAnkleRoll"] + 1)
UPPER_JOINTS = np.setdiff1d(np.arange(N_JOINTS), LEG_JOINTS)   # head, arms, hands


@dataclass(frozen=True)
class _Swing:
    step: Footstep
    start: np.ndarray       # (3,) x, y, yaw where the foot stood
    lift_s: float           # actual lift-off (a lift waits for the other foot to land)


@dataclass(frozen=True)
class _Brace:
    t_s: float                                          # when it began
    com_m: np.ndarray                                   # (3,) the held CoM target
    lowering: tuple[str, float, float, float] | None    # side, z0 m, t0 s, duration s


@dataclass(frozen=True)
class _Blend:
    t_s: float                  # the release
    duration_s: float
    dip_m: float                # braced sole height minus the resumed swing's, at the release
    com_offset_m: np.ndarray    # (3,) held CoM target minus the reference's, at the release


def _fade(t_s: float, t0_s: float, duration_s: float) -> float:
    """1 → 0 along a smoothstep from ``t0_s`` over ``duration_s`` (0 from then on; a zero
    duration is a step): a lowered foot's height fraction, a released brace's fading dip."""
    s = 1.0 if duration_s <= 0.0 else min(1.0, max(0.0, (t_s - t0_s) / duration_s))
    return 1.0 - s * s * (3.0 - 2.0 * s)


class ComWalker:
    """One robot's walk in com mode, anchored at ``ref`` on the measured joints ``q_rad``."""

    def __init__(self, q_rad: np.ndarray, ref: ComReference, heading_rad: float,
                 params: WalkerParams = WalkerParams(),
                 kinematics: NaoKinematics | None = None) -> None:
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
            raise ValueError("the measured joints must be 25 finite angles")
        self.params = params
        self._kin = kinematics or default_kinematics()
        self.feet, self._z0 = anchor_feet(self._kin.forward(q), ref.com_pos_m, heading_rad)
        self.q = q.copy()                        # the last finite joints
        self.failures = 0                        # solves whose joints were not used
        self.inexact = 0                         # used, but not reachable to the IK's tolerance
        self.last_error: str | None = None
        self._t0 = self._t = ref.t_s
        self._landed_s = -math.inf
        self._swing: _Swing | None = None
        self._pending: list[Footstep] = []
        self._result: IKResult | None = None
        self._yaw_offset = 0.0                   # torso yaw less the soles' mean, last solve
        self._upper: np.ndarray | None = None
        self._set_upper(q)
        self._ref = ref
        self._com_hold: np.ndarray | None = None     # stopped: the frozen CoM target
        self._lowering: tuple[str, float, float, float] | None = None   # side, z0, t0, duration
        self._brace: _Brace | None = None
        self._blend: _Blend | None = None
        self._standing: dict[str, tuple[bytes, np.ndarray]] = {}   # side: foot bytes, sole pose
        self._soles = np.empty((2, 4, 4))        # joints' IK soles (left, right; not kept by the IK)
        self._soles_of: tuple = (None, None, 0.0)   # the sole poses copied in, and their mean yaw
        self.update(ref)

    # --- inputs ---------------------------------------------------------------------------
    def update(self, ref: ComReference) -> None:
        """Take a new reference: the CoM to extrapolate from, the steps not yet lifted.
        Ignored once stopped (:meth:`stop_in_place`)."""
        if self.stopped:
            return
        self._advance(ref.t_s)
        if ref.upper_joints_rad is not None:
            self._set_upper(ref.upper_joints_rad)
        sw = self._swing
        self._pending = [f for f in ref.footsteps if f.lift_s >= self._t and not (
            sw is not None and f.side == sw.step.side and f.lift_s < sw.step.land_s)]
        self._ref = ref
        self._ref_floats = (ref.t_s, *ref.com_pos_m.tolist(), *ref.com_vel_m_s.tolist(),
                            *ref.com_acc_m_s2.tolist())    # com_target's, until the next
        offset = ref.hand_offset_m.tobytes()     # the IK's (2, 3) hand points, kept while the
        if offset != self._hand_offset:          # hands' and the offset's bytes are
            self._hand_points = self._hands + ref.hand_offset_m
            self._hand_offset = offset

    def _set_upper(self, q: np.ndarray) -> None:
        if self._upper is not None and np.array_equal(q[UPPER_JOINTS], self._upper[UPPER_JOINTS]):
            return
        self._upper = q.copy()
        fk = self._kin.forward(q)
        self._hands = np.array((fk.pose("l_hand")[:3, 3], fk.pose("r_hand")[:3, 3]))   # (2, 3)
        self._hand_offset: bytes | None = None  # the offset in _hand_points (None: to be made)
        self._free = {name: float(q[JOINT_INDEX[name]]) for name in FREE_JOINTS}
        ey = 0.5 * (q[JOINT_INDEX["LElbowYaw"]] - q[JOINT_INDEX["RElbowYaw"]])   # right mirrors
        wy = 0.5 * (q[JOINT_INDEX["LWristYaw"]] - q[JOINT_INDEX["RWristYaw"]])
        self._ik = NaoIK(self._kin, IKParams(elbow_yaw_left_rad=float(ey),
                                             wrist_yaw_left_rad=float(wy)))

    def stop_in_place(self, t_s: float, duration_s: float) -> str | None:
        """Stop walking in place at ``t_s``: no further steps, the CoM target frozen at its
        value now, a foot still in the air then (a swing due to land by ``t_s`` lands first)
        lowered straight down to the floor over ``duration_s`` (smoothstep in height, x, y and
        yaw kept), then both soles flat. The side being lowered, or None (both feet down).
        ValueError (nothing changed) for a non-finite time or a negative duration."""
        t_s, duration_s = float(t_s), float(duration_s)
        if not (math.isfinite(t_s) and math.isfinite(duration_s)) or duration_s < 0.0:
            raise ValueError(f"bad stop: t {t_s} s, duration {duration_s} s")
        if self.stopped:
            return None if self._lowering is None else self._lowering[0]
        self._pending = []
        b = self._brace
        if b is not None:                       # braced: the descent under way goes on
            self._t = max(self._t, t_s)
            self._com_hold = b.com_m.copy()
            self._brace = None
            if b.lowering is None:
                return None
            side = b.lowering[0]
            self._brace = b
            T = self.sole_pose(side)
            self._brace = None
            self.feet[side] = np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
            self._lowering, self._swing = b.lowering, None
            return side
        self._advance(t_s)
        self._com_hold = self.com_target(self._t)
        sw = self._swing
        if sw is None:
            self._blend = None
            return None
        T = self.sole_pose(sw.step.side)
        self._blend = None
        self.feet[sw.step.side] = np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
        self._lowering = (sw.step.side, float(T[2, 3]), self._t, duration_s)
        self._swing = None
        return sw.step.side

    @property
    def stopped(self) -> bool:
        """True once :meth:`stop_in_place` was called."""
        return self._com_hold is not None

    @property
    def lowering(self) -> tuple[str, float, float, float] | None:
        """The foot coming down, braced or stopped: (side, height m, start s, duration s)."""
        if self._brace is not None:
            return self._brace.lowering
        return self._lowering

    @property
    def braced(self) -> bool:
        """True between :meth:`brace` and :meth:`release` (or a stop)."""
        return self._brace is not None

    def brace(self, t_s: float, duration_s: float) -> str | None:
        """Brace at ``t_s``, reversibly: no lift-offs, the CoM target held at its value now, a
        foot in the air lowered straight down over ``duration_s`` (the profile of
        :meth:`stop_in_place`). The side being lowered, or None. ValueError (nothing changed)
        for a non-finite time or a negative duration; a no-op when braced or stopped."""
        t_s, duration_s = float(t_s), float(duration_s)
        if not (math.isfinite(t_s) and math.isfinite(duration_s)) or duration_s < 0.0:
            raise ValueError(f"bad brace: t {t_s} s, duration {duration_s} s")
        if self.stopped or self.braced:
            return None if self._brace is None or self._brace.lowering is None \
                else self._brace.lowering[0]
        self._advance(t_s)
        com = self.com_target(self._t)
        sw, lowering = self._swing, None
        if sw is not None:
            lowering = (sw.step.side, float(self.sole_pose(sw.step.side)[2, 3]), self._t,
                        duration_s)
        self._blend = None
        self._brace = _Brace(self._t, com, lowering)
        return None if lowering is None else lowering[0]

    def release(self, t_s: float, blend_s: float, ref: ComReference | None = None) -> None:
        """End a brace at ``t_s`` (fresh commands, ``ref`` the first of them): the swing and the
        pending steps shift by the braced time, then ``ref`` is taken (:meth:`update`), and the
        dips of the foot and of the CoM target fade over ``blend_s``."""
        b = self._brace
        if b is None or self.stopped:
            return
        self._t = max(self._t, float(t_s))
        dip = 0.0
        if b.lowering is not None:
            side = b.lowering[0]
            dip = float(self.sole_pose(side)[2, 3])        # braced height, still lowering
        self._brace = None
        shift = self._t - b.t_s
        sw = self._swing
        if sw is not None:
            step = dataclasses.replace(sw.step, lift_s=sw.step.lift_s + shift,
                                       land_s=sw.step.land_s + shift)
            self._swing = _Swing(step, sw.start, sw.lift_s + shift)
            dip -= float(self.sole_pose(sw.step.side)[2, 3])   # minus the swing's height there
        self._pending = [dataclasses.replace(f, lift_s=f.lift_s + shift, land_s=f.land_s + shift)
                         for f in self._pending]
        self._landed_s += shift
        if ref is not None:
            self.update(ref)
        self._blend = _Blend(self._t, max(float(blend_s), 0.0), dip,
                             b.com_m - self.com_target(self._t, blend=False))

    def _blend_weight(self) -> float:
        """1 → 0 along a smoothstep over the blend after a release (0 without one)."""
        bl = self._blend
        return 0.0 if bl is None else _fade(self._t, bl.t_s, bl.duration_s)

    # --- the plan ---------------------------------------------------------------------------
    def _advance(self, t_s: float) -> None:
        """Land and lift feet, in time order, up to ``t_s`` (the walker's time never goes back;
        braced, the feet stay as they are)."""
        self._t = t = max(self._t, float(t_s))
        if self._blend is not None and self._blend_weight() == 0.0:
            self._blend = None
        while self._brace is None:
            sw = self._swing
            if sw is not None:
                if sw.step.land_s > t:
                    return
                self.feet[sw.step.side] = np.array([sw.step.x_m, sw.step.y_m, sw.step.yaw_rad])
                self._landed_s, self._swing = sw.step.land_s, None
            elif self._pending and self._pending[0].lift_s <= t:
                step = self._pending.pop(0)
                self._swing = _Swing(step, self.feet[step.side].copy(),
                                     max(step.lift_s, self._landed_s))
            else:
                return

    @property
    def swinging(self) -> str | None:
        """The side in the air ('left' / 'right'), or None in double support."""
        return None if self._swing is None else self._swing.step.side

    @property
    def pending(self) -> tuple[Footstep, ...]:
        return tuple(self._pending)

    @property
    def hand_offset_m(self) -> np.ndarray:
        """(3,) the offset (torso frame, m) the hand targets carry now."""
        return self._ref.hand_offset_m.copy()

    def hand_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """The left and right hand points (torso frame, m) the IK is given now."""
        return self._hand_points[0].copy(), self._hand_points[1].copy()

    def sole_pose(self, side: str) -> np.ndarray:
        """(4, 4) target pose of a sole now (odometry frame; not to be changed in place)."""
        sw, low = self._swing, self._lowering
        if self._brace is not None and self._brace.lowering is not None:
            low = self._brace.lowering if self._brace.lowering[0] == side else None
            if low is not None:                             # braced: coming straight down
                T = swing_sole_pose(sw.start, (sw.step.x_m, sw.step.y_m, sw.step.yaw_rad),
                                    (low[2] - sw.lift_s) / (sw.step.land_s - sw.lift_s),
                                    self.params.step_height_m)
                _, z0, t0, duration = low
                T = T.copy()
                T[2, 3] = z0 * _fade(self._t, t0, duration)
                return T
        if sw is None or sw.step.side != side:
            if low is not None and low[0] == side:          # stopped: coming straight down
                x, y, yaw = self.feet[side].tolist()
                _, z0, t0, duration = low
                return sole_pose(x, y, z0 * _fade(self._t, t0, duration), yaw)
            return self._standing_sole(side)
        end = (sw.step.x_m, sw.step.y_m, sw.step.yaw_rad)
        s = (self._t - sw.lift_s) / (sw.step.land_s - sw.lift_s)
        T = swing_sole_pose(sw.start, end, s, self.params.step_height_m)
        if self._blend is not None and self._blend.dip_m != 0.0:   # released: the dip fades
            T = T.copy()
            T[2, 3] = max(0.0, T[2, 3] + self._blend.dip_m * self._blend_weight())
        return T

    def _standing_sole(self, side: str) -> np.ndarray:
        """(4, 4) a sole's pose on the floor at its foot (read only), kept while its bytes are."""
        foot = self.feet[side]
        key, kept = foot.tobytes(), self._standing.get(side)
        if kept is None or kept[0] != key:
            x, y, yaw = foot.tolist()
            kept = self._standing[side] = (key, sole_pose(x, y, 0.0, yaw))
            kept[1].flags.writeable = False
        return kept[1]

    def com_target(self, t_s: float, blend: bool = True) -> np.ndarray:
        """(3,) the CoM target at ``t_s``: the reference extrapolated, at the ramped height
        (stopped or braced: the target held; just released: the held offset fading)."""
        if self._com_hold is not None:
            return self._com_hold.copy()
        if self._brace is not None:
            return self._brace.com_m.copy()
        p, (t_ref, x, y, vx, vy, ax, ay) = self.params, self._ref_floats
        dt = min(max(t_s - t_ref, 0.0), p.max_extrapolation_s)
        a = 1.0 if p.height_ramp_s <= 0.0 else min(1.0, max(0.0, t_s - self._t0) / p.height_ramp_s)
        h = 0.5 * dt * dt
        c = np.array((x + vx * dt + ax * h, y + vy * dt + ay * h,
                      self._z0 + a * (p.com_height_m - self._z0)))
        if blend and self._blend is not None:
            c = c + self._blend.com_offset_m * self._blend_weight()
        return c

    # --- output -----------------------------------------------------------------------------
    def joints(self, t_s: float) -> np.ndarray:
        """The 25 joint targets (rad, LoLA order) at ``t_s``; never non-finite."""
        self._advance(t_s)
        left, right = self.sole_pose("left"), self.sole_pose("right")
        kept_left, kept_right, yaw = self._soles_of      # a pose is never changed in place:
        if left is not kept_left or right is not kept_right:   # the same one, the same values
            yaw = math.atan2(left[1, 0] + right[1, 0], left[0, 0] + right[0, 0])
            if left is not kept_left:
                self._soles[0] = left
            if right is not kept_right:
                self._soles[1] = right
            self._soles_of = (left, right, yaw)
        try:
            res = self._ik.solve_com(self._soles, self._hand_points, False, self.com_target(self._t),
                                     rot_z(yaw + self._yaw_offset), self._free,
                                     warm_start=self._result)
        except ValueError as exc:
            return self._fail(str(exc))
        if not res.reachable:
            if not self.params.accepts(res):
                return self._fail(f"unreachable: foot {max(res.foot_pos_err_m):.4f} m "
                                  f"{max(res.foot_rot_err_rad):.3f} rad, hand "
                                  f"{max(res.hand_pos_err_m):.4f} m, CoM {res.com_err_m:.4f} m")
            self.inexact += 1
        self._result = res
        T = res.torso_in_world
        self._yaw_offset = math.remainder(math.atan2(T[1, 0], T[0, 0]) - yaw, 2.0 * math.pi)
        self.q = res.q                                   # nobody changes it: kept as is
        return self.q.copy()

    def _fail(self, reason: str) -> np.ndarray:
        self.failures += 1
        self.last_error = reason
        return self.q.copy()

