"""Whole-body inverse kinematics of the NAO: analytic legs and arms, CoM by iteration.

Legs follow the closed form of Graf et al. / Kofinas et al.: rotating the hip frame by
45 deg about x turns the hip yaw-pitch axis into a vertical one. Each leg's 6-DoF solution
gives its own hip yaw-pitch; the single motor takes their weighted mean (clamped), then each
leg is re-solved with that value: ankle position and sole normal exactly, foot yaw as close
as the coupling allows. Arms reach a hand position (torso frame) with ElbowYaw and WristYaw
fixed by parameters (default: elbow bending in the arm's vertical plane, hand level).
A CoM target is met by shifting the torso until FK's CoM equals it (quasi-Newton, first step a
first-order prediction from the previous solution). Hand targets may be given in the world:
the arms are then re-solved with the torso at every CoM iteration. The arithmetic runs in the
compiled kernels of ``robots.ik_kernels``; this module validates and packs.
Units: m, rad. Joint vectors are 25 angles in LoLA order.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from math import nan, pi

import numpy as np

from controller.frozen import frozen_from
from robots import ik_kernels as K
from robots import nao_urdf as geo
from robots.fk_kernels import all_finite, is_rotation
from robots.kinematics import Forward, NaoKinematics, default_kinematics
from robots.kinematics import rot_z as _rz
from robots.nao_joints import JOINT_INDEX, LOLA_JOINTS

_I3 = np.eye(3)
_ARM_JOINTS = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")
_LEG_JOINTS = ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
_SOLVED = {s + j for s in "LR" for j in _ARM_JOINTS + _LEG_JOINTS}
FREE_JOINTS = ("HeadYaw", "HeadPitch", "LHand", "RHand")


@dataclass(frozen=True)
class IKParams:
    """Redundancy choices and tolerances (rad, m)."""

    elbow_yaw_left_rad: float = -pi / 2  # right arm mirrors: +pi/2
    wrist_yaw_left_rad: float = pi / 2  # right arm mirrors: -pi/2
    hip_yaw_pitch_left_weight: float = 0.5  # 1.0: the left leg's wish wins
    com_tol_m: float = 1e-4
    com_max_iter: int = 12
    reach_tol_m: float = 1e-4
    reach_tol_rad: float = 1e-3
    hip_yaw_balance_iter: int = 4   # torso-yaw steps of a ``balance_hip_yaw`` target


@dataclass(frozen=True)
class IKTarget:
    """Targets: soles as 4x4 poses in the world, hand points (m) in the torso frame — or, with
    ``hands_in_world_m`` (2, 3: left, right) and the torso-frame points None, in the world, solved
    together with the CoM — and either the torso pose in the world or a CoM position in the world
    (with the torso orientation). With ``balance_hip_yaw`` (CoM targets only) the torso's yaw
    is free: ``torso_rot_in_world`` is the first guess, turned about z until both legs' own
    HipYawPitch agree, so the one motor reaches both feet's yaws (the relative yaw of the soles
    split between the legs as the coupling allows)."""

    l_sole_in_world: np.ndarray
    r_sole_in_world: np.ndarray
    l_hand_in_torso_m: np.ndarray | None
    r_hand_in_torso_m: np.ndarray | None
    torso_in_world: np.ndarray | None = None
    com_in_world_m: np.ndarray | None = None
    torso_rot_in_world: np.ndarray = field(default_factory=lambda: np.eye(3))
    other_joints_rad: Mapping[str, float] = field(default_factory=dict)  # HeadYaw, HeadPitch, LHand, RHand
    hands_in_world_m: np.ndarray | None = None
    balance_hip_yaw: bool = False   # the torso's yaw is where both legs' HipYawPitch agree


@dataclass(frozen=True)
class IKResult:
    """Joint angles within limits, the torso pose used, and how far FK lands from the targets."""

    q: np.ndarray
    torso_in_world: np.ndarray
    reachable: bool
    clamped: tuple[str, ...]
    foot_pos_err_m: tuple[float, float]
    foot_rot_err_rad: tuple[float, float]
    hand_pos_err_m: tuple[float, float]
    com_err_m: float
    com_iterations: int
    fk: Forward
    com_gain: np.ndarray = field(default_factory=lambda: np.eye(3) / 0.75)  # d(torso)/d(CoM), last loop's
    hands_in_torso_m: np.ndarray | None = None  # (2, 3) the hand points solved for, torso frame
    sole_yaw_err_rad: float = nan  # the soles' mean yaw error (achieved less target; FK's
    #                                     arithmetic, not numpy's: within 1e-12 of _mean_yaw_error)


def _finite(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"IK target {name}: expected shape {shape}, got {arr.shape}")
    if not all_finite(arr.ravel()):
        raise ValueError(f"IK target {name} contains NaN or inf: {arr.tolist()}")
    return arr


def _pose(name: str, value: object) -> np.ndarray:
    T = _finite(name, value, (4, 4))
    if not is_rotation(T, K.TARGET_ROT_TOL):
        raise ValueError(f"IK target {name}: the 3x3 block is not a rotation matrix")
    return T


_F64 = np.dtype(np.float64)


def _is_c_array(value: object, shape: tuple[int, ...]) -> bool:
    """Whether ``value`` is a C-contiguous native float64 array of ``shape`` (a descriptor
    equal to numpy's, as a compiled kernel's returned arrays carry: any other takes the checks
    one by one)."""
    return (type(value) is np.ndarray and value.shape == shape and value.dtype == _F64
            and value.flags.c_contiguous)


class _Refused(ValueError):
    """The compiled solve refused a target: not finite, or a rotation in it not proper."""


def _com_target_packed(t: IKTarget) -> tuple[np.ndarray, np.ndarray, bool] | None:
    """A CoM target's soles (2, 4, 4) and hands (2, 3) packed and whether the hands are in the
    world, when all its arrays are C-contiguous float64 ones of their shapes (the compiled solve
    checks their values); None otherwise (:meth:`NaoIK.solve`'s checks one by one then say why)."""
    if t.torso_in_world is not None or not (
            _is_c_array(t.l_sole_in_world, (4, 4)) and _is_c_array(t.r_sole_in_world, (4, 4))
            and _is_c_array(t.com_in_world_m, (3,))
            and _is_c_array(t.torso_rot_in_world, (3, 3))):
        return None
    world = t.hands_in_world_m is not None
    if world:
        if not (t.l_hand_in_torso_m is None and t.r_hand_in_torso_m is None
                and _is_c_array(t.hands_in_world_m, (2, 3))):
            return None
        hands = t.hands_in_world_m
    elif _is_c_array(t.l_hand_in_torso_m, (3,)) and _is_c_array(t.r_hand_in_torso_m, (3,)):
        hands = np.empty((2, 3))
        hands[0], hands[1] = t.l_hand_in_torso_m, t.r_hand_in_torso_m
    else:
        return None
    soles = np.empty((2, 4, 4))
    soles[0], soles[1] = t.l_sole_in_world, t.r_sole_in_world
    return soles, hands, world


class NaoIK:
    """Whole-body IK; stateless apart from the precomputed kinematics. The solve itself is the
    compiled ``robots.ik_kernels.solve``; this class validates targets and packs results."""

    def __init__(self, kinematics: NaoKinematics | None = None, params: IKParams = IKParams()) -> None:
        self.kin = kinematics or default_kinematics()
        self.params = params
        self.lower, self.upper = self.kin.model.limits.lower, self.kin.model.limits.upper
        li = self.kin.link_index
        arm_idx = [JOINT_INDEX[s + j] for s in "LR" for j in _ARM_JOINTS]
        leg_idx = [JOINT_INDEX[s + j] for s in "LR" for j in _LEG_JOINTS[1:]]
        self._idx = np.array(arm_idx + leg_idx + [JOINT_INDEX["LHipYawPitch"], li["l_sole"], li["r_sole"],
                                                  li["l_hand"], li["r_hand"]], dtype=np.int64)
        assert len(self._idx) == K.N_IDX
        self._par = np.array([params.elbow_yaw_left_rad, params.wrist_yaw_left_rad,
                              params.hip_yaw_pitch_left_weight, params.com_tol_m, params.com_max_iter,
                              params.reach_tol_m, params.reach_tol_rad,   # reachable: within them
                              max(params.reach_tol_m, params.com_tol_m)])
        self._bounds = (np.ascontiguousarray(self.lower, dtype=float), np.ascontiguousarray(self.upper, dtype=float))
        self._yaw_kept_rad = 0.5 * params.reach_tol_rad - _YAW_ERR_MARGIN_RAD   # see _balance_hip_yaw
        self._n_joints, self._transforms_shape = len(self.lower), (len(self.kin.link_names), 4, 4)
        self._free_key: tuple | None = None       # _free_joints' last joints and vector
        self._free_q = np.zeros(len(self.lower))
        self._sens = np.zeros((4, 3, 3))
        self._sens[2] = self._sens[3] = np.eye(3) / 0.75   # used only by the calibration below
        self._constants = (self._idx, *self._bounds, self._par, self._sens, *self.kin.packed)
        w_foot, w_hand = self._com_sensitivities()
        self._sens[0], self._sens[1] = w_foot, w_hand
        # the torso moving with feet (and world-fixed hands) in place moves the CoM by
        # (I - 2 W_f [- 2 W_h]) of it
        self._sens[2] = np.linalg.inv(np.eye(3) - 2.0 * w_foot)
        self._sens[3] = np.linalg.inv(np.eye(3) - 2.0 * (w_foot + w_hand))

    def _com_sensitivities(self) -> tuple[np.ndarray, np.ndarray]:
        """d(CoM)/d(point) (3x3 each, torso frame, per foot and per hand: the mean of left and
        right) with the torso fixed, by central differences at a nominal carrying stance. They
        make the CoM loop's first step a full first-order prediction (see ``ik_kernels.solve``)."""
        T = np.eye(4)
        T[:3, 3] = (-0.015, 0.0, 0.306)
        soles = np.stack([np.eye(4), np.eye(4)])
        soles[0, 1, 3], soles[1, 1, 3] = geo.HIP_OFFSET_Y, -geo.HIP_OFFSET_Y
        hands = np.array([[0.11, 0.10, -0.056], [0.11, -0.10, -0.056]])
        h = 0.005

        def com(sole_shift: np.ndarray, hand_shift: np.ndarray) -> np.ndarray:
            moved = soles.copy()
            moved[:, :3, 3] += sole_shift
            return self._kernel(moved, hands + hand_shift, None, None, T, False, None,
                                np.zeros(len(self.lower))).fk.com_in_torso_m

        w_foot, w_hand = np.zeros((3, 3)), np.zeros((3, 3))
        for i in (0, 1):
            for axis in range(3):
                d = np.zeros((2, 3))
                d[i, axis] = h
                w_foot[:, axis] += (com(d, 0 * d) - com(-d, 0 * d)) / (4 * h)
                w_hand[:, axis] += (com(0 * d, d) - com(0 * d, -d)) / (4 * h)
        return w_foot, w_hand

    def _free_joints(self, joints: Mapping[str, float]) -> np.ndarray:
        """The joint vector (read-only) with the caller's head and hand ``joints`` set, the
        rest 0; the last one is kept and given again while the joints are the same."""
        key = tuple(joints.items())
        if key == self._free_key:
            return self._free_q
        q = np.zeros(len(self.lower))
        for name, value in joints.items():
            if name not in JOINT_INDEX:
                raise ValueError(f"unknown NAO joint name {name!r}")
            if name in _SOLVED:
                raise ValueError(f"joint {name!r} is solved by the IK; only {FREE_JOINTS} may be set")
            if not np.isfinite(value):
                raise ValueError(f"IK target other_joints_rad[{name!r}] is not finite: {value}")
            q[JOINT_INDEX[name]] = float(value)
        q.flags.writeable = False
        self._free_key, self._free_q = key, q
        return q

    def solve(self, target: IKTarget, warm_start: IKResult | None = None) -> IKResult:
        """Joint angles for ``target``; ``warm_start`` (the previous result) speeds the CoM loop.
        Raises ValueError for non-finite or malformed targets and unknown joint names."""
        packed = _com_target_packed(target)
        if packed is not None:               # a CoM target, checked by the compiled solve
            soles, hands, world = packed
            try:
                return self._solve_com(soles, hands, world, target.com_in_world_m,
                                       target.torso_rot_in_world,
                                       self._free_joints(target.other_joints_rad), warm_start,
                                       target.balance_hip_yaw)
            except ValueError:
                pass                         # the checks one by one say why, in their order
        soles = np.array((_pose("l_sole_in_world", target.l_sole_in_world),
                          _pose("r_sole_in_world", target.r_sole_in_world)))
        q_free = self._free_joints(target.other_joints_rad)
        if target.hands_in_world_m is not None:
            if target.l_hand_in_torso_m is not None or target.r_hand_in_torso_m is not None:
                raise ValueError("IK target: give the hands in the torso frame or in the world, not both")
            hands, world = _finite("hands_in_world_m", target.hands_in_world_m, (2, 3)), True
        else:
            hands, world = np.array((_finite("l_hand_in_torso_m", target.l_hand_in_torso_m, (3,)),
                                     _finite("r_hand_in_torso_m", target.r_hand_in_torso_m, (3,)))), False
        if target.torso_in_world is not None:
            T0 = _pose("torso_in_world", target.torso_in_world)
            return self._kernel(soles, hands, None, None, T0, world, None, q_free)
        if target.com_in_world_m is None:
            raise ValueError("IK target needs torso_in_world or com_in_world_m")
        com_target = _finite("com_in_world_m", target.com_in_world_m, (3,))
        R = _finite("torso_rot_in_world", target.torso_rot_in_world, (3, 3))
        if not is_rotation(R, K.TARGET_ROT_TOL):
            raise ValueError("IK target torso_rot_in_world is not a rotation matrix")
        return self._solve_com(soles, hands, world, com_target, R, q_free, warm_start,
                               target.balance_hip_yaw)

    def solve_com(self, soles: np.ndarray, hands: np.ndarray, hands_in_world: bool,
                  com_in_world_m: np.ndarray, torso_rot_in_world: np.ndarray,
                  other_joints_rad: Mapping[str, float],
                  warm_start: IKResult | None = None) -> IKResult:
        """:meth:`solve` of a CoM target with ``balance_hip_yaw``, given as arrays: ``soles``
        (2, 4, 4: left, right in the world), ``hands`` (2, 3: left, right; the world's points
        with ``hands_in_world``, else the torso frame's), the CoM (3,) m and the torso's first
        rotation (3, 3). The same result without an :class:`IKTarget`; arrays that are not
        C-contiguous float64, not finite or not proper rotations take :meth:`solve`'s checks."""
        com, R = com_in_world_m, torso_rot_in_world
        if (_is_c_array(soles, (2, 4, 4)) and _is_c_array(hands, (2, 3))
                and _is_c_array(com, (3,)) and _is_c_array(R, (3, 3))):
            try:                             # the compiled solve checks the values
                return self._solve_com(soles, hands, hands_in_world, com, R,
                                       self._free_joints(other_joints_rad), warm_start, True)
            except ValueError:
                pass                         # solve's checks one by one say why, in their order
        torso = (None, None) if hands_in_world else (hands[0], hands[1])
        return self.solve(IKTarget(
            soles[0], soles[1], *torso, com_in_world_m=com, torso_rot_in_world=R,
            other_joints_rad=other_joints_rad,
            hands_in_world_m=hands if hands_in_world else None, balance_hip_yaw=True),
            warm_start)

    def _solve_com(self, soles, hands, world, com_target, R, q_free, warm_start,
                   balance: bool) -> IKResult:
        """A checked CoM target's solve (balanced with ``balance``)."""
        res = self._kernel(soles, hands, com_target, R, None, world, warm_start, q_free)
        if balance and not abs(res.sole_yaw_err_rad) <= self._yaw_kept_rad:
            res = self._balance_hip_yaw(res, soles, hands, com_target, R, world, q_free)
        return res

    def _balance_hip_yaw(self, res: IKResult, soles, hands, com_target, R, world, q_free) -> IKResult:
        """Turn the torso about z until the soles' mean yaw error is within the tolerance
        (secant steps from a unit slope: a torso turned by φ turns both achieved soles by ≈ φ).
        A result whose kernel-side error is within it by far more than the two computations
        can differ (``_yaw_kept_rad``) is kept without numpy's (whose value the steps use): the
        caller does not call this for one."""
        tol = 0.5 * self.params.reach_tol_rad
        phi, err = 0.0, _mean_yaw_error(res, soles)
        prev: tuple[float, float] | None = None
        for _ in range(self.params.hip_yaw_balance_iter):
            if abs(err) <= tol:
                break
            slope = 1.0
            if prev is not None and abs(phi - prev[0]) > 1e-9:
                slope = (err - prev[1]) / (phi - prev[0])
                if not 0.2 <= slope <= 5.0:
                    slope = 1.0
            prev = (phi, err)
            phi -= err / slope
            res = self._kernel(soles, hands, com_target, _rz(phi) @ R, None, world, res, q_free)
            if abs(res.sole_yaw_err_rad) <= self._yaw_kept_rad:
                break                            # the next check's break
            err = _mean_yaw_error(res, soles)
        return res

    def _kernel(self, soles, hands, com_target, R, T0, world, warm, q_free) -> IKResult:
        com = com_target is not None
        if com and warm is not None:
            warm_fk, warm_hands = warm.fk, warm.hands_in_torso_m
            flags = _FLAGS[bool(world), True, True, warm_hands is not None]
            warm_args = (warm.torso_in_world, warm_fk.com_in_torso_m, warm_fk.transforms,
                         _NO_WARM[3] if warm_hands is None else warm_hands)
        else:
            flags, warm_args = _FLAGS[bool(world), com, False, False], _NO_WARM
        q = np.empty(self._n_joints)
        T = np.empty((4, 4))
        transforms = np.empty(self._transforms_shape)
        hands_t = np.empty((2, 3))
        gain = np.empty((3, 3))
        com_t = np.empty(3)
        (iters, clamped, reachable, foot_l, foot_r, rot_l, rot_r, hand_l, hand_r, com_err,
         yaw_err) = K.solve(
            soles, hands, com_target if com else _I3[0], _I3 if R is None else R,
            _I4 if T0 is None else T0, flags, *warm_args, q_free, *self._constants,
            q, T, transforms, hands_t, gain, com_t)
        if iters == K.REFUSED:
            raise _Refused("IK target not finite, or a rotation in it not proper")
        fk = frozen_from(Forward, {"transforms": transforms, "link_index": self.kin.link_index,
                                   "com_in_torso_m": com_t})
        return frozen_from(IKResult, {
            "q": q, "torso_in_world": T, "reachable": reachable, "clamped": _clamped_names(clamped),
            "foot_pos_err_m": (foot_l, foot_r), "foot_rot_err_rad": (rot_l, rot_r),
            "hand_pos_err_m": (hand_l, hand_r), "com_err_m": com_err, "com_iterations": iters,
            "fk": fk, "com_gain": gain, "hands_in_torso_m": hands_t, "sole_yaw_err_rad": yaw_err})


def _mean_yaw_error(res: IKResult, soles: np.ndarray) -> float:
    """The mean over both feet of the achieved sole's yaw less its target's (rad, wrapped)."""
    li = res.fk.link_index
    soles_at = (li["l_sole"], li["r_sole"])
    achieved = res.torso_in_world[:3, :3] @ res.fk.transforms[soles_at, :3, :3]
    d = soles[:, :3, :3].transpose(0, 2, 1) @ achieved          # (2, 3, 3) target → achieved
    errs = np.arctan2(d[:, 1, 0] - d[:, 0, 1], d[:, 0, 0] + d[:, 1, 1])
    return float(0.5 * (errs[0] + errs[1]))


@functools.lru_cache(maxsize=64)
def _clamped_names(mask: int) -> tuple[str, ...]:
    """The names of the joints whose bits are set in ``mask`` (bit j: joint j, LoLA order)."""
    return tuple(name for j, name in enumerate(LOLA_JOINTS) if mask >> j & 1)


def _flags(hands_world: bool, com: bool, warm: bool, warm_hands: bool) -> np.ndarray:
    """The kernel's flags (``K.F_*``) of one combination (shared: the kernel only reads it)."""
    flags = np.zeros(4, dtype=np.int64)
    flags[K.F_HANDS_WORLD], flags[K.F_COM] = hands_world, com
    flags[K.F_WARM], flags[K.F_WARM_HANDS] = warm, warm_hands
    return flags


_FLAGS = {key: _flags(*key) for key in itertools.product((False, True), repeat=4)}


_YAW_ERR_MARGIN_RAD = 1e-9     # ≫ how far the kernel's and numpy's yaw errors can differ


_I4 = np.eye(4)
_NO_WARM = (np.eye(4), np.zeros(3), np.zeros((1, 4, 4)), np.zeros((2, 3)))   # read only when warm
