"""The physics pair as a lockstep plant: two ordinary bridges (no transport) over the
:class:`~robots.physics.pair.PhysicsPair`, wire commands in, wire states out.

``MujocoPlant`` mirrors the kinematic simulator's plant of the unified scenario loop:
``period_s``, ``command(robot 1|2, RobotCommand)``, ``step()``, ``states() -> (RobotState,
RobotState)``, ``slip(robot 1|2, dx_m)``, ``truth()`` and ``metrics()``. Each ``step`` advances
the physics by one period and then runs one cycle of each bridge on the plant's own clock
(simulated seconds: a command's deadline, the walker's swing timing), so the run is as fast as
the computer allows and repeatable. The bridges are the robots' real ones: safety state
machine, watchdog, the ComWalker's whole-body IK, velocity clamps.

Acceptance figures (:meth:`MujocoPlant.metrics`): ``fell`` (a torso below 0.20 m or tilted by
more than 0.5 rad, latched), ``zmp_inside_support_ratio`` (the fraction of robot-ticks whose
contact ZMP is at least :data:`ZMP_EDGE_M` inside the support polygon: on the edge the sole
is rotating about it), ``max_abs_rel_disp_true_m`` (max |x_c2 − x_c1 − L| of the true CoMs)
and ``realtime_factor`` (simulated / wall time of the steps).
"""

from __future__ import annotations

import math
import time

import numpy as np

from robots.backends.mujoco import MujocoBackend
from robots.backends.sim import SimClock
from robots.bridge import Bridge, BridgeConfig
from robots.physics.model import PhysicsParams
from robots.physics.pair import PhysicsPair
from server import schemas

ZMP_EDGE_M = 0.001
RECEIPT_LEAD_S = 1e-6
ROBOT_CYCLES = 4          # bridge cycles per plant period: 240 Hz under a 60 Hz server


class MujocoPlant:
    """Two NAOs and the table in MuJoCo behind two bridges, stepped in lockstep."""

    def __init__(self, params: PhysicsParams | None = None, period_s: float = 1.0 / 60.0,
                 robot_cycles: int = ROBOT_CYCLES):
        """``period_s``: the plant's (the server's) period; the bridges cycle ``robot_cycles``
        times per period (a robot's own loop runs faster than the server's, as LoLA's)."""
        if not (math.isfinite(period_s) and 0.001 <= period_s <= 0.1):
            raise ValueError(f"period_s must be in [0.001, 0.1] s; got {period_s!r}")
        if not (isinstance(robot_cycles, int) and 1 <= robot_cycles <= 20):
            raise ValueError(f"robot_cycles must be an integer in [1, 20]; got {robot_cycles!r}")
        self.params = params or PhysicsParams()
        self.pair = PhysicsPair(self.params)
        self.period_s = float(period_s)
        self.robot_cycles = robot_cycles
        self.clock = SimClock(self.pair, robot_cycles / period_s)
        self.clock.period_s = self.period_s / robot_cycles     # exact: cycles land on ticks
        self.t_s = 0.0
        self.backends = [MujocoBackend(self.clock, r) for r in (1, 2)]
        self.bridges = [Bridge(b, BridgeConfig(robot=b.robot), None, clock=self._now)
                        for b in self.backends]
        self._receiving = False
        self._cycles = 0
        self._ticks = 0
        self._inside = 0
        self._counted = 0
        self._max_rel = 0.0
        self._min_margin = math.inf
        self._wall_s = 0.0
        for b in self.bridges:            # first frame: DISCONNECTED → IDLE
            b.step()

    def _now(self) -> float:
        """The robot side's clock. A command is received :data:`RECEIPT_LEAD_S` before the
        tick it was sent at: the server's footstep times are on its tick grid, and a step whose
        lift-off falls exactly on a tick must reach the walker before that tick's command,
        which no longer lists it, replaces the plan (on real robots the two clocks' phases
        differ and such ties do not recur)."""
        return self.t_s - RECEIPT_LEAD_S if self._receiving else self.t_s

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
        """One period: the physics, then each bridge's cycle (sensors → targets)."""
        w0 = time.perf_counter()
        for _ in range(self.robot_cycles):
            self.clock.step_once()
            self._cycles += 1
            self.t_s = self._cycles * self.clock.period_s      # exact, not accumulated
            for b in self.bridges:
                b.step()
        self._wall_s += time.perf_counter() - w0
        self._account()

    def states(self) -> tuple[schemas.RobotState, schemas.RobotState]:
        """Each robot's RobotState as its bridge would publish it now."""
        out = [b.make_state(be.last_frame) for b, be in zip(self.bridges, self.backends)]
        return out[0], out[1]

    def slip(self, robot: int, dx_m: float) -> None:
        """Robot ``robot`` (1 or 2) slips by ``dx_m`` along x (§8.1.2)."""
        if robot not in (1, 2):
            raise ValueError(f"robot must be 1 or 2; got {robot!r}")
        with self.clock.lock:
            self.pair.slip(robot - 1, dx_m)
            self.clock.snapshot = self.pair.state()

    def truth(self) -> dict:
        """What only the physics knows, now: true CoMs, Δ, ZMP margins, fell."""
        snap = self.pair.state()
        return {"t_s": snap.t_s,
                "com_m": [r.com_m[:2].tolist() for r in snap.robots],
                "rel_disp_true_m": snap.rel_disp_m,
                "zmp_m": [r.zmp_m.tolist() for r in snap.robots],
                "zmp_margin_m": [r.zmp_margin_m for r in snap.robots],
                "fell": snap.fell}

    def metrics(self) -> dict:
        """The run's acceptance figures so far (see the module docstring)."""
        snap = self.pair.state()
        sim_s = self._ticks * self.period_s
        return {"fell": snap.fell, "fell_at_s": snap.fell_at_s,
                "zmp_inside_support_ratio": self._inside / self._counted if self._counted
                else float("nan"),
                "max_abs_rel_disp_true_m": self._max_rel,
                "min_zmp_margin_m": self._min_margin,
                "realtime_factor": sim_s / self._wall_s if self._wall_s > 0 else float("nan"),
                "sim_s": sim_s, "wall_s": self._wall_s,
                "ik_failures": sum(b.ik_failures for b in self.bridges),
                "safety": [str(b.state) for b in self.bridges]}

    def _account(self) -> None:
        snap = self.pair.state()
        self._ticks += 1
        self._max_rel = max(self._max_rel, abs(snap.rel_disp_m))
        for r in snap.robots:
            self._counted += 1
            self._inside += int(r.zmp_margin_m >= ZMP_EDGE_M)
            self._min_margin = min(self._min_margin, r.zmp_margin_m)
