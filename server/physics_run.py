"""The server's central modules driving the physics plant in lockstep, without transport: each
tick the robots' states go into :class:`~server.pair_controller.PairController`, its com
commands (as the server loop builds them) go to the two bridges, and the physics steps.

Used by ``tandem bench physics`` and the tests until the unified scenario loop takes the plants
(``robots.physics.plant``: ``mujoco`` the physics, ``sim`` the kinematic simulator, both behind
the same bridges). Scenarios (:data:`PHYSICS_SCENARIOS`): ``stand`` (hold still),
``symmetric`` (walk forward 10 steps at the planner's longest advance and stop),
``slip-recover`` (the same walk; robot 2 slips 2 cm along x at :data:`SLIP_TIME_S`;
``settle_s`` is the time from the slip until |Δ| stays within :data:`SETTLE_BAND_M`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from controller import planner as lp
from robots.physics.model import PhysicsParams
from robots.physics.plant import ROBOT_CYCLES, KinematicPlant, LockstepPlant, MujocoPlant
from server import schemas
from server.loop import _STIFFNESS, COMMAND_VALIDITY_S
from server.pair_controller import PairController, RobotOutput, Setup, make_command

PHYSICS_SCENARIOS = ("stand", "symmetric", "slip-recover")
SETTLE_BAND_M = 0.005        # a quarter of the slip
SLIP_M = 0.02
SLIP_TIME_S = 2.5
PLANTS = ("mujoco", "sim")


@dataclass(frozen=True)
class PhysicsRun:
    """A run's metrics (the plant's plus the scenario's) and its per-tick traces."""
    metrics: dict
    t_s: np.ndarray            # (K,)
    rel_disp_m: np.ndarray     # (K,) true Δ
    zmp_margin_m: np.ndarray   # (K, 2)
    torso_z_m: np.ndarray      # (K, 2)


def com_command(robot: int, seq: int, out: RobotOutput) -> schemas.RobotCommand:
    """The server loop's com command for one robot's tick output."""
    return make_command(robot, seq, "com", out, _STIFFNESS, COMMAND_VALIDITY_S)


def _schedule(name: str, setup: Setup) -> tuple[float, Callable[[float], lp.Command], float]:
    """(duration s, command at time t, slip time s or nan) of a scenario."""
    gait = setup.planner_params().gait
    if name == "stand":
        return 3.0, lambda t: lp.StopCommand(), math.nan
    if name in ("symmetric", "slip-recover"):
        walk_s = 10 * gait.step_period_s
        vx = lp.PlannerParams().max_advance_m / gait.step_period_s
        t0 = 0.5
        return (t0 + walk_s + 3.0, lambda t: lp.VelocityCommand(vx) if t0 <= t < t0 + walk_s
                else lp.StopCommand(), SLIP_TIME_S if name == "slip-recover" else math.nan)
    raise ValueError(f"unknown physics scenario {name!r}; choose one of "
                     f"{', '.join(PHYSICS_SCENARIOS)}")


def settle_time(t_s: np.ndarray, rel_disp_m: np.ndarray, t_event_s: float,
                band_m: float = SETTLE_BAND_M) -> float:
    """Time (s) from ``t_event_s`` until |Δ| stays within ``band_m`` (inf if it never does)."""
    after = t_s >= t_event_s
    out = np.flatnonzero(after & (np.abs(rel_disp_m) > band_m))
    if len(out) == 0:
        return 0.0
    last = out[-1]
    return math.inf if last == len(t_s) - 1 else float(t_s[last + 1] - t_event_s)


def make_plant(plant: str, setup: Setup, params: PhysicsParams | None = None,
               robot_cycles: int = ROBOT_CYCLES) -> LockstepPlant:
    """The ``mujoco`` (physics, ``params``) or ``sim`` (kinematic) plant of ``setup.pair``."""
    if plant == "mujoco":
        return MujocoPlant(params or PhysicsParams(pair=setup.pair), robot_cycles=robot_cycles)
    if plant == "sim":
        return KinematicPlant(setup.pair)
    raise ValueError(f"unknown plant {plant!r}; choose one of {', '.join(PLANTS)}")


def run_physics(name: str, params: PhysicsParams | None = None,
                setup: Setup | None = None, duration_s: float | None = None,
                robot_cycles: int = ROBOT_CYCLES, plant: str = "mujoco") -> PhysicsRun:
    """Run scenario ``name`` closed loop through a plant; stops early once a robot fell.
    The default ``setup`` measures Δ as the server does for that plant: from the arm encoders
    (eq. 21–24) for the kinematic simulator, from the reported CoMs for the physics — whose
    arm compliance sits in the grasp springs on the table, which the encoders cannot see."""
    setup = setup or Setup(rel_source="com" if plant == "mujoco" else "arms")
    kind = plant
    plant = make_plant(kind, setup, params, robot_cycles)
    ctrl = PairController(setup, 0.0)
    total, command, t_slip = _schedule(name, setup)
    total = total if duration_s is None else duration_s
    n = int(round(total / plant.period_s))
    seq = 0
    trace_t, trace_rel, trace_margin, trace_z = [], [], [], []
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    for k in range(n):
        t = k * plant.period_s
        if math.isfinite(t_slip) and abs(t - t_slip) < 0.5 * plant.period_s:
            plant.slip(2, SLIP_M)
        ctrl.set_command(command(t))
        out = ctrl.tick(t, plant.period_s, plant.states())
        if not out.ok:
            raise RuntimeError(f"controller error at t={t:.2f} s: {out.error}")
        for r in (1, 2):
            seq += 1
            plant.command(r, com_command(r, seq, out.robots[r - 1]))
        plant.step()
        tr = plant.truth()
        trace_t.append(tr["t_s"])
        trace_rel.append(tr["rel_disp_true_m"])
        trace_margin.append(tr["zmp_margin_m"])
        trace_z.append([r.torso_in_world[2, 3] for r in plant.pair.state().robots])
        if tr["fell"]:
            break
    wall, cpu = time.perf_counter() - wall0, time.thread_time() - cpu0
    m = plant.metrics()
    t_arr, rel = np.array(trace_t), np.array(trace_rel)
    m.update({"scenario": name, "duration_s": float(t_arr[-1]),
              "fell_at_s": float(t_arr[-1]) if m["fell"] else None,
              "loop_wall_s": wall, "loop_realtime_factor": float(t_arr[-1]) / wall,
              "loop_cpu_realtime_factor": float(t_arr[-1]) / cpu,
              "final_abs_rel_disp_true_m": float(abs(rel[-1]))})
    if math.isfinite(t_slip):
        m["slip_m"] = SLIP_M
        m["settle_s"] = settle_time(t_arr, rel, t_slip)
    return PhysicsRun(m, t_arr, rel, np.array(trace_margin), np.array(trace_z))
