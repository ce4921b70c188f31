"""Kinematic simulator of two NAOs carrying a rigid object (§5, §8): pure, deterministic, lockstep.

``SimPair.step(dt)`` advances both robots: CoM lag tracking and swing feet (``sim_body``), the
arms' springs and each robot's true ZMP from eq. 2 (``sim_physics``, in one compiled pass:
``sim_truth``), whole-body IK to 25 joint angles, the NAO's sensors (``sim_sensors``) and the
monitors (``sim_monitors``). No clock, no I/O, no transport: a real-time or networked front end
calls ``apply_command`` and ``step`` and reads ``state()``. World frame: robot 1 at the origin facing +x, robot 2 facing it (yaw π) at
x = span + h_1 − h_2 (the grip lines ``span_m`` apart, the hands h_i ahead of each CoM). The
simulator cannot fall; ``SimSnapshot.falls_simulated`` is False and the monitors report
``would_have_fallen`` instead.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from controller.footsteps import sole_center
from controller.frozen import frozen_from
from robots.ik import NaoIK
from robots.sim_body import SIDES, BodyCommand, RobotBody, validate_command
from robots.sim_monitors import MonitorState, update_monitor
from robots.sim_params import DisturbanceParams, SimParams
from robots.sim_physics import load_share_robot1, polygon_distance
from robots.sim_sensors import SensorModel, SensorParams
from robots.sim_truth import truth_pass
from robots.wire import schemas


@dataclass(frozen=True)
class RobotSnapshot:
    """One robot at one instant (world frame, SI units). Joint vectors: 25 in LoLA order."""

    joint_angles_rad: np.ndarray
    joint_angles_meas_rad: np.ndarray     # 12-bit encoders
    torso_in_world: np.ndarray            # (4, 4)
    com_pos_m: np.ndarray                 # (3,) the IK posture's CoM height in z
    com_vel_m_s: np.ndarray           # (2,)
    com_acc_m_s2: np.ndarray          # (2,)
    feet_in_world: np.ndarray             # (2, 4, 4) left, right sole
    feet_contact: tuple[bool, bool]
    zmp_true_m: np.ndarray                # (2,) eq. 2
    zmp_meas_m: np.ndarray                # (2,) from the FSRs
    fsr_cop_m: np.ndarray                 # (2, 2) per foot, nan in the air
    imu_rpy_rad: np.ndarray               # (3,)
    hand_force_true_n: np.ndarray         # (3,) x, y on the hands, z the downward load
    hand_force_est_n: np.ndarray          # (3,) force observer
    hand_disp_m: np.ndarray               # (2,) compliant hand displacement x, y
    carried_mass_kg: float
    support_polygon_m: np.ndarray         # (k, 2) CCW
    monitor: MonitorState
    ik_reachable: bool
    ik_failures: int
    ik_message: str | None
    world_offset_m: np.ndarray            # (2,) slips and landing errors so far (truth)
    commands_dropped: int


@dataclass(frozen=True)
class SimSnapshot:
    """The whole simulation: both robots, the object and the load."""

    t_s: float
    tick: int
    robots: tuple[RobotSnapshot, RobotSnapshot]
    object_in_world: np.ndarray           # (4, 4) table centre
    load_position_m: np.ndarray           # (3,) world
    load_mass_kg: float
    load_share_robot1: float
    spring_force_n: np.ndarray            # (2,) F on robot 1, x and y
    rel_disp_m: np.ndarray                # (2,) Δ = x_c2 − x_c1 − rest distance, and y
    would_have_fallen: bool
    falls_simulated: bool = False


class SimPair:
    """Two robots and the object, stepped in lockstep (``step``) by the caller."""

    def __init__(self, params: SimParams = SimParams(), ik: NaoIK | None = None,
                 initial_zmp_m: np.ndarray | None = None) -> None:
        """``initial_zmp_m`` (2, 2): where each robot's feet are centred (world, m); default
        its standing ZMP. The CoMs start at rest distance, springs unloaded."""
        self.params = params
        pair = params.pair
        self.period_s = params.period_s or pair.sample_period_s
        self.t_s = 0.0
        self.tick = 0
        self._ik = ik or NaoIK()
        self.load_mass_kg = pair.load_mass_kg if params.load_mass_kg is None else params.load_mass_kg
        self.load_x_on_table_m = params.load_x_on_table_m
        self._drop_rng = np.random.default_rng([params.disturbances.seed, 1])
        self._step_rng = np.random.default_rng([params.disturbances.seed, 2])
        self._queue: deque[tuple[int, int, BodyCommand]] = deque()
        self._drop_on_demand = [0, 0]
        self.dropped = [0, 0]
        self.sensors = [SensorModel(params.sensors, i) for i in (0, 1)]
        zmp0 = None if initial_zmp_m is None else np.asarray(initial_zmp_m, dtype=float)
        if zmp0 is not None and (zmp0.shape != (2, 2) or not np.all(np.isfinite(zmp0))):
            raise ValueError("initial_zmp_m must be a finite (2, 2) array")
        self.bodies = [self._make_body(i, None if zmp0 is None else zmp0[i]) for i in (0, 1)]
        self.monitors = [MonitorState(), MonitorState()]
        robots = pair.robots                 # the truth's per-robot constants (the pair is fixed)
        self._masses = np.array([r.mass_kg for r in robots], dtype=float)
        self._z_c = np.array([r.com_height_m for r in robots], dtype=float)
        self._k = np.array([(r.stiffness_x_n_per_m, r.stiffness_y_n_per_m) for r in robots],
                           dtype=float)
        self._h_ref = np.array([(r.hand_ref_x_m, r.hand_ref_y_m) for r in robots], dtype=float)
        self.last_clamped = False            # the last command was clamped to its limits
        # the truth (world, SI), made by _update_truth now and after every step
        self.object_pos = np.zeros(3)
        self.object_yaw_rad = 0.0
        self.spring_force = np.zeros(2)      # N, per axis of the object's frame
        self.rel_disp = np.zeros(2)          # m, Δ per axis
        self.hand_disp = np.zeros((2, 2))    # m, each robot's hand displacement per axis
        self.zmp_true = np.zeros((2, 2))     # m, each robot's eq. 2 ZMP
        self.carried = np.zeros(2)           # kg, each robot's share of the load
        self.acc_object = 0.0                # m/s², the object's x acceleration (its frame)
        self._hands = np.zeros((2, 2, 3))    # each robot's two hand points (robot, 2, 3)
        self._meas: list = []                # the sensors' last measurements, per robot
        self._load_of: tuple | None = None   # what _load's share and masses were made of
        self._stacked_of: tuple | None = None   # what _stacked's arrays were made of
        self._update_truth(0.0)

    # --- construction -------------------------------------------------------------------
    def _make_body(self, i: int, zmp: np.ndarray | None) -> RobotBody:
        p, pair = self.params, self.params.pair
        com = np.array([0.0, 0.0]) if i == 0 else np.array([p.rest_distance_m, pair.distance_y_m])
        if zmp is None:
            m_i, r = self.load_mass_kg * self.share(i), pair.robots[i]
            zmp = com + m_i / (r.mass_kg + m_i) * np.array([r.hand_ref_x_m, r.hand_ref_y_m])
        yaw = 0.0 if i == 0 else math.pi
        half_w = 0.5 * p.step_width_m
        own = {"left": half_w, "right": -half_w} if i == 0 else {"left": -half_w, "right": half_w}
        mid = 0.5 * sum(sole_center(0.0, own[s], yaw, s) for s in SIDES)
        feet = {s: np.array([zmp[0] - mid[0], zmp[1] + own[s] - mid[1]]) for s in SIDES}
        return RobotBody(i, yaw, com, feet, lag_s=p.lag_s, com_height_m=p.ik_com_height_m,
                         step_height_m=p.step_height_m, ik=self._ik)

    def share(self, i: int) -> float:
        """Robot i's share of the load (lever rule on the load position, §5 note)."""
        s1 = load_share_robot1(self.load_x_on_table_m, self.params.grip_span_m)
        return s1 if i == 0 else 1.0 - s1

    # --- commands and disturbances ------------------------------------------------------
    def apply_command(self, robot: int, cmd: BodyCommand) -> bool:
        """Queue a command for ``robot`` (0 or 1): validated first (ValueError and no state
        change on bad input), then delivered after the latency, or dropped. True if queued."""
        if robot not in (0, 1):
            raise ValueError(f"robot must be 0 or 1; got {robot!r}")
        checked, clamped = validate_command(cmd, robot)
        self.last_clamped = clamped
        d = self.params.disturbances
        if self._drop_on_demand[robot] > 0 or (d.drop_probability > 0.0
                                               and self._drop_rng.random() < d.drop_probability):
            self._drop_on_demand[robot] = max(0, self._drop_on_demand[robot] - 1)
            self.dropped[robot] += 1
            return False
        self._queue.append((self.tick + d.latency_ticks, robot, checked))
        return True

    def drop_commands(self, robot: int, count: int) -> None:
        """Drop the next ``count`` commands to ``robot`` (on demand)."""
        self._drop_on_demand[robot] += int(count)

    def anchor_odometry(self, robot: int, com_xy_m) -> None:
        """Robot ``robot`` (0 or 1) re-anchors its odometry on a com walk's first CoM
        reference (x, y, m; :meth:`RobotBody.anchor`): the robot side's own act, so no latency
        or drop. ValueError (nothing changes) on a non-finite one or one over 1 m away."""
        c = np.asarray(com_xy_m, dtype=float)
        body = self.bodies[robot]
        if c.shape != (2,) or not np.all(np.isfinite(c)) or np.abs(c - body.com[0]).max() > 1.0:
            raise ValueError(f"anchor must be a finite (x, y) within 1 m; got {com_xy_m!r}")
        body.anchor(c)
        self._update_truth(0.0, advance=False)

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        """Instantaneous position offset of one robot: CoM and feet (§8.1.2); in the pair's
        frame with :func:`slip_in_world_m`."""
        d = np.array([dx_m, dy_m], dtype=float)
        if not np.all(np.isfinite(d)) or np.abs(d).max() > 1.0:
            raise ValueError(f"slip must be finite and under 1 m; got {d.tolist()}")
        self.bodies[robot].shift(d)
        self._update_truth(0.0, advance=False)

    def set_load(self, mass_kg: float, x_on_table_m: float = 0.0) -> None:
        if not (math.isfinite(mass_kg) and 0.0 <= mass_kg <= 100.0 and math.isfinite(x_on_table_m)):
            raise ValueError("load mass must be in [0, 100] kg and its position finite")
        self.load_mass_kg, self.load_x_on_table_m = float(mass_kg), float(x_on_table_m)

    def set_disturbances(self, disturbances: DisturbanceParams) -> None:
        self.params = self.params.replace(disturbances=disturbances)

    def set_sensor_params(self, sensors: SensorParams) -> None:
        self.params = self.params.replace(sensors=sensors)
        for s in self.sensors:
            s.params = sensors

    # --- stepping -----------------------------------------------------------------------
    def _landing_error(self, robot: int):
        d = self.params.disturbances

        def draw() -> float:
            e = d.step_error_m[robot]
            return e + (self._step_rng.normal(0.0, d.step_error_std_m)
                        if d.step_error_std_m > 0.0 else 0.0)
        return draw

    def step(self, dt_s: float | None = None) -> None:
        """Advance by ``dt_s`` (default: the controller period); read it with ``state()``."""
        dt = self.period_s if dt_s is None else float(dt_s)
        if not (math.isfinite(dt) and 0.0 < dt <= 1.0):
            raise ValueError(f"dt_s must be in (0, 1] s; got {dt_s!r}")
        while self._queue and self._queue[0][0] <= self.tick:
            _, robot, cmd = self._queue.popleft()
            self.bodies[robot].apply(cmd)
        for i, b in enumerate(self.bodies):
            b.advance(self.t_s, dt, self._landing_error(i))
        self.t_s += dt
        self.tick += 1
        self._update_truth(dt)

    def _load(self) -> tuple[float, np.ndarray]:
        """Robot 1's share of the load and both robots' carried masses (2,) kg, made again only
        when the load or the parameters are other objects (the array is never changed)."""
        kept = self._load_of
        if kept is None or kept[0] is not self.load_mass_kg \
                or kept[1] is not self.load_x_on_table_m or kept[2] is not self.params:
            s1 = self.share(0)                                 # share(1) is 1 − s1
            kept = self._load_of = (self.load_mass_kg, self.load_x_on_table_m, self.params, s1,
                                    np.array([self.load_mass_kg * s1,
                                              self.load_mass_kg * (1.0 - s1)]))
        return kept[3], kept[4]

    def _stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Both bodies' world offsets (2, 2) and hand offsets (2, 3), and the grip lines' rest
        distances (2,), made again only when a body's array (replaced, never changed in place)
        or the parameters are other objects."""
        b1, b2 = self.bodies
        kept = self._stacked_of
        if kept is None or kept[0] is not b1.offset_m or kept[1] is not b2.offset_m \
                or kept[2] is not b1.hand_offset_m or kept[3] is not b2.hand_offset_m \
                or kept[4] is not self.params:
            p = self.params
            kept = self._stacked_of = (b1.offset_m, b2.offset_m, b1.hand_offset_m,
                                       b2.hand_offset_m, p, np.array([b1.offset_m, b2.offset_m]),
                                       np.array([b1.hand_offset_m, b2.hand_offset_m]),
                                       np.array([p.grip_span_m, p.pair.distance_y_m]))
        return kept[5], kept[6], kept[7]

    def _update_truth(self, dt: float, advance: bool = True) -> None:
        p, pair = self.params, self.params.pair
        b1, b2 = self.bodies
        _, self.carried = self._load()
        offsets, hand_offsets, rest = self._stacked()
        (self.object_yaw_rad, self.spring_force, self.rel_disp, self.hand_disp, self.zmp_true,
         self.acc_object, self.object_pos, self._hands) = truth_pass(
            b1.com, b2.com, offsets, b1.yaw_rad, b2.yaw_rad, hand_offsets, self._h_ref, self._k,
            self._masses, self._z_c, self.carried, rest,
            p.monitors.arm_limit_m, p.rigid_stiffness_n_per_m, pair.gravity_m_s2,
            p.ik_com_height_m + p.hand_height_rel_com_m, 0.5 * pair.object_width_m)
        if not advance:
            return
        solve = (self.tick - 1) % p.ik_every_ticks == 0 or self.tick == 0
        d, zmp = self.hand_disp.tolist(), self.zmp_true.tolist()
        for i, b in enumerate(self.bodies):
            if solve:
                b.solve_ik(self._hands[i])
            poly = b.support_polygon()          # convex_hull's: C-contiguous floats
            margin = polygon_distance(poly, *zmp[i])[0] if len(poly) >= 3 else -float("inf")
            self.monitors[i] = update_monitor(self.monitors[i], p.monitors, margin,
                                              max(abs(d[i][0]), abs(d[i][1])), self.t_s, dt)
        self._measure()

    def _measure(self) -> None:
        g = self.params.pair.gravity_m_s2
        last, self._meas = self._meas, []
        (f_x, f_y), carried = self.spring_force.tolist(), self.carried.tolist()
        for i, b in enumerate(self.bodies):
            sign = 1.0 if i == 0 else -1.0
            f_true = np.array([-carried[i] * self.acc_object + sign * f_x, sign * f_y,
                               carried[i] * g])
            kept = last[i]["q"] if last and last[i]["q_of"] is b.q else None   # the same joints
            cop, zmp_meas, q, imu, f_est = self.sensors[i].measure(
                self.zmp_true[i], *b.contact_soles(), b.q, kept, b.yaw_rad, f_true)
            self._meas.append({"q": q, "q_of": b.q, "cop": cop, "zmp": zmp_meas, "imu": imu,
                               "f_true": f_true, "f_est": f_est})

    # --- output -------------------------------------------------------------------------
    def hand_targets(self, robot: int) -> np.ndarray:
        """(2, 3) world positions of the robot's left and right hands on the object now."""
        return self._hands[robot].copy()

    def odometry_com(self, robot: int) -> np.ndarray:
        """(3, 2) CoM position/velocity/acceleration the robot believes (its odometry frame,
        without slips and landing errors): what a NAO's walking engine reports."""
        return self.bodies[robot].com.copy()

    def true_torso(self, robot: int) -> np.ndarray:
        res = self.bodies[robot].ik_result
        return res.torso_in_world.copy() if res is not None else np.eye(4)

    def measured_joints(self, robot: int) -> np.ndarray:
        return self._meas[robot]["q"].copy()

    def force_estimate(self, robot: int) -> np.ndarray:
        return self._meas[robot]["f_est"].copy()

    def state(self) -> SimSnapshot:
        """A snapshot of everything the simulator knows, true and measured: copies of the
        bodies' state; the tick's measurements and truth arrays, made anew every tick and never
        changed in place, are shared (treat them as read-only)."""
        robots = []
        for i, b in enumerate(self.bodies):
            m, res = self._meas[i], b.ik_result
            (x, y), vel, acc = b.com.tolist()
            ox, oy = b.offset_m.tolist()            # com_world's position, as numpy adds it
            robots.append(frozen_from(RobotSnapshot, {
                "joint_angles_rad": b.q.copy(), "joint_angles_meas_rad": m["q"],
                "torso_in_world": res.torso_in_world.copy() if res is not None else np.eye(4),
                "com_pos_m": np.array([x + ox, y + oy, b.com_height_m]),
                "com_vel_m_s": np.array(vel), "com_acc_m_s2": np.array(acc),
                "feet_in_world": b.feet_in_world(),
                "feet_contact": (b.in_contact("left"), b.in_contact("right")),
                "zmp_true_m": self.zmp_true[i], "zmp_meas_m": m["zmp"], "fsr_cop_m": m["cop"],
                "imu_rpy_rad": m["imu"], "hand_force_true_n": m["f_true"],
                "hand_force_est_n": m["f_est"], "hand_disp_m": self.hand_disp[i],
                "carried_mass_kg": float(self.carried[i]),
                "support_polygon_m": b.support_polygon(), "monitor": self.monitors[i],
                "ik_reachable": bool(res.reachable) if res is not None else False,
                "ik_failures": b.ik_failures, "ik_message": b.ik_last_error,
                "world_offset_m": b.offset_m.copy(), "commands_dropped": self.dropped[i]}))
        c, s = math.cos(self.object_yaw_rad), math.sin(self.object_yaw_rad)
        ox, oy, oz = self.object_pos.tolist()
        obj = np.array((c, -s, 0.0, ox, s, c, 0.0, oy, 0.0, 0.0, 1.0, oz,
                        0.0, 0.0, 0.0, 1.0)).reshape(4, 4)
        lx = self.load_x_on_table_m                # the load along the table, as numpy adds it
        load = np.array([ox + lx * c, oy + lx * s, oz + lx * 0.0])
        return frozen_from(SimSnapshot, {
            "t_s": self.t_s, "tick": self.tick, "robots": (robots[0], robots[1]),
            "object_in_world": obj, "load_position_m": load, "load_mass_kg": self.load_mass_kg,
            "load_share_robot1": self._load()[0], "spring_force_n": self.spring_force.copy(),
            "rel_disp_m": self.rel_disp.copy(),
            "would_have_fallen": self.monitors[0].would_have_fallen
            or self.monitors[1].would_have_fallen, "falls_simulated": False})


def slip_in_world_m(value_m: float, direction: str, robot1_torso_in_world: np.ndarray
                    ) -> tuple[float, float]:
    """A slip of ``value_m`` (m) in the pair's frame as a world displacement (dx, dy), m:
    ``along`` the pair's axis (robot 1's heading, toward robot 2) or ``across`` it (to the
    left), robot 1's heading read off its torso pose (4, 4). ValueError on anything else."""
    if direction not in schemas.SLIP_DIRECTIONS:
        raise ValueError(f"slip direction must be one of {schemas.SLIP_DIRECTIONS}; "
                         f"got {direction!r}")
    t = np.asarray(robot1_torso_in_world, dtype=float)
    yaw = math.atan2(t[1, 0], t[0, 0]) + (0.5 * math.pi if direction == "across" else 0.0)
    if not (math.isfinite(value_m) and math.isfinite(yaw)):
        raise ValueError(f"slip must be finite; got {value_m!r} at heading {yaw!r}")
    return value_m * math.cos(yaw), value_m * math.sin(yaw)
