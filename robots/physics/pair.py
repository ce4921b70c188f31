r"""The physics pair stepped in MuJoCo: joint targets in, sensors and truth out.

:class:`PhysicsPair` is pure (no clock, no I/O, no threads): ``set_targets`` per robot,
``step(dt)`` and :meth:`PhysicsPair.snapshot`. Robots are 0 and 1 as in ``robots.sim``.

Sensors come from the physics, as a NAO's would: 12-bit encoders (the joints' positions),
FSR-like foot forces — each foot's contact normal forces and their centre of pressure, split
over the NAO's four FSR positions — IMU roll and pitch of the torso and its gyro, and the
forces at the hands (the grasp constraints' forces). The truth is what no NAO can measure:
each robot's whole-body CoM, its ZMP from the contact forces (on a flat floor the centre of
pressure of all foot contacts), the support polygon of the soles carrying weight, the table
pose and Δ = x_c2 − x_c1 − L, and whether a robot fell (torso below ``fall_height_m`` or tilted
beyond ``fall_tilt_rad``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import mujoco
import numba as nb
import numpy as np

from controller.footsteps import SOLE_X_M, SOLE_Y_LEFT_M
from robots.physics.arms import yield_arm
from robots.physics.model import PairModel, PhysicsParams, build
from robots.sim_physics import hull_margin
from robots.sim_sensors import ENCODER_COUNT_RAD

SIDE_NAMES = ("left", "right")
MIN_FOOT_FORCE_N = 1.0          # a sole carrying less is not part of the support polygon
FALL_HEIGHT_M = 0.20            # standing, the torso origin is ≈ 0.31 m above the floor
FALL_TILT_RAD = 0.5
_ZEROS25 = np.zeros(25)
_ZEROS25.flags.writeable = False


# each sole's corners in its ankle frame (left, right), as ``sole_corners``'
_SOLE_LOCAL = np.array([[[SOLE_X_M[0], lo], [SOLE_X_M[1], lo], [SOLE_X_M[1], hi], [SOLE_X_M[0], hi]]
                        for lo, hi in (SOLE_Y_LEFT_M, (-SOLE_Y_LEFT_M[1], -SOLE_Y_LEFT_M[0]))])


@dataclass(frozen=True)
class RobotPhysics:
    """One robot at one instant (world frame, SI units; joints in LoLA order)."""

    joint_pos_rad: np.ndarray        # (25,) true
    encoders_rad: np.ndarray         # (25,) 12-bit
    torso_in_world: np.ndarray       # (4, 4)
    rpy_rad: np.ndarray              # (3,) torso roll, pitch, yaw
    gyro_rad_s: np.ndarray           # (3,) torso angular velocity, torso frame
    com_m: np.ndarray                # (3,) whole-body CoM
    com_vel_m_s: np.ndarray          # (3,)
    foot_force_n: np.ndarray         # (2,) normal force per sole (left, right)
    foot_cop_m: np.ndarray           # (2, 2) world CoP per sole, nan when unloaded
    sole_pose: np.ndarray            # (2, 3) world x, y, yaw of each ankle
    zmp_m: np.ndarray                # (2,) CoP of all contacts (nan in the air)
    hand_force_n: np.ndarray         # (3,) the table's force on both hands, world frame
    fallen: bool

    @functools.cached_property
    def support_polygon_m(self) -> np.ndarray:
        """(k, 2) CCW hull of the soles carrying ≥ MIN_FOOT_FORCE_N (computed when asked; the
        corners as ``controller.footsteps.sole_corners``')."""
        return self._support()[0]

    @functools.cached_property
    def zmp_margin_m(self) -> float:
        """Signed distance ZMP → support polygon (> 0 inside; -inf without one)."""
        return self._support()[1]

    def _support(self) -> tuple[np.ndarray, float]:
        """The support polygon and the ZMP's margin, both cached (one compiled pass)."""
        poly, margin = _support_pass(self.foot_force_n, self.sole_pose, self.zmp_m)
        self.__dict__.update(support_polygon_m=poly, zmp_margin_m=margin)
        return poly, margin


@dataclass(frozen=True)
class PhysicsSnapshot:
    t_s: float
    tick: int
    robots: tuple[RobotPhysics, RobotPhysics]
    table_in_world: np.ndarray       # (4, 4) table centre
    rel_disp_m: float                # Δ = |c2 − c1| − L (the CoMs, at any heading)
    fell: bool                       # latched: a robot fell at some time
    fell_at_s: float | None


class PhysicsPair:
    """Two NAOs and the table in MuJoCo, stepped by the caller."""

    def __init__(self, params: PhysicsParams = PhysicsParams(), pm: PairModel | None = None,
                 timed_targets: bool = False):
        """``timed_targets``: the targets come at known instants on the physics' own time (a
        lockstep robot side) and each servo moves its position target on between them
        (:meth:`step`); False (a robot side on the wall clock, whose instants jitter): a target
        holds until the next."""
        self.params = params
        self.timed_targets = bool(timed_targets)
        self.pm = pm or build(params)
        self.model = self.pm.model
        self.data = mujoco.MjData(self.model)
        m, pm = self.model, self.pm
        self._eq = np.arange(m.neq)[m.eq_type == mujoco.mjtEq.mjEQ_CONNECT].reshape(2, 2)
        self._hand_body = m.eq_obj1id[self._eq]
        self._table_body = m.eq_obj2id[self._eq]
        self._tau_rest = self.model.jnt_actfrcrange.copy()
        self._kv = -self.model.actuator_biasprm[pm.act, 2]          # (2, 25) servo damping
        arm = np.zeros(25, dtype=bool)
        arm[np.concatenate([sv.joints for sv in pm.arms[0]])] = True
        self._arm_dof = pm.dof_adr[:, arm]                           # (2, 10)
        self._arm_joints = np.flatnonzero(arm)
        self._q_lo, self._q_hi = (np.ascontiguousarray(pm.jnt_range[..., k]) for k in (0, 1))
        self._ankles = m.geom_bodyid[pm.sole_geom.ravel()]     # robot 1 l, r, robot 2 l, r
        self._ankle_roots = m.body_rootid[self._ankles]
        self._robot_of_eq = np.full(m.neq, -1)               # equality → robot of its grasp
        self._robot_of_eq[self._eq.ravel()] = np.repeat([0, 1], 2)
        self._neg_vel_max = -pm.vel_max
        self._act = pm.act.ravel()
        self._eq_key = b""                   # the equality rows _eq_sum was made for
        self._eq_ids = np.zeros(0, dtype=np.int32)        # … as an array (_measure_pass's)
        self._eq_sum = np.zeros((2, 3, 0))
        self._sole_sites = pm.sole_site.ravel()
        self._measure_idx = np.concatenate((self._ankles, self._ankle_roots, pm.root_body,
                                            self._sole_sites, [pm.table_body],
                                            pm.qpos_adr.ravel())).astype(np.int64)
        # per robot: the limits, −v_max, v_max, k_v (5, 25); the actuators, feedforwards, arm
        # joints and their dofs (25 + 25 + 10 + 10)
        self._servo_rows = np.stack([np.stack([self._q_lo[i], self._q_hi[i], self._neg_vel_max,
                                               pm.vel_max, self._kv[i]]) for i in (0, 1)])
        self._servo_idx = np.stack([np.concatenate((pm.act[i], pm.ff_act[i], self._arm_joints,
                                                    self._arm_dof[i])) for i in (0, 1)]
                                   ).astype(np.int64)
        self.distance_m = params.pair.distance_m
        self.reset()

    # --- set-up -------------------------------------------------------------------------
    def reset(self) -> None:
        """The start posture, at rest, arms unloaded; the grasp anchored where the hands are."""
        m, d, pm = self.model, self.data, self.pm
        mujoco.mj_resetData(m, d)
        for i in (0, 1):
            d.qpos[pm.qpos_adr[i]] = pm.pose.joints_rad[i]
            d.ctrl[pm.act[i]] = pm.servo_map[i] @ np.clip(pm.pose.joints_rad[i],
                                                          *pm.jnt_range[i].T)
        # RHipYawPitch follows LHipYawPitch (equality 0/1 are the mimics)
        mujoco.mj_kinematics(m, d)
        for eq, hand, table in zip(self._eq.ravel(), self._hand_body.ravel(),
                                   self._table_body.ravel()):   # the grasp where the hands are
            m.eq_data[eq, :3] = 0.0
            m.eq_data[eq, 3:6] = d.xmat[table].reshape(3, 3).T @ (d.xpos[hand] - d.xpos[table])
        m.jnt_actfrcrange[:] = self._tau_rest
        self._stiffness = [np.full(25, np.nan), np.full(25, np.nan)]   # none set yet
        # per robot: the last target q*, its time, the slope from the one before, their gap
        self._last_target: list = [(None, 0.0, np.zeros(25), 0.0)] * 2
        # the servos' position targets move on between targets (step): q*(t) = q*_k + v_k
        # (t − t_k), from the physics time t_k they were set at, v_k their velocity there
        self._ramp_q = np.clip(pm.pose.joints_rad, self._q_lo, self._q_hi)    # (2, 25) rad
        self._ramp_v = np.zeros((2, 25))                                      # rad/s
        self._ramp_t = np.zeros(2)                                            # s
        mujoco.mj_forward(m, d)
        for i in (0, 1):                               # the arms hold their own weight
            d.ctrl[pm.ff_act[i]] = pm.servo_map[i] @ self._hold(i)
        self.t_s = 0.0
        self._t_asked_s = 0.0          # the sum of the steps asked for (step's dt_s)
        self.tick = 0
        self.fell_at_s: float | None = None
        self._snap = self._measure()

    # --- inputs -------------------------------------------------------------------------
    def set_targets(self, robot: int, q_rad: np.ndarray, stiffness: np.ndarray,
                    t_s: float | None = None) -> None:
        """Joint position targets (rad, LoLA order; clamped to the limits) and stiffnesses 0..1
        (each motor's torque limit is stiffness × its peak torque); the servos' velocity
        target is the change since the previous targets over ``t_s`` (the robot side's clock,
        s; default the physics' time), within the joints' velocity limits. With
        ``timed_targets``, until the next targets each position target moves on along the
        targets' velocity at ``t_s`` (that slope carried forward by its change since the one
        before: second order, no lag on a steady acceleration; :meth:`step`). ValueError if
        not finite."""
        if robot not in (0, 1):
            raise ValueError(f"robot must be 0 or 1; got {robot!r}")
        q = np.asarray(q_rad, dtype=float)
        k = np.asarray(stiffness, dtype=float)
        if q.shape != (25,) or k.shape != (25,):
            raise ValueError("need 25 finite joint targets and stiffnesses")
        t = self.t_s if t_s is None else float(t_s)
        prev_q, prev_t, prev_v, prev_dt = self._last_target[robot]
        dt = t - prev_t
        slope_from = 0 if prev_q is None or not dt > 1e-6 else 1 if not prev_dt > 1e-6 else 2
        q, slope, status = _targets_pass(
            q, k, self._stiffness[robot], self._prev_or_q(prev_q, q), prev_v, dt, prev_dt,
            slope_from, self.timed_targets, self._servo_rows[robot], self.pm.servo_map[robot],
            self.data.qfrc_bias, self.data.ctrl, self._servo_idx[robot], self._ramp_q[robot],
            self._ramp_v[robot])
        if status < 0:
            raise ValueError("need 25 finite joint targets and stiffnesses")
        self._last_target[robot] = (q, t, slope, dt)
        self._ramp_t[robot] = self.t_s
        if status:                                       # the torque limits: on change
            self._stiffness[robot] = k.copy()
            tau = np.minimum(np.maximum(k, 0.0), 1.0) * self.pm.tau_max
            self.model.jnt_actfrcrange[self.pm.jnt[robot]] = np.column_stack([-tau, tau])

    @staticmethod
    def _prev_or_q(prev_q: np.ndarray | None, q: np.ndarray) -> np.ndarray:
        """The previous targets, or ``q`` where there are none (then not read)."""
        return q if prev_q is None else prev_q

    def _hold(self, robot: int) -> np.ndarray:
        """(25,) joint torques holding the arms' own weight at the present posture (gravity
        and velocity terms of the arm joints, MuJoCo's ``qfrc_bias``); zero off the arms. The
        Fig. 15 loop regulates the shoulder's position error about a reference q_e^ref — the
        error the arm's own weight makes — so only forces at the hands move them."""
        tau = np.zeros(25)
        tau[self._arm_joints] = self.data.qfrc_bias[self._arm_dof[robot]]
        return tau

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        """Move one robot by (dx, dy) instantly (§8.1.2's slip): feet and all, while its hands
        stay on the table — the compliant arms take the displacement, yielding as they would to
        the force (:func:`~robots.physics.arms.yield_arm`), so the grasp stays closed."""
        d = np.array([dx_m, dy_m], dtype=float)
        if not np.all(np.isfinite(d)) or np.abs(d).max() > 0.1:
            raise ValueError(f"slip must be finite and under 0.1 m; got {d.tolist()}")
        pm, qpos = self.pm, self.data.qpos
        a = pm.root_qpos[robot]
        rot = self.data.xmat[pm.root_body[robot]].reshape(3, 3)
        q = qpos[pm.qpos_adr[robot]].copy()
        for side, servo in zip(("l", "r"), pm.arms[robot]):
            q = yield_arm(servo, q, side, rot.T @ np.array([-d[0], -d[1], 0.0]))
        qpos[pm.qpos_adr[robot]] = np.clip(q, *pm.jnt_range[robot].T)
        qpos[a:a + 2] += d
        mujoco.mj_forward(self.model, self.data)
        self._snap = self._measure()

    # --- stepping -----------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance by ``dt_s``: whole MuJoCo steps (at least one) up to the time asked for so
        far, so a ``dt_s`` that is not a whole number of steps drifts by no more than half a
        step (1/120 s at 1/540 s: 4 and 5 steps in turn). With ``timed_targets``
        each servo's position target moves on between two targets along their velocity,
        q*(t) = q*_k + v_k (t − t_k) within the limits, updated at every MuJoCo step (as the
        NAO's DCM interpolates timed commands; the robot side's cycle may then be many MuJoCo
        steps long)."""
        if not (math.isfinite(dt_s) and 0.0 < dt_s <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s; got {dt_s!r}")
        m, d, h = self.model, self.data, self.model.opt.timestep
        self._t_asked_s += dt_s
        n = max(1, int(round((self._t_asked_s - self.t_s) / h)))
        if not self._ramp_v.any():
            mujoco.mj_step(m, d, nstep=n)
        else:
            q = _ramp_pass(self.t_s, h, n, self._ramp_q, self._ramp_v, self._ramp_t,
                           self._q_lo, self._q_hi)
            ctrl = np.einsum("rij,nrj->nri", self.pm.servo_map, q).reshape(n, -1)
            act, step, target = self._act, mujoco.mj_step, d.ctrl
            for j in range(n):
                target[act] = ctrl[j]
                step(m, d)
        self.t_s += n * h
        self.tick += 1
        self._snap = self._measure()

    def snapshot(self) -> PhysicsSnapshot:
        return self._snap

    state = snapshot          # the name ``robots.backends.sim.SimClock`` steps pairs by

    # --- measurements -------------------------------------------------------------------
    def _contacts(self) -> tuple[list[float], list[list[float]]]:
        """Per robot and sole (robot 1 left, right, robot 2 left, right): normal force (4,) and
        Σ p f_z (4 × [x, y]), from the floor's wrench on each foot (``cfrc_ext``: torque and
        force at the robot's CoM) moved to the floor plane z = 0 — the centre of pressure of
        its contacts. On Python floats (numpy's per-call cost is most of the arithmetic)."""
        m, d = self.model, self.data
        mujoco.mj_rnePostConstraint(m, d)
        force, moment = [], []
        for (t0, t1, _, f0, f1, f2), (p0, p1, p2) in zip(d.cfrc_ext[self._ankles].tolist(),
                                                         d.subtree_com[self._ankle_roots].tolist()):
            fz = f2 if f2 > 0.0 or f2 != f2 else 0.0          # as np.maximum(f_z, 0), NaN kept
            force.append(fz)
            moment.append([p0 * f2 - t1 - p2 * f0, p1 * f2 + t0 - p2 * f1] if not fz <= 0.0
                          else [0.0, 0.0])
        return force, moment

    def _hand_forces(self) -> np.ndarray:
        """(2, 3): the table's force on each robot's hands (world; z < 0 pulls them down)."""
        d = self.data
        ids = d.efc_id[:d.ne]                          # equality rows come first in efc
        key = ids.tobytes()
        if key != self._eq_key:                        # (re)build
            self._eq_key, self._eq_ids = key, ids.copy()
            robot = self._robot_of_eq[ids]
            self._eq_sum = np.stack([self._rows_of(robot, i) for i in (0, 1)])
        return self._eq_sum @ d.efc_force[:d.ne]

    @staticmethod
    def _rows_of(robot: np.ndarray, i: int) -> np.ndarray:
        """(3, n): sums robot ``i``'s connect rows (x, y, z in turn) of ``n`` equality rows."""
        rows = np.flatnonzero(robot == i)
        out = np.zeros((3, len(robot)))
        out[np.arange(len(rows)) % 3, rows] = 1.0
        return out

    def _measure(self) -> PhysicsSnapshot:
        """Both robots at once: one compiled pass over MuJoCo's arrays (:func:`_measure_pass`:
        the arithmetic, and the products by BLAS as numpy's), the transcendental functions on
        arrays (numpy's, to the last bit)."""
        m, d = self.model, self.data
        mujoco.mj_subtreeVel(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        buf = _measure_pass(d.cfrc_ext, d.subtree_com, d.subtree_linvel, d.xpos, d.xmat, d.cvel,
                            d.site_xpos, d.site_xmat, d.qpos, self._measure_idx, d.efc_id,
                            d.efc_force, d.ne, self._eq_ids, self._eq_sum)
        if not buf[_HANDS_OK_AT]:                     # the equality rows changed
            buf[_HANDS_AT:_HANDS_OK_AT] = self._hand_forces().ravel()
        hands = buf[_HANDS_AT:_HANDS_OK_AT].reshape(2, 3)
        buf[_ANGLE_SLOTS] = np.concatenate((np.arctan2(buf[_ATAN_Y_AT], buf[_ATAN_X_AT]),
                                            np.arcsin(buf[_ASIN_AT])))
        tilt = np.arccos(buf[_ACOS_AT]).tolist()
        vals, frames = buf[:_FRAMES_AT].reshape(2, 17), buf[_FRAMES_AT:_ENC_AT].reshape(3, 4, 4)
        enc, q = buf[_ENC_AT:_Q_AT].reshape(2, 25), buf[_Q_AT:_GYRO_AT].reshape(2, 25)
        gyro, com = buf[_GYRO_AT:_COM_AT].reshape(2, 3), buf[_COM_AT:_VEL_AT].reshape(2, 3)
        com_vel = buf[_VEL_AT:_ATAN_AT].reshape(2, 3)
        z = (frames[0, 2, 3], frames[1, 2, 3])
        fallen = [z[i] < FALL_HEIGHT_M or tilt[i] > FALL_TILT_RAD for i in (0, 1)]
        robots = tuple(_frozen(
            RobotPhysics, q[i], enc[i], frames[i], vals[i, 8:11], gyro[i], com[i], com_vel[i], vals[i, 0:2],
            vals[i, 2:6].reshape(2, 2), vals[i, 11:17].reshape(2, 3), vals[i, 6:8], hands[i],
            fallen[i]) for i in (0, 1))
        if self.fell_at_s is None and (fallen[0] or fallen[1]):
            self.fell_at_s = self.t_s
        dx, dy = buf[_HYPOT_AT:_HANDS_AT].tolist()
        rel = float(np.hypot(dx, dy)) - self.distance_m                   # any heading
        return _frozen(PhysicsSnapshot, self.t_s, self.tick, robots, frames[2], rel,
                       self.fell_at_s is not None, self.fell_at_s)


def _frozen(cls: type, *fields):
    """``cls(*fields)`` of a frozen dataclass without ``__post_init__`` given every field in
    order, without its per-field ``object.__setattr__`` (the same object)."""
    r = object.__new__(cls)
    r.__dict__.update(zip(_FIELDS[cls], fields))
    return r


_FIELDS = {cls: tuple(f.name for f in dataclasses.fields(cls))
           for cls in (RobotPhysics, PhysicsSnapshot)}
# _measure_pass's buffer: per robot 17 values (force 2, CoP 4, ZMP 2, rpy 3, soles 3 × 2), the
# frames (torsos, table; 3 × 16), encoders and joints (2 × 25 each), gyro, CoM, CoM velocity
# (2 × 3 each), the arctan2 arguments (8 + 8: torso roll, yaw, the soles' yaws), arcsin's and
# arccos's (2 each: pitch, tilt), the CoMs' x, y difference (Δ's hypot), the hands' forces
# (2 × 3) and whether they were made (1: the equality rows were those of ``eq_ids``)
_FRAMES_AT, _ENC_AT, _Q_AT, _GYRO_AT = 34, 82, 132, 182
_COM_AT, _VEL_AT, _ATAN_AT = 188, 194, 200
_ATAN_Y_AT, _ATAN_X_AT = slice(200, 208), slice(208, 216)
_ASIN_AT, _ACOS_AT, _HYPOT_AT = slice(216, 218), slice(218, 220), 220
_HANDS_AT, _HANDS_OK_AT, _MEASURE_LEN = 222, 228, 229
# where the angles go: arctan2's (roll 1, roll 2, yaw 1, yaw 2, the soles' yaws: robot 1 left,
# right, robot 2 left, right), then arcsin's (pitch 1, 2)
_ANGLE_SLOTS = np.array([8, 25, 10, 27, 13, 16, 30, 33, 9, 26])


@nb.njit(cache=True, nogil=True)
def _measure_pass(cfrc_ext: np.ndarray, subtree_com: np.ndarray, subtree_linvel: np.ndarray,
                  xpos: np.ndarray, xmat: np.ndarray, cvel: np.ndarray, site_xpos: np.ndarray,
                  site_xmat: np.ndarray, qpos: np.ndarray, idx: np.ndarray, efc_id: np.ndarray,
                  efc_force: np.ndarray, ne: int, eq_ids: np.ndarray,
                  eq_sum: np.ndarray) -> np.ndarray:
    """(229,) :meth:`PhysicsPair._measure`'s figures but the angles (their arguments instead;
    layout at :data:`_FRAMES_AT` …). ``idx``: the ankles (4), their roots (4), the torsos (2),
    the sole sites (4), the table (1) and the joints' qpos addresses (2 × 25). The soles' CoPs
    from the floor's wrench on each foot (``cfrc_ext``: torque and force at the robot's CoM)
    moved to the floor plane z = 0; the hands' forces by ``eq_sum`` (2, 3, ``ne``) of the
    equality rows' forces if their ids are ``eq_ids`` (by BLAS as numpy's product); m, s,
    rad, N."""
    out = np.zeros(_MEASURE_LEN)
    if ne == eq_ids.shape[0] and (efc_id[:ne] == eq_ids).all():
        for i in range(2):
            out[_HANDS_AT + 3 * i:_HANDS_AT + 3 * i + 3] = np.dot(eq_sum[i], efc_force[:ne])
        out[_HANDS_OK_AT] = 1.0
    force = np.empty(4)
    moment = np.empty((4, 2))
    for s in range(4):
        t0, t1, f0, f1, f2 = (cfrc_ext[idx[s], 0], cfrc_ext[idx[s], 1], cfrc_ext[idx[s], 3],
                              cfrc_ext[idx[s], 4], cfrc_ext[idx[s], 5])
        root = idx[4 + s]
        p0, p1, p2 = subtree_com[root, 0], subtree_com[root, 1], subtree_com[root, 2]
        fz = f2 if f2 > 0.0 or f2 != f2 else 0.0          # as np.maximum(f_z, 0), NaN kept
        force[s] = fz
        if not fz <= 0.0:
            moment[s, 0], moment[s, 1] = p0 * f2 - t1 - p2 * f0, p1 * f2 + t0 - p2 * f1
        else:
            moment[s, 0], moment[s, 1] = 0.0, 0.0
    for i in range(2):
        _robot_pass(out, i, force, moment, xpos, xmat, cvel, site_xpos, site_xmat, subtree_com,
                    subtree_linvel, idx)
    table = idx[14]
    for r in range(3):
        for c in range(3):
            out[_FRAMES_AT + 32 + 4 * r + c] = xmat[table, 3 * r + c]
        out[_FRAMES_AT + 32 + 4 * r + 3] = xpos[table, r]
    out[_FRAMES_AT + 47] = 1.0
    for i in range(2):
        for j in range(25):
            q = qpos[idx[15 + 25 * i + j]]
            out[_Q_AT + 25 * i + j] = q
            out[_ENC_AT + 25 * i + j] = np.rint(q / ENCODER_COUNT_RAD) * ENCODER_COUNT_RAD
    out[_HYPOT_AT] = out[_COM_AT + 3] - out[_COM_AT]
    out[_HYPOT_AT + 1] = out[_COM_AT + 4] - out[_COM_AT + 1]
    return out


@nb.njit(cache=True, nogil=True)
def _robot_pass(out: np.ndarray, i: int, force: np.ndarray, moment: np.ndarray,
                xpos: np.ndarray, xmat: np.ndarray, cvel: np.ndarray, site_xpos: np.ndarray,
                site_xmat: np.ndarray, subtree_com: np.ndarray, subtree_linvel: np.ndarray,
                idx: np.ndarray) -> None:
    """Robot ``i``'s part of :func:`_measure_pass`: its 17 values, torso frame, gyro (the
    torso's angular velocity in its frame, rad/s, by BLAS as numpy's product), CoM and the
    angles' arguments."""
    v = 17 * i
    fl, fr = force[2 * i], force[2 * i + 1]
    out[v], out[v + 1] = fl, fr
    for k, f in enumerate((fl, fr)):
        if f >= MIN_FOOT_FORCE_N:
            out[v + 2 + 2 * k] = moment[2 * i + k, 0] / f
            out[v + 3 + 2 * k] = moment[2 * i + k, 1] / f
        else:
            out[v + 2 + 2 * k] = out[v + 3 + 2 * k] = np.nan
    total = fl + fr
    if total > 0.0:
        out[v + 6] = (moment[2 * i, 0] + moment[2 * i + 1, 0]) / total
        out[v + 7] = (moment[2 * i, 1] + moment[2 * i + 1, 1]) / total
    else:
        out[v + 6] = out[v + 7] = np.nan
    for k in range(2):
        site = idx[10 + 2 * i + k]
        out[v + 11 + 3 * k], out[v + 12 + 3 * k] = site_xpos[site, 0], site_xpos[site, 1]
        out[_ATAN_AT + 4 + 2 * i + k] = site_xmat[site, 3]
        out[_ATAN_AT + 12 + 2 * i + k] = site_xmat[site, 0]
    b = idx[8 + i]
    rot = xmat[b].reshape(3, 3)
    f = _FRAMES_AT + 16 * i
    for r in range(3):
        for c in range(3):
            out[f + 4 * r + c] = rot[r, c]
        out[f + 4 * r + 3] = xpos[b, r]
        out[_COM_AT + 3 * i + r] = subtree_com[b, r]
        out[_VEL_AT + 3 * i + r] = subtree_linvel[b, r]
    out[f + 15] = 1.0
    out[_GYRO_AT + 3 * i:_GYRO_AT + 3 * i + 3] = np.dot(rot.T, cvel[b, :3])
    out[_ATAN_AT + i], out[_ATAN_AT + 8 + i] = rot[2, 1], rot[2, 2]            # roll
    out[_ATAN_AT + 2 + i], out[_ATAN_AT + 10 + i] = rot[1, 0], rot[0, 0]       # yaw
    out[_ATAN_AT + 16 + i] = min(max(-rot[2, 0], -1.0), 1.0)                   # pitch
    out[_ATAN_AT + 18 + i] = min(max(rot[2, 2], -1.0), 1.0)                    # tilt


@nb.njit(cache=True, nogil=True)
def _targets_pass(q: np.ndarray, k: np.ndarray, k_set: np.ndarray, prev_q: np.ndarray,
                  prev_v: np.ndarray, dt: float, prev_dt: float, slope_from: int, timed: bool,
                  rows: np.ndarray, a: np.ndarray, qfrc_bias: np.ndarray, ctrl: np.ndarray,
                  idx: np.ndarray, ramp_q: np.ndarray,
                  ramp_v: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:meth:`PhysicsPair.set_targets` for one robot: the targets ``q`` (25,) clamped to the
    limits (rad), their slope since ``prev_q`` over ``dt`` (``slope_from`` 0: none, 1: first
    order, 2: and carried forward by its change since ``prev_v`` over ``prev_dt``; rad/s), the
    servos' position and feedforward actuators written into ``ctrl`` (the products by BLAS as
    numpy's), the ramp's start ``ramp_q`` and velocity ``ramp_v`` (``timed``) in place.
    ``rows``: the limits, −v_max, v_max, k_v; ``idx``: the actuators, feedforwards, arm joints
    and dofs. Returns the clamped targets, the slope and −1 (nothing written) if ``q`` or the
    stiffnesses ``k`` are not all finite, else 1 if ``k`` differs from ``k_set``, 0 if not."""
    status = 0
    for j in range(25):
        if not (np.isfinite(q[j]) and np.isfinite(k[j])):
            return q, q, -1
        if k[j] != k_set[j]:
            status = 1
    qc = np.empty(25)
    slope = np.zeros(25)
    ahead = np.zeros(25)
    velocity = np.empty(25)
    w = dt / (dt + prev_dt) if slope_from == 2 else 0.0
    for j in range(25):
        x = q[j]
        x = rows[0, j] if x < rows[0, j] else x
        qc[j] = rows[1, j] if x > rows[1, j] else x
        if slope_from > 0:
            slope[j] = ahead[j] = (qc[j] - prev_q[j]) / dt
            if slope_from == 2:
                ahead[j] = slope[j] + (slope[j] - prev_v[j]) * w
        velocity[j] = _clamp(slope[j], rows[2, j], rows[3, j])
        ramp_q[j] = qc[j]
        if timed:
            ramp_v[j] = _clamp(ahead[j], rows[2, j], rows[3, j])
    hold = np.zeros(25)
    for k in range(10):
        hold[idx[50 + k]] = qfrc_bias[idx[60 + k]]
    pos, vel, grav = np.dot(a, qc), np.dot(a, velocity), np.dot(a, hold)
    for j in range(25):
        ctrl[idx[j]] = pos[j]
        ctrl[idx[25 + j]] = rows[4, j] * vel[j] + grav[j]
    return qc, slope, status


@nb.njit(cache=True, nogil=True)
def _clamp(x: float, lo: float, hi: float) -> float:
    """``np.minimum(np.maximum(x, lo), hi)`` of finite floats."""
    x = lo if x < lo else x
    return hi if x > hi else x


@nb.njit(cache=True, nogil=True)
def _ramp_pass(t_s: float, h: float, n: int, ramp_q: np.ndarray, ramp_v: np.ndarray,
               ramp_t: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, 2, 25) the servos' position targets at the next ``n`` MuJoCo steps of ``h`` s from
    ``t_s``: q*_k + v_k (t − t_k) within the limits (rad; each robot's from its ``ramp_t``)."""
    q = np.empty((n, 2, 25))
    for j in range(n):
        offset = h * j
        for r in range(2):
            tau = t_s + offset - ramp_t[r]
            for i in range(25):
                q[j, r, i] = _clamp(ramp_q[r, i] + ramp_v[r, i] * tau, lo[r, i], hi[r, i])
    return q


def warm_up() -> None:
    """Compile (or load from numba's cache) the pair's kernels for the arrays MuJoCo and the
    robot sides pass them (float64, C order; ``robots.warm_up``)."""
    z = np.zeros
    idx = np.zeros(65, dtype=np.int64)
    ids = np.zeros(1, dtype=np.int32)
    _measure_pass(z((1, 6)), z((1, 3)), z((1, 3)), z((1, 3)), z((1, 9)), z((1, 6)), z((1, 3)),
                  z((1, 9)), z(1), idx, ids, z(1), 1, ids, z((2, 3, 1)))
    rows, a = z((5, 25)), np.eye(25)
    _targets_pass(z(25), z(25), z(25), z(25), z(25), 1.0, 1.0, 2, True, rows, a, z(70), z(100),
                  np.zeros(70, dtype=np.int64), z(25), z(25))
    _ramp_pass(0.0, 0.001, 2, z((2, 25)), z((2, 25)), z(2), z((2, 25)), z((2, 25)))
    _support_pass(np.full(2, 2.0 * MIN_FOOT_FORCE_N), z((2, 3)), z(2))


@nb.njit(cache=True, nogil=True)
def _support_pass(force: np.ndarray, sole_pose: np.ndarray,
                  zmp: np.ndarray) -> tuple[np.ndarray, float]:
    """:attr:`RobotPhysics.support_polygon_m` ((k, 2) m, CCW) of the soles' normal forces
    ``force`` (2,) N and poses (2, 3: x, y m, yaw rad), and the margin of ``zmp`` (2,) in it
    (m, > 0 inside; −inf without a polygon); each sole's corners by BLAS as numpy's product."""
    on = [s for s in range(2) if force[s] >= MIN_FOOT_FORCE_N]
    if len(on) == 0:
        return np.empty((0, 2)), -np.inf
    corners = np.empty((4 * len(on), 2))
    for k, s in enumerate(on):
        c, sn = math.cos(sole_pose[s, 2]), math.sin(sole_pose[s, 2])
        rot = np.array([[c, sn], [-sn, c]])
        corners[4 * k:4 * k + 4] = np.dot(_SOLE_LOCAL[s], rot) + sole_pose[s, :2]
    return hull_margin(corners, zmp[0], zmp[1])
