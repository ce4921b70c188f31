"""A simulated pair as a lockstep plant: two ordinary bridges (no transport) over a clocked
pair, wire commands in, wire states out — :class:`MujocoPlant` (the physics) and
:class:`KinematicPlant` (``robots.sim``), the same loop around either.

The interface of the unified scenario loop: ``period_s``, ``command(robot 1|2,
RobotCommand)``, ``step()``, ``states() -> (RobotState, RobotState)``, ``slip(robot 1|2,
dx_m)``, ``truth()`` and ``metrics()``. Each ``step`` runs ``robot_cycles`` robot cycles: the
pair advances by one cycle, then each bridge runs one cycle on the plant's own clock
(simulated seconds: a command's deadline, the walker's swing timing), so a run is as fast as
the computer allows and repeatable. The bridges are the robots' real ones: safety state
machine, watchdog, the ComWalker's whole-body IK (physics) or the simulator's own IK. The
physics' bridges cycle twice per period (:data:`ROBOT_CYCLES`, 120 Hz) on timed targets:
each servo's target moves on between two cycles along the targets' velocity
(``PhysicsPair(timed_targets=True)``), within stated tolerances of 180 Hz bridges at two
thirds of their cost (docs/performance.md; once per period, 60 Hz, the goal suite's in-place
half turns need one more correction and miss their time budget).

Acceptance figures (:meth:`LockstepPlant.metrics`): ``fell`` (physics: a torso below 0.20 m
or tilted by more than 0.5 rad; kinematic: its monitors' ``would_have_fallen``; latched),
``zmp_inside_support_ratio`` (the fraction of robot-ticks whose ZMP is at least
:data:`ZMP_EDGE_M` inside the support polygon — physics: the contact ZMP, which cannot leave
the polygon, so on its edge means the sole is rotating about it; kinematic: eq. 2's ZMP),
``max_abs_rel_disp_true_m`` (max |x_c2 − x_c1 − L| of the true CoMs) and ``realtime_factor``
(simulated / wall time of the steps; ``cpu_realtime_factor``: / the thread's CPU time, what a
machine shared with other jobs would give alone).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robots.backends.base import Backend
from robots.backends.mujoco import MujocoBackend
from robots.backends.sim import SimBackend, SimClock
from robots.bridge import Bridge, BridgeConfig
from robots.physics.model import PhysicsParams
from robots.physics.pair import PhysicsPair
from robots.wire import schemas

ZMP_EDGE_M = 0.001
RECEIPT_LEAD_S = 1e-6
ROBOT_CYCLES = 2          # physics: bridge cycles per plant period (120 Hz under a 60 Hz server)


@dataclass(frozen=True)
class Truth:
    """What only the simulation knows, at one instant (world frame, SI units)."""
    t_s: float
    com_m: np.ndarray            # (2, 2) robots' CoM x, y
    rel_disp_m: float            # Δ = x_c2 − x_c1 − L
    zmp_m: np.ndarray            # (2, 2)
    zmp_margin_m: np.ndarray     # (2,) signed distance to the support polygon (> 0 inside)
    fell: bool

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "com_m": self.com_m.tolist(),
                "rel_disp_true_m": self.rel_disp_m, "zmp_m": self.zmp_m.tolist(),
                "zmp_margin_m": self.zmp_margin_m.tolist(), "fell": self.fell}


class LockstepPlant:
    """Two bridges over ``pair`` (stepped by a :class:`SimClock`), in lockstep."""

    name = "lockstep"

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
        self._inside = 0
        self._counted = 0
        self._max_rel = 0.0
        self._min_margin = math.inf
        self._wall_s = 0.0
        self._cpu_s = 0.0
        self._cycle_bridges()             # first frame: DISCONNECTED → IDLE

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

    def states(self) -> tuple[schemas.RobotState, schemas.RobotState]:
        """Each robot's RobotState as its bridge would publish it now."""
        out = [b.make_state(f) for b, f in zip(self.bridges, self._frames)]
        return out[0], out[1]

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        """Robot ``robot`` (1 or 2) slips by (``dx_m``, ``dy_m``) in the world (§8.1.2)."""
        if robot not in (1, 2):
            raise ValueError(f"robot must be 1 or 2; got {robot!r}")
        with self.clock.lock:
            self.pair.slip(robot - 1, dx_m, dy_m)
            self.clock.snapshot = self.pair.state()

    def truth(self) -> dict:
        """What only the simulation knows, now: :class:`Truth` as a dict, plus the keys of
        ``server.runs.pair_run``'s plants (``rel_disp_m``, ``zmp_margin_m``, ``min_zmp_margin_m``,
        ``would_have_fallen``, ``rel_pose_err_m``, …)."""
        tr = self._truth()
        out = tr.as_dict()
        out.update({
            "rel_disp_m": tr.rel_disp_m, "rel_pose_err_m": self._rel_pose_err(),
            "zmp_margin_m": float(tr.zmp_margin_m.min()),
            "min_zmp_margin_m": self._min_margin, "arm_limit_ticks": 0,
            "would_have_fallen": tr.fell, "load_mass_kg": self._load_mass_kg,
            "ik_failures": sum(b.ik_failures for b in self.bridges), "commands_dropped": 0,
            "com_m": tr.com_m, "zmp_m": tr.zmp_m,
            "robots": [(float(m), tr.fell) for m in tr.zmp_margin_m]})
        return out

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
                "min_zmp_margin_m": self._min_margin,
                "realtime_factor": sim_s / self._wall_s if self._wall_s > 0 else float("nan"),
                "cpu_realtime_factor": sim_s / self._cpu_s if self._cpu_s > 0 else float("nan"),
                "sim_s": sim_s, "wall_s": self._wall_s, "cpu_s": self._cpu_s,
                "ik_failures": sum(b.ik_failures for b in self.bridges),
                "safety": [str(b.state) for b in self.bridges]}

    def _truth(self) -> Truth:
        raise NotImplementedError

    def _account(self, truth: Truth) -> None:
        self._ticks += 1
        self._max_rel = max(self._max_rel, abs(truth.rel_disp_m))
        self._counted += 2
        self._inside += int(np.sum(truth.zmp_margin_m >= ZMP_EDGE_M))
        self._min_margin = min(self._min_margin, float(truth.zmp_margin_m.min()))


class MujocoPlant(LockstepPlant):
    """Two NAOs and the table in MuJoCo (``robots.physics``) behind two bridges."""

    name = "mujoco"

    def __init__(self, params: PhysicsParams | None = None, period_s: float = 1.0 / 60.0,
                 robot_cycles: int = ROBOT_CYCLES):
        self.params = params or PhysicsParams()
        self._load_mass_kg = self.params.pair.load_mass_kg
        self._truth_of = None
        super().__init__(PhysicsPair(self.params, timed_targets=True), MujocoBackend, period_s,
                         robot_cycles)
        from robots.sim_estimation import RelativePoseEstimator
        pair = self.params.pair
        self._estimator = RelativePoseEstimator(pair.object_length_m, pair.object_width_m,
                                                pair.object_length_m)

    @classmethod
    def for_setup(cls, setup, step_error_m: tuple[float, float] = (0.0, 0.0)) -> "MujocoPlant":
        """``server.runs.pair_run``'s plant constructor: the physics of ``setup.pair``. Landing
        errors are the kinematic simulator's disturbance (ValueError unless zero)."""
        if any(step_error_m):
            raise ValueError("the physics has no imposed landing errors (its feet land where "
                             "they land)")
        return cls(PhysicsParams(pair=setup.pair), period_s=setup.pair.sample_period_s)

    def _rel_pose_err(self) -> float:
        s = self.pair.state()
        est = self._estimator.estimate(s.robots[0].encoders_rad, s.robots[1].encoders_rad)
        t1, t2 = (r.torso_in_world for r in s.robots)
        true_12 = t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3])
        return float(np.linalg.norm(est.t_r1_r2[:3, 3] - true_12))

    def _truth(self) -> Truth:
        s = self.pair.state()
        if self._truth_of is not s:                  # once per snapshot
            self._truth_of, self._truth_now = s, Truth(
                s.t_s, np.array([r.com_m[:2] for r in s.robots]), s.rel_disp_m,
                np.array([r.zmp_m for r in s.robots]),
                np.array([r.zmp_margin_m for r in s.robots]), s.fell)
        return self._truth_now

    @property
    def fell_at_s(self) -> float | None:
        return self.pair.state().fell_at_s


class KinematicPlant(LockstepPlant):
    """The kinematic simulator (``robots.sim.SimPair``) behind two bridges."""

    name = "sim"

    def __init__(self, pair_params=None, period_s: float = 1.0 / 60.0,
                 robot_cycles: int = 1):
        from robots.nao_pair import nao_pair
        from robots.sim import SimPair, SimParams
        super().__init__(SimPair(SimParams(pair=pair_params or nao_pair())),
                         lambda clock, robot, now: SimBackend(clock, robot), period_s,
                         robot_cycles)
        self._distance_m = self.pair.params.rest_distance_m
        self._load_mass_kg = self.pair.load_mass_kg

    def _truth(self) -> Truth:
        s = self.pair.state()
        com = np.array([r.com_pos_m[:2] for r in s.robots])
        return Truth(s.t_s, com, float(com[1, 0] - com[0, 0] - self._distance_m),
                     np.array([r.zmp_true_m for r in s.robots]),
                     np.array([r.monitor.zmp_margin_m for r in s.robots]),
                     bool(s.would_have_fallen))
