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

import functools
import math
import operator
from dataclasses import dataclass

import mujoco
import numpy as np

from controller.frozen import frozen_from
from robots.physics.arms import yield_arm
from robots.physics.model import PairModel, PhysicsParams, build
from robots.physics.pair_kernels import (
    ACOS_AT,
    ANGLE_SLOTS,
    ASIN_AT,
    ATAN_X_AT,
    ATAN_Y_AT,
    HANDS_AT,
    HANDS_OK_AT,
    HYPOT_AT,
    ROBOT_FIELDS,
    TABLE_AT,
    TORSO_Z_AT,
    measure_pass,
    support_pass,
    targets_pass,
)

SIDE_NAMES = ("left", "right")
FALL_HEIGHT_M = 0.20            # standing, the torso origin is ≈ 0.31 m above the floor
FALL_TILT_RAD = 0.5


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
        poly, margin = support_pass(self.foot_force_n, self.sole_pose, self.zmp_m)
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
        self._eq_key = b""                   # the equality rows _eq_sum was made for
        self._eq_ids = np.zeros(0, dtype=np.int32)        # … as an array (measure_pass's)
        self._eq_sum = np.zeros((2, 3, 0))
        self._sole_sites = pm.sole_site.ravel()
        self._angles = np.empty(10)              # _measure's arctan2 (8) and arcsin (2) results
        self._atan_out, self._asin_out = self._angles[:8], self._angles[8:]
        measure_idx = np.concatenate((self._ankles, self._ankle_roots, pm.root_body,
                                      self._sole_sites, [pm.table_body],
                                      pm.qpos_adr.ravel())).astype(np.int64)
        d = self.data                  # measure_pass's arrays of fixed size (MjData's own memory)
        self._measured = (d.cfrc_ext, d.subtree_com, d.subtree_linvel, d.xpos, d.xmat, d.cvel,
                          d.site_xpos, d.site_xmat, d.qpos, measure_idx)
        # per robot: the limits, −v_max, v_max, k_v (5, 25); the actuators, feedforwards, arm
        # joints, their dofs and the servos' activations (25 + 25 + 10 + 10 + 25)
        self._servo_rows = np.stack([np.stack([self._q_lo[i], self._q_hi[i], self._neg_vel_max,
                                               pm.vel_max, self._kv[i]]) for i in (0, 1)])
        self._servo_idx = np.stack([np.concatenate((pm.act[i], pm.ff_act[i], self._arm_joints,
                                                    self._arm_dof[i], pm.act_adr[i]))
                                    for i in (0, 1)]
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
            d.act[pm.act_adr[i]] = pm.servo_map[i] @ np.clip(pm.pose.joints_rad[i],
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
        # per robot: the arrays targets_pass takes after the targets' own (the limits, the
        # servo map, MuJoCo's bias forces, controls, the indices and activations)
        self._servo_args = [(self._servo_rows[i], pm.servo_map[i], d.qfrc_bias, d.ctrl,
                             self._servo_idx[i], d.act) for i in (0, 1)]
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
        q, slope, status = targets_pass(
            q, k, self._stiffness[robot], self._prev_or_q(prev_q, q), prev_v, dt, prev_dt,
            slope_from, self.timed_targets, *self._servo_args[robot])
        if status < 0:
            raise ValueError("need 25 finite joint targets and stiffnesses")
        self._last_target[robot] = (q, t, slope, dt)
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
        step (1/120 s at 1/540 s: 4 and 5 steps in turn), in one call. With
        ``timed_targets`` each servo's position target moves on between two targets along their
        velocity, q*(t) = q*_k + v_k (t − t_k), in MuJoCo's own steps (the target is the servo's
        activation, v_k its rate; a joint's within its limits), as the NAO's DCM interpolates
        timed commands; the robot side's cycle may then be many MuJoCo steps long."""
        if not (math.isfinite(dt_s) and 0.0 < dt_s <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s; got {dt_s!r}")
        h = self.model.opt.timestep
        self._t_asked_s += dt_s
        n = max(1, int(round((self._t_asked_s - self.t_s) / h)))
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.t_s += n * h
        self.tick += 1
        self._snap = self._measure()

    def snapshot(self) -> PhysicsSnapshot:
        return self._snap

    state = snapshot          # the name ``robots.backends.sim.SimClock`` steps pairs by

    # --- measurements -------------------------------------------------------------------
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
        """Both robots at once: one compiled pass over MuJoCo's arrays (:func:`measure_pass`:
        the arithmetic, the products by BLAS as numpy's and Δ's hypot by libm's, as numpy's),
        the other transcendental functions on arrays (numpy's, to the last bit)."""
        m, d = self.model, self.data
        mujoco.mj_subtreeVel(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        buf = measure_pass(*self._measured, d.efc_id, d.efc_force, d.ne, self._eq_ids,
                           self._eq_sum)
        if not buf[HANDS_OK_AT]:                     # the equality rows changed
            buf[HANDS_AT:HANDS_OK_AT] = self._hand_forces().ravel()
        np.arctan2(buf[ATAN_Y_AT], buf[ATAN_X_AT], out=self._atan_out)
        np.arcsin(buf[ASIN_AT], out=self._asin_out)
        buf[ANGLE_SLOTS] = self._angles
        tilt1, tilt2 = np.arccos(buf[ACOS_AT]).tolist()
        fell1 = buf.item(TORSO_Z_AT[0]) < FALL_HEIGHT_M or tilt1 > FALL_TILT_RAD
        fell2 = buf.item(TORSO_Z_AT[1]) < FALL_HEIGHT_M or tilt2 > FALL_TILT_RAD
        if self.fell_at_s is None and (fell1 or fell2):
            self.fell_at_s = self.t_s
        return frozen_from(PhysicsSnapshot, {
            "t_s": self.t_s, "tick": self.tick,
            "robots": (_robot(buf, _ROBOT_VIEWS[0], fell1), _robot(buf, _ROBOT_VIEWS[1], fell2)),
            "table_in_world": buf[TABLE_AT].reshape(4, 4),
            "rel_disp_m": buf.item(HYPOT_AT) - self.distance_m,              # any heading
            "fell": self.fell_at_s is not None, "fell_at_s": self.fell_at_s})


def _robot(buf: np.ndarray, fields: operator.itemgetter, fallen: bool) -> RobotPhysics:
    """A robot's :class:`RobotPhysics` of :func:`measure_pass`'s buffer: views of its
    ``fields`` (an itemgetter of ``pair_kernels.ROBOT_FIELDS``), the frame and the soles' CoPs
    and poses reshaped."""
    q, enc, torso, rpy, gyro, com, com_vel, force, cop, sole, zmp, hand = fields(buf)
    return frozen_from(RobotPhysics, {
        "joint_pos_rad": q, "encoders_rad": enc, "torso_in_world": torso.reshape(4, 4),
        "rpy_rad": rpy, "gyro_rad_s": gyro, "com_m": com, "com_vel_m_s": com_vel,
        "foot_force_n": force, "foot_cop_m": cop.reshape(2, 2), "sole_pose": sole.reshape(2, 3),
        "zmp_m": zmp, "hand_force_n": hand, "fallen": fallen})


_ROBOT_VIEWS = tuple(operator.itemgetter(*fields) for fields in ROBOT_FIELDS)
