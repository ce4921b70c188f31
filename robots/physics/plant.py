"""The plants a scenario drives (a :class:`robots.physics.truth.Plant`, wire states in, wire
commands out, with its :class:`~robots.physics.truth.Truth`): the simulated pairs behind two
ordinary bridges (no transport) in lockstep — :class:`MujocoPlant` (the physics) and :class:`SimPlant` (the
kinematic simulator of `tandem sim`, ``robots.sim``), the same loop around either
(:class:`LockstepPlant`). The ideal coupled model is ``server.runs.plants.ModelPlant``.

Each ``step`` runs ``robot_cycles`` robot cycles: the pair advances by one cycle, then each
bridge runs one cycle on the plant's own clock (simulated seconds: a command's deadline, the
walker's swing timing), so a run is as fast as the computer allows and repeatable. The bridges
are the robots' real ones: safety state machine, watchdog, the ComWalker's whole-body IK
(physics) or the simulator's own IK. The physics' bridges cycle twice per period
(:data:`ROBOT_CYCLES`, 120 Hz) on timed targets (``PhysicsPair(timed_targets=True)``;
docs/physics.md).

Acceptance figures (:meth:`LockstepPlant.metrics`): ``fell`` (physics: a torso below 0.20 m
or tilted by more than 0.5 rad; kinematic: its monitors' ``would_have_fallen``; latched),
``zmp_inside_support_ratio`` (the fraction of robot-ticks whose ZMP is at least
:data:`ZMP_EDGE_M` inside the support polygon — physics: the contact ZMP; kinematic: eq. 2's
ZMP), ``max_abs_rel_disp_true_m`` (max |Δ| of the truth) and ``realtime_factor`` (simulated /
wall time of the steps; ``cpu_realtime_factor``: / the thread's CPU time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from controller.frozen import frozen_from
from robots.backends.base import Backend
from robots.backends.sim import SimBackend, SimClock
from robots.bridge import Bridge, BridgeConfig
from robots.physics.truth import Truth, rel_pose_err_m, replaced
from robots.wire import schemas

ZMP_EDGE_M = 0.001
RECEIPT_LEAD_S = 1e-6
ROBOT_CYCLES = 2          # physics: bridge cycles per plant period (120 Hz under a 60 Hz server)


class LockstepPlant:
    """Two bridges over ``pair`` (stepped by a :class:`SimClock`), in lockstep."""

    name = "lockstep"
    physics = False

    def __init__(self, pair, backend: Callable[[SimClock, int, Callable[[], float]], Backend],
                 period_s: float = 1.0 / 60.0, robot_cycles: int = ROBOT_CYCLES):
        """``backend(clock, robot, now)``: one robot's backend (``now``: the plant's clock);
        ``period_s``: the plant's (the server's) period; the bridges cycle ``robot_cycles``
        times per period."""
        if not (math.isfinite(period_s) and 0.001 <= period_s <= 0.1):
            raise ValueError(f"period_s must be in [0.001, 0.1] s; got {period_s!r}")
        if not (isinstance(robot_cycles, int) and 1 <= robot_cycles <= 20):
            raise ValueError(f"robot_cycles must be an integer in [1, 20]; got {robot_cycles!r}")
        self.pair = pair
        self.period_s = float(period_s)
        self.robot_cycles = robot_cycles
        self.clock = SimClock(pair, robot_cycles / period_s)
        self.clock.period_s = self.period_s / robot_cycles     # exact: cycles land on ticks
        self.t_s = 0.0
        self.backends = [backend(self.clock, r, self._now) for r in (1, 2)]
        self.bridges = [Bridge(b, BridgeConfig(robot=r), None, clock=self._now)
                        for r, b in zip((1, 2), self.backends)]
        self._receiving = False
        self._frames: list = [None, None]
        self._cycles = 0
        self._ticks = 0
        self._inside = self._counted = 0     # robot-ticks with the ZMP inside, and all
        self._max_rel = 0.0
        self._min_margins = np.full(2, math.inf)
        self._wall_s = 0.0
        self._cpu_s = 0.0
        self._cycle_bridges()             # first frame: DISCONNECTED → IDLE
        self._states = self._make_states()

    def _now(self) -> float:
        """The robot side's clock. A command is received :data:`RECEIPT_LEAD_S` before the
        tick it was sent at: the server's footstep times are on its tick grid, and a step whose
        lift-off falls exactly on a tick must reach the walker before that tick's command,
        which no longer lists it, replaces the plan (on real robots the two clocks' phases
        differ and such ties do not recur)."""
        return self.t_s - RECEIPT_LEAD_S if self._receiving else self.t_s

    def _cycle_bridges(self) -> None:
        for i, b in enumerate(self.bridges):
            b.step()
            self._frames[i] = b.last_frame

    # --- the plant interface ------------------------------------------------------------
    def command(self, robot: int, cmd: schemas.RobotCommand) -> None:
        """Hand ``cmd`` to robot ``robot``'s (1 or 2) bridge, as Zenoh would."""
        if robot not in (1, 2) or cmd.robot != robot:
            raise ValueError(f"command for robot {cmd.robot} given to robot {robot!r}")
        self._receiving = True
        try:
            self.bridges[robot - 1].submit(cmd)
        finally:
            self._receiving = False

    def step(self) -> None:
        """One period: ``robot_cycles`` times the pair, then each bridge's cycle."""
        w0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(self.robot_cycles):
            self.clock.step_once()
            self._cycles += 1
            self.t_s = self._cycles * self.clock.period_s      # exact, not accumulated
            self._cycle_bridges()
        self._wall_s += time.perf_counter() - w0
        self._cpu_s += time.thread_time() - c0
        self._account(self._truth())
        self._states = self._make_states()

    def _make_states(self) -> tuple[schemas.RobotState, schemas.RobotState]:
        (b1, b2), (f1, f2) = self.bridges, self._frames
        return b1.make_state(f1), b2.make_state(f2)

    def states(self) -> tuple[schemas.RobotState, schemas.RobotState]:
        """Each robot's RobotState as its bridge published it at the end of the last step
        (one state per robot cycle published, as on the wire)."""
        return self._states

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        """Robot ``robot`` (1 or 2) slips by (``dx_m``, ``dy_m``) in the world (§8.1.2)."""
        if robot not in (1, 2):
            raise ValueError(f"robot must be 1 or 2; got {robot!r}")
        with self.clock.lock:
            self.pair.slip(robot - 1, dx_m, dy_m)
            self.clock.snapshot = self.pair.state()

    def truth(self) -> Truth:
        """What only the simulation knows, now (:class:`Truth`)."""
        tr = self._truth()
        b1, b2 = self.bridges
        return replaced(tr, rel_pose_err_m=self._rel_pose_err(),
                         ik_failures=tr.ik_failures + b1.ik_failures + b2.ik_failures,
                         **self._truth_extra())

    def _truth_extra(self) -> dict:
        """The fields :meth:`truth` adds to :meth:`_truth`'s besides the relative pose error
        and the bridges' IK failures (one copy of the truth made, not one per plant class)."""
        return {}

    def _rel_pose_err(self) -> float:
        """Eq. 21–22 from the encoders against the true torsos (m; nan if not known)."""
        return float("nan")

    def metrics(self) -> dict:
        """The run's acceptance figures so far (see the module docstring)."""
        sim_s = self._ticks * self.period_s
        return {"plant": self.name, "fell": self._truth().fell,
                "zmp_inside_support_ratio": self._inside / self._counted if self._counted
                else float("nan"),
                "max_abs_rel_disp_true_m": self._max_rel,
                "min_zmp_margin_m": float(self._min_margins.min()),
                "realtime_factor": sim_s / self._wall_s if self._wall_s > 0 else float("nan"),
                "cpu_realtime_factor": sim_s / self._cpu_s if self._cpu_s > 0 else float("nan"),
                "sim_s": sim_s, "wall_s": self._wall_s, "cpu_s": self._cpu_s,
                "ik_failures": sum(b.ik_failures for b in self.bridges),
                "safety": [str(b.state) for b in self.bridges]}

    def _truth(self) -> Truth:
        """The truth without what the bridges and the encoders add (:meth:`truth`)."""
        raise NotImplementedError

    def _account(self, truth: Truth) -> None:
        self._ticks += 1
        self._max_rel = max(self._max_rel, abs(truth.rel_disp_m))
        self._counted += 2
        m1, m2 = truth.zmp_margins_m.tolist()
        self._inside += (m1 >= ZMP_EDGE_M) + (m2 >= ZMP_EDGE_M)
        self._min_margins = np.minimum(self._min_margins, truth.zmp_margins_m)


class MujocoPlant(LockstepPlant):
    """Two NAOs and the table in MuJoCo (``robots.physics``) behind two bridges."""

    name = "mujoco"
    physics = True

    def __init__(self, params=None, period_s: float = 1.0 / 60.0,
                 robot_cycles: int = ROBOT_CYCLES):
        """``params``: the :class:`~robots.physics.model.PhysicsParams` (default: the NAO
        pair's); ``period_s``, ``robot_cycles``: as :class:`LockstepPlant`'s."""
        from robots.backends.mujoco import MujocoBackend
        from robots.physics.model import PhysicsParams
        from robots.physics.pair import PhysicsPair
        from robots.sim_estimation import RelativePoseEstimator
        self.params = params or PhysicsParams()
        self._truth_of = None
        self._rel_est_key = b""                  # the encoders _rel_est_m is of
        self._rel_est_m = [0.0, 0.0, 0.0]
        super().__init__(PhysicsPair(self.params, timed_targets=True), MujocoBackend, period_s,
                         robot_cycles)
        pair = self.params.pair
        self._estimator = RelativePoseEstimator(pair.object_length_m, pair.object_width_m,
                                                pair.object_length_m)

    def _rel_pose_err(self) -> float:
        """Eq. 21–22 from the encoders against the true torsos (m); the estimate made again only
        when the encoders changed."""
        s = self.pair.state()
        e1, e2 = s.robots[0].encoders_rad, s.robots[1].encoders_rad
        key = e1.tobytes() + e2.tobytes()
        if key != self._rel_est_key:
            self._rel_est_key = key
            self._rel_est_m = self._estimator.estimate(e1, e2).t_r1_r2[:3, 3].tolist()
        return rel_pose_err_m(self._rel_est_m, s.robots[0].torso_in_world,
                              s.robots[1].torso_in_world)

    def _truth_extra(self) -> dict:
        """The margins' minima: the run's so far."""
        return {"min_zmp_margins_m": self._min_margins.copy()}

    def _truth(self) -> Truth:
        """The snapshot's truth, made once per snapshot; its ``min_zmp_margins_m`` the margins'
        minima before the snapshot's step was counted (:meth:`truth` gives the run's)."""
        s = self.pair.state()
        if self._truth_of is not s:
            r1, r2 = s.robots
            self._truth_of, self._truth_now = s, frozen_from(Truth, {
                "t_s": s.t_s, "com_m": np.array((r1.com_m[:2], r2.com_m[:2])),
                "rel_disp_m": s.rel_disp_m, "zmp_m": np.array((r1.zmp_m, r2.zmp_m)),
                "zmp_margins_m": np.array((r1.zmp_margin_m, r2.zmp_margin_m)),
                "min_zmp_margins_m": self._min_margins,     # replaced, never changed in place
                "robots_fell": (s.fell, s.fell), "fell": s.fell, "rel_pose_err_m": math.nan,
                "arm_limit_ticks": 0, "load_mass_kg": self.params.pair.load_mass_kg,
                "ik_failures": 0, "commands_dropped": 0, "object_in_world": s.table_in_world,
                "feet_m_rad": [[tuple(p) for p in r1.sole_pose.tolist()],
                               [tuple(p) for p in r2.sole_pose.tolist()]],
                "torsos_in_world": np.array((r1.torso_in_world, r2.torso_in_world))})
        return self._truth_now

    @property
    def fell_at_s(self) -> float | None:
        return self.pair.state().fell_at_s


class SimPlant(LockstepPlant):
    """The kinematic simulator of `tandem sim` (``robots.sim.SimPair``) behind two bridges."""

    name = "sim"

    def __init__(self, pair_params, step_error_m: tuple[float, float] = (0.0, 0.0),
                 period_s: float = 1.0 / 60.0, initial_zmp_m: np.ndarray | None = None,
                 step_width_m: float | None = None, ik_every_ticks: int = 2):
        """Args:
            pair_params: the pair (``controller.model.PairParams``: masses, sizes, stiffness).
            step_error_m: each robot's landing error along its step (m).
            period_s: the plant's (the server's) period (s).
            initial_zmp_m: each robot's ZMP at the start ((2, 2) m; None: standing).
            step_width_m: the feet's lateral distance (m; None: the simulator's).
            ik_every_ticks: the simulator's whole-body IK runs every this many ticks.
        """
        from robots.sim import DisturbanceParams, SimPair, SimParams
        from robots.sim_estimation import RelativePoseEstimator
        params = SimParams(pair=pair_params, ik_every_ticks=ik_every_ticks, period_s=period_s,
                           disturbances=DisturbanceParams(step_error_m=step_error_m))
        if step_width_m is not None:
            params = params.replace(step_width_m=step_width_m)
        self.params = params
        self.sim = SimPair(params, initial_zmp_m=initial_zmp_m)
        self._truth_of = None             # the snapshot _truth_now is of (_truth)
        super().__init__(self.sim, lambda clock, robot, now: SimBackend(clock, robot),
                         period_s, robot_cycles=1)
        self._estimator = RelativePoseEstimator(pair_params.object_length_m,
                                                pair_params.object_width_m, params.grip_span_m)
        self._rel_err_key: tuple[bytes, ...] | None = None   # _rel_pose_err's inputs, last
        self._rel_err_m = math.nan
        self.step()                       # the simulator's first tick, as `tandem sim`'s

    def _rel_pose_err(self) -> float:
        """Eq. 21–22 from the encoders against the true torsos (m), computed again only when
        the encoders or the torsos changed (the simulator's IK runs every ``ik_every_ticks``)."""
        r1, r2 = self.clock.snapshot.robots
        q1, q2, t1, t2 = (r1.joint_angles_meas_rad, r2.joint_angles_meas_rad, r1.torso_in_world,
                          r2.torso_in_world)
        key = (q1.tobytes(), q2.tobytes(), t1.tobytes(), t2.tobytes())
        if key != self._rel_err_key:
            est = self._estimator.estimate(q1, q2)
            self._rel_err_key = key
            self._rel_err_m = rel_pose_err_m(est.t_r1_r2[:3, 3].tolist(), t1, t2)
        return self._rel_err_m

    def _truth(self) -> Truth:
        snap = self.clock.snapshot
        if self._truth_of is not snap:               # once per snapshot
            self._truth_of, self._truth_now = snap, self._truth_of_snapshot(snap)
        return self._truth_now

    def _truth_of_snapshot(self, snap) -> Truth:
        """:meth:`_truth` of the simulator's snapshot ``snap`` (``robots.sim.SimSnapshot``)."""
        r1, r2 = snap.robots
        m1, m2 = r1.monitor, r2.monitor
        return frozen_from(Truth, {
            "t_s": snap.t_s, "com_m": np.array((r1.com_pos_m[:2], r2.com_pos_m[:2])),
            "rel_disp_m": float(snap.rel_disp_m[0]), "zmp_m": np.array((r1.zmp_true_m, r2.zmp_true_m)),
            "zmp_margins_m": np.array((float(m1.zmp_margin_m), float(m2.zmp_margin_m))),
            "min_zmp_margins_m": np.array((m1.min_zmp_margin_m, m2.min_zmp_margin_m)),
            "robots_fell": (bool(m1.would_have_fallen), bool(m2.would_have_fallen)),
            "fell": bool(snap.would_have_fallen), "rel_pose_err_m": math.nan,
            "arm_limit_ticks": m1.arm_limit_ticks + m2.arm_limit_ticks,
            "load_mass_kg": float(snap.load_mass_kg),
            # the simulator's own IK moves the joints; the bridges' walker IK counts too
            "ik_failures": r1.ik_failures + r2.ik_failures,
            "commands_dropped": r1.commands_dropped + r2.commands_dropped,
            "object_in_world": snap.object_in_world, "feet_m_rad": None, "torsos_in_world": None})

    def _truth_extra(self) -> dict:
        """The feet and the torsos (kept out of each step's accounting)."""
        rs = self.clock.snapshot.robots
        return {"feet_m_rad": [[(x, y, math.atan2(s, c)) for (c, _, _, x), (s, _, _, y), _, _
                                in r.feet_in_world.tolist()] for r in rs],
                "torsos_in_world": np.array((rs[0].torso_in_world, rs[1].torso_in_world))}
