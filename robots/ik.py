"""Whole-body inverse kinematics of the NAO: analytic legs and arms, CoM by iteration.

Legs follow the closed form of Graf et al. / Kofinas et al.: rotating the hip frame by
45 deg about x turns the hip yaw-pitch axis into a vertical one. Each leg's 6-DoF solution
gives its own hip yaw-pitch; the single motor takes their weighted mean (clamped), then each
leg is re-solved with that value: ankle position and sole normal exactly, foot yaw as close
as the coupling allows. Arms reach a hand position (torso frame) with ElbowYaw and WristYaw
fixed by parameters (default: elbow bending in the arm's vertical plane, hand level).
A CoM target is met by shifting the torso until FK's CoM equals it (quasi-Newton).
Units: m, rad. Joint vectors are 25 angles in LoLA order.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from math import acos, atan2, cos, hypot, pi, sin, sqrt

import numpy as np

from robots import nao_urdf as geo
from robots.kinematics import Forward, NaoKinematics, default_kinematics
from robots.kinematics import rot_x as _rx
from robots.kinematics import rot_y as _ry
from robots.kinematics import rot_z as _rz
from robots.nao_model import JOINT_INDEX

_C45 = sqrt(0.5)
_I3 = np.eye(3)
_RX_MINUS45 = np.array([[1.0, 0.0, 0.0], [0.0, _C45, _C45], [0.0, -_C45, _C45]])
_ARM_JOINTS = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")
_LEG_JOINTS = ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
_SOLVED = {s + j for s in "LR" for j in _ARM_JOINTS + _LEG_JOINTS}
FREE_JOINTS = ("HeadYaw", "HeadPitch", "LHand", "RHand")
_ELBOW_YAW_STEPS = (1.0, 0.85, 0.7, 0.55, 0.4, 0.25, 0.1, 0.0, 1.15, 1.3)
_KNEE_MAX = 2.11255  # rad, KneePitch upper limit (nao-facts)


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


@dataclass(frozen=True)
class IKTarget:
    """Targets: soles as 4x4 poses in the world, hand points (m) in the torso frame, and either
    the torso pose in the world or a CoM position in the world (with the torso orientation)."""

    l_sole_in_world: np.ndarray
    r_sole_in_world: np.ndarray
    l_hand_in_torso_m: np.ndarray
    r_hand_in_torso_m: np.ndarray
    torso_in_world: np.ndarray | None = None
    com_in_world_m: np.ndarray | None = None
    torso_rot_in_world: np.ndarray = field(default_factory=lambda: np.eye(3))
    other_joints_rad: Mapping[str, float] = field(default_factory=dict)  # HeadYaw, HeadPitch, LHand, RHand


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
    com_gain: np.ndarray = field(default_factory=lambda: np.eye(3) / 0.75)  # d(torso)/d(CoM), learned

    @property
    def com_offset_in_torso_m(self) -> np.ndarray:
        """CoM minus torso origin, torso frame (m): the warm start of the next CoM solve."""
        return self.fk.com_in_torso_m


def _finite(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"IK target {name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"IK target {name} contains NaN or inf: {arr.tolist()}")
    return arr


def _pose(name: str, value: object) -> np.ndarray:
    T = _finite(name, value, (4, 4))
    R = T[:3, :3]
    if np.abs(R @ R.T - _I3).max() > 1e-6 or _det3(R) < 0.0:
        raise ValueError(f"IK target {name}: the 3x3 block is not a rotation matrix")
    return T


def _det3(R: np.ndarray) -> float:
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _rot_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(acos(min(1.0, max(-1.0, c))))


def _leg_frame(T_torso_sole: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Ankle rotation and position relative to the hip, in the 45 deg-rotated hip frame."""
    R = T_torso_sole[:3, :3]
    ankle = T_torso_sole[:3, 3] + R[:, 2] * geo.FOOT_HEIGHT
    ankle = ankle - np.array([0.0, side * geo.HIP_OFFSET_Y, -geo.HIP_OFFSET_Z])
    rot = _RX_MINUS45 if side > 0 else _RX_MINUS45.T
    return rot @ R, rot @ ankle


def _leg_yaw(Rq: np.ndarray, aq: np.ndarray) -> float:
    """Rotated-frame hip yaw psi of the exact 6-DoF solution (ankle-first)."""
    L1, L2 = geo.THIGH_LENGTH, geo.TIBIA_LENGTH
    p = -Rq.T @ aq  # hip in the ankle frame
    roll = atan2(p[1], p[2])
    ck = (p @ p - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    knee = acos(min(1.0, max(-1.0, ck)))
    pitch = atan2(-L1 * sin(knee), L2 + L1 * cos(knee)) - atan2(p[0], hypot(p[1], p[2]))
    M = Rq @ _rx(-roll) @ _ry(-(knee + pitch))  # = Rz(psi) Rx(.) Ry(hip pitch)
    return atan2(-M[0, 1], M[1, 1])


def _leg_given_yaw(Rq: np.ndarray, aq: np.ndarray, psi: float) -> tuple[float, float, float, float, float]:
    """Hip roll' (rotated), hip pitch, knee, ankle pitch, ankle roll for a fixed yaw psi."""
    L1, L2 = geo.THIGH_LENGTH, geo.TIBIA_LENGTH
    Rzt = _rz(-psi)
    a, R = Rzt @ aq, Rzt @ Rq
    ck = (a @ a - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    knee = acos(min(1.0, max(-1.0, ck)))
    roll = atan2(a[1], -a[2])
    pitch = atan2(-a[0], hypot(a[1], a[2])) - atan2(L2 * sin(knee), L1 + L2 * cos(knee))
    z = (_rx(roll) @ _ry(pitch + knee)).T @ R[:, 2]
    return roll, pitch, knee, atan2(z[0], z[2]), atan2(-z[1], hypot(z[0], z[2]))


def _arm_fixed_yaw(target: np.ndarray, side: float, ey: float, wy: float, lo: np.ndarray, hi: np.ndarray) -> list[float]:
    """ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw placing the hand point at
    ``target`` (torso frame); nearest direction when out of reach. ``lo``/``hi``: limits."""
    t = target - np.array([0.0, side * geo.SHOULDER_OFFSET_Y, geo.SHOULDER_OFFSET_Z])
    b = np.array([geo.UPPER_ARM_LENGTH, side * geo.ELBOW_OFFSET_Y, 0.0])
    h = np.array([geo.LOWER_ARM_LENGTH, 0.0, 0.0]) + _rx(wy) @ np.array([geo.HAND_OFFSET_X, 0.0, -geo.HAND_OFFSET_Z])
    bp = _rx(-ey) @ b
    A, B, C = bp[0] * h[0] + bp[1] * h[1], bp[1] * h[0] - bp[0] * h[1], bp[2] * h[2]
    D = (t @ t - b @ b - h @ h) / 2.0 - C
    r = hypot(A, B)
    base, spread = atan2(B, A), acos(min(1.0, max(-1.0, D / r)))
    er = _pick([base + spread, base - spread], lo[3], hi[3])
    v = b + _rx(ey) @ _rz(er) @ h
    r2 = hypot(v[0], v[1])
    base2, spread2 = atan2(v[0], v[1]), acos(min(1.0, max(-1.0, t[1] / r2)))
    sr = _pick([base2 + spread2, base2 - spread2], lo[1], hi[1])
    u = _rz(sr) @ v
    sp = _wrap(atan2(t[0], t[2]) - atan2(u[0], u[2]))
    return [sp, sr, ey, er, wy]


def _violation(q: list[float], lo: np.ndarray, hi: np.ndarray) -> float:
    return float(sum(max(a - b, 0.0, c - d) for a, b, c, d in zip(lo, q, q, hi)))


def _arm(target: np.ndarray, side: float, ey: float, wy: float, lo: np.ndarray, hi: np.ndarray) -> list[float]:
    """Arm angles for a hand point (torso frame): ElbowYaw ``ey`` (WristYaw ``wy``) when that is
    within limits, else the first ElbowYaw towards 0 (WristYaw keeping ey + wy) that is."""
    best, best_v = None, np.inf
    for f in _ELBOW_YAW_STEPS:
        q = _arm_fixed_yaw(target, side, ey * f, wy - ey * (1.0 - f), lo, hi)
        v = _violation(q, lo, hi)
        if v < best_v:
            best, best_v = q, v
        if v <= 1e-12:
            break
    return best


def _wrap(a: float) -> float:
    return (a + pi) % (2 * pi) - pi


def _pick(candidates: list[float], lo: float, hi: float) -> float:
    """The candidate angle (wrapped) with the smallest limit violation, then smallest |angle|."""
    wrapped = [_wrap(c) for c in candidates]
    return min(wrapped, key=lambda a: (max(lo - a, 0.0, a - hi), abs(a)))


class NaoIK:
    """Whole-body IK; stateless apart from the precomputed kinematics."""

    def __init__(self, kinematics: NaoKinematics | None = None, params: IKParams = IKParams()) -> None:
        self.kin = kinematics or default_kinematics()
        self.params = params
        self.lower, self.upper = self.kin.model.limits.lower, self.kin.model.limits.upper
        self._arm_idx = {s: [JOINT_INDEX[s + j] for j in _ARM_JOINTS] for s in "LR"}
        self._leg_idx = {s: [JOINT_INDEX[s + j] for j in _LEG_JOINTS[1:]] for s in "LR"}
        self._hyp = JOINT_INDEX["LHipYawPitch"]

    def _upper_body(self, target: IKTarget) -> np.ndarray:
        q = np.zeros(len(self.lower))
        for name, value in target.other_joints_rad.items():
            if name not in JOINT_INDEX:
                raise ValueError(f"unknown NAO joint name {name!r}")
            if name in _SOLVED:
                raise ValueError(f"joint {name!r} is solved by the IK; only {FREE_JOINTS} may be set")
            if not np.isfinite(value):
                raise ValueError(f"IK target other_joints_rad[{name!r}] is not finite: {value}")
            q[JOINT_INDEX[name]] = float(value)
        p = self.params
        for s, side, hand in (("L", 1.0, target.l_hand_in_torso_m), ("R", -1.0, target.r_hand_in_torso_m)):
            idx = self._arm_idx[s]
            q[idx] = _arm(_finite(f"{s.lower()}_hand_in_torso_m", hand, (3,)), side,
                          side * p.elbow_yaw_left_rad, side * p.wrist_yaw_left_rad, self.lower[idx], self.upper[idx])
        return q

    def _legs(self, q: np.ndarray, T_world_torso: np.ndarray, soles: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        inv = _inv(T_world_torso)
        frames = [_leg_frame(inv @ T, side) for T, side in zip(soles, (1.0, -1.0))]
        # left: rotated yaw psi = -HipYawPitch; right: psi = +HipYawPitch
        hyp_l, hyp_r = -_leg_yaw(*frames[0]), _leg_yaw(*frames[1])
        w = self.params.hip_yaw_pitch_left_weight
        hyp = min(self.upper[self._hyp], max(self.lower[self._hyp], w * hyp_l + (1.0 - w) * hyp_r))
        q[self._hyp] = hyp
        for (Rq, aq), s, side in zip(frames, "LR", (1.0, -1.0)):
            roll, pitch, knee, ankle_pitch, ankle_roll = _leg_given_yaw(Rq, aq, -side * hyp)
            q[self._leg_idx[s]] = (roll + side * pi / 4, pitch, knee, ankle_pitch, ankle_roll)
        return q

    def solve(self, target: IKTarget, warm_start: IKResult | None = None) -> IKResult:
        """Joint angles for ``target``; ``warm_start`` (the previous result) speeds the CoM loop.
        Raises ValueError for non-finite or malformed targets and unknown joint names."""
        soles = (_pose("l_sole_in_world", target.l_sole_in_world), _pose("r_sole_in_world", target.r_sole_in_world))
        q0 = self._upper_body(target)
        if target.torso_in_world is not None:
            T = _pose("torso_in_world", target.torso_in_world).copy()
            q, fk, clamped = self._finish(q0, T, soles)
            com_err, iters = 0.0, 0
        else:
            if target.com_in_world_m is None:
                raise ValueError("IK target needs torso_in_world or com_in_world_m")
            com_target = _finite("com_in_world_m", target.com_in_world_m, (3,))
            R = _pose("torso_rot_in_world", _block(target.torso_rot_in_world))[:3, :3]
            q, fk, clamped, T, com_err, iters, gain = self._com_loop(q0, R, com_target, soles, warm_start)
            return self._result(q, fk, T, target, soles, clamped, com_err, iters, gain)
        return self._result(q, fk, T, target, soles, clamped, com_err, iters, np.eye(3) / 0.75)

    def _finish(self, q0: np.ndarray, T: np.ndarray, soles) -> tuple[np.ndarray, Forward, tuple[str, ...]]:
        raw = self._legs(q0.copy(), T, soles)
        if not np.all(np.isfinite(raw)):  # cannot happen with clipped acos; never hand out NaN
            raw = np.where(np.isfinite(raw), raw, 0.0)
        clamp = self.kin.model.clamp_to_limits(raw)
        return clamp.q, self.kin.forward(clamp.q), clamp.clamped

    def _com_loop(self, q0, R, com_target, soles, warm_start):
        T = np.eye(4)
        T[:3, :3] = R
        if warm_start is None:  # legs move less than the torso: d(CoM)/d(torso) ~ 0.75 I
            gain = np.eye(3) / 0.75
            T[:3, 3] = com_target - R @ np.array([0.02, 0.0, -0.04])
        else:  # first-order prediction from the previous solution and its learned sensitivity
            gain, T_prev = warm_start.com_gain, warm_start.torso_in_world
            T[:3, 3] = T_prev[:3, 3] + gain @ (com_target - warm_start.fk.com(T_prev))
            if not np.array_equal(T_prev[:3, :3], R):
                T[:3, 3] += (T_prev[:3, :3] - R) @ warm_start.com_offset_in_torso_m
        prev = None
        for it in range(1, self.params.com_max_iter + 1):
            q, fk, clamped = self._finish(q0, T, soles)
            err = com_target - fk.com(T)
            if float(np.linalg.norm(err)) < self.params.com_tol_m:
                break
            if prev is not None:  # Broyden update of the inverse sensitivity
                dx, df = T[:3, 3] - prev[0], prev[1] - err
                denom = dx @ gain @ df
                if abs(denom) > 1e-12:
                    gain = gain + np.outer(dx - gain @ df, dx @ gain) / denom
            prev = (T[:3, 3].copy(), err)
            T = T.copy()
            T[:3, 3] = self._project_reach(T[:3, 3] + gain @ err, R, soles)
        return q, fk, clamped, T, float(np.linalg.norm(err)), it, gain

    @staticmethod
    def _project_reach(p: np.ndarray, R: np.ndarray, soles) -> np.ndarray:
        """Nearest torso position (m) keeping both hip-ankle distances within leg length."""
        L1, L2 = geo.THIGH_LENGTH, geo.TIBIA_LENGTH
        reach = L1 + L2 - 1e-6
        fold = sqrt(L1 * L1 + L2 * L2 + 2 * L1 * L2 * cos(_KNEE_MAX)) + 1e-6
        centres = []
        for T_sole, side in zip(soles, (1.0, -1.0)):
            ankle = T_sole[:3, 3] + T_sole[:3, 2] * geo.FOOT_HEIGHT
            centres.append(ankle - R @ np.array([0.0, side * geo.HIP_OFFSET_Y, -geo.HIP_OFFSET_Z]))
        for _ in range(20):  # alternating projections onto the two balls
            moved = False
            for c in centres:
                d = p - c
                n = float(np.linalg.norm(d))
                if n > reach or fold > n > 1e-9:
                    p, moved = c + d * (min(reach, max(fold, n)) / n), True
            if not moved:
                break
        return p

    def _result(self, q, fk, T, target, soles, clamped, com_err, iters, gain) -> IKResult:
        foot_pos, foot_rot = [], []
        for frame, T_target in zip(("l_sole", "r_sole"), soles):
            T_fk = fk.pose(frame, T)
            foot_pos.append(float(np.linalg.norm(T_fk[:3, 3] - T_target[:3, 3])))
            foot_rot.append(_rot_angle(T_fk[:3, :3], T_target[:3, :3]))
        hands = (float(np.linalg.norm(fk.pose("l_hand")[:3, 3] - target.l_hand_in_torso_m)),
                 float(np.linalg.norm(fk.pose("r_hand")[:3, 3] - target.r_hand_in_torso_m)))
        p = self.params
        reachable = (max(foot_pos + list(hands)) <= p.reach_tol_m and max(foot_rot) <= p.reach_tol_rad
                     and com_err <= max(p.reach_tol_m, p.com_tol_m))
        return IKResult(q=q, torso_in_world=T, reachable=bool(reachable), clamped=clamped,
                        foot_pos_err_m=tuple(foot_pos), foot_rot_err_rad=tuple(foot_rot),
                        hand_pos_err_m=hands, com_err_m=com_err, com_iterations=iters, fk=fk,
                        com_gain=gain)


def _block(R: object) -> np.ndarray:
    """3x3 rotation into a 4x4 pose (for validation)."""
    T = np.eye(4)
    T[:3, :3] = _finite("torso_rot_in_world", R, (3, 3))
    return T


def sample_walking_target(rng: np.random.Generator, com_height_m: tuple[float, float] = (0.26, 0.30),
                          foot_yaw_spread_rad: float = 0.0, torso_pitch_max_rad: float = 0.0) -> IKTarget:
    """A random walking-like target: flat feet within +-5 cm of nominal (swing foot up to 3 cm
    up), foot yaws +-``foot_yaw_spread_rad`` about the torso yaw, torso pitch
    +-``torso_pitch_max_rad`` (both make the shared hip yaw-pitch inexact), CoM between the feet at the
    given height above the floor, hands in front of the shoulders within the arms' reach."""
    yaw, spread = rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0) * foot_yaw_spread_rad
    soles = []
    for side in (1.0, -1.0):
        T = np.eye(4)
        T[:3, :3] = _rz(yaw + side * spread)
        T[:3, 3] = [rng.uniform(-0.05, 0.05), side * geo.HIP_OFFSET_Y + rng.uniform(-0.02, 0.03) * side, 0.0]
        soles.append(T)
    soles[int(rng.integers(2))][2, 3] = rng.uniform(0.0, 0.03)
    mid = (soles[0][:3, 3] + soles[1][:3, 3]) / 2.0
    com = np.array([mid[0] + rng.uniform(-0.02, 0.02), mid[1] + rng.uniform(-0.02, 0.02), rng.uniform(*com_height_m)])
    hands = []
    for side in (1.0, -1.0):  # within the arm's reach shell, in front of the shoulder
        az, el, reach = rng.uniform(-0.25, 0.15), rng.uniform(-0.9, 0.1), rng.uniform(0.17, 0.21)
        u = np.array([cos(el) * cos(az), side * cos(el) * sin(az), sin(el)])
        hands.append(np.array([0.0, side * geo.SHOULDER_OFFSET_Y, geo.SHOULDER_OFFSET_Z]) + reach * u)
    return IKTarget(l_sole_in_world=soles[0], r_sole_in_world=soles[1], l_hand_in_torso_m=hands[0],
                    r_hand_in_torso_m=hands[1], com_in_world_m=com,
                    torso_rot_in_world=_rz(yaw) @ _ry(rng.uniform(-1.0, 1.0) * torso_pitch_max_rad))


def bench(n_ticks: int = 2000, seed: int = 0) -> dict[str, float]:
    """Warm-started IK timing (s) over a slowly moving CoM: one solve per 60 Hz tick."""
    import time

    ik, rng = NaoIK(), np.random.default_rng(seed)
    base = sample_walking_target(rng, (0.26, 0.27))
    result, times = None, []
    for k in range(n_ticks):
        phase = 2 * pi * k / 60.0  # a 1 s sway of +-3 cm sideways, +-5 mm forward
        com = base.com_in_world_m + np.array([0.005 * sin(phase), 0.03 * sin(phase), 0.0])
        target = IKTarget(base.l_sole_in_world, base.r_sole_in_world, base.l_hand_in_torso_m,
                          base.r_hand_in_torso_m, com_in_world_m=com, torso_rot_in_world=base.torso_rot_in_world)
        t0 = time.perf_counter()
        result = ik.solve(target, warm_start=result)
        times.append(time.perf_counter() - t0)
    arr = np.array(times[10:])
    return {"median_s": float(np.median(arr)), "p99_s": float(np.percentile(arr, 99)),
            "cold_s": float(times[0]), "reachable": float(result.reachable)}


if __name__ == "__main__":
    stats = bench()
    print(f"IK per robot, warm-started: median {stats['median_s'] * 1e3:.3f} ms, p99 {stats['p99_s'] * 1e3:.3f} ms "
          f"(first, cold: {stats['cold_s'] * 1e3:.3f} ms)")
