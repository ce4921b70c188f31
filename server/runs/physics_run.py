"""The physics scenarios of ``tandem bench physics``: the server's pair loop
(:func:`server.runs.pair_run.run_pair_scenario`) over a lockstep plant of
:func:`server.runs.plants.make_plant` (``mujoco`` the physics, ``sim`` the kinematic simulator,
both behind the same bridges; :data:`LOCKSTEP_PLANTS`), with
the physics' acceptance figures and traces. Scenarios (:data:`PHYSICS_SCENARIOS`): ``stand`` (hold still),
``symmetric`` (walk forward 10 steps at the planner's longest advance and stop),
``slip-recover`` (the same walk; robot 2 slips 2 cm along x at :data:`SLIP_TIME_S`;
``settle_s`` is the time from the slip until |Δ| stays within
:data:`server.runs.pair_run.SETTLE_BAND_M`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from controller import planner as lp
from robots.physics.model import PhysicsParams
from robots.physics.plant import ROBOT_CYCLES, LockstepPlant
from robots.physics.truth import Truth
from server.pair.setup import Setup
from server.runs.pair_run import PairScenario, run_pair_scenario
from server.runs.plants import LOCKSTEP_PLANTS, make_plant

PHYSICS_SCENARIOS = ("stand", "symmetric", "slip-recover")
SLIP_M = 0.02
SLIP_TIME_S = 2.5


@dataclass(frozen=True)
class PhysicsRun:
    """A run's metrics (the plant's plus the scenario's) and its per-tick traces."""
    metrics: dict
    t_s: np.ndarray            # (K,)
    rel_disp_m: np.ndarray     # (K,) true Δ
    zmp_margin_m: np.ndarray   # (K,) the smaller robot's
    torso_z_m: np.ndarray      # (K, 2)


def physics_scenario(name: str, setup: Setup) -> PairScenario:
    """Scenario ``name`` as a :class:`~server.runs.pair_run.PairScenario`: 0.5 s standing, 10 steps
    at the planner's longest advance (or none, ``stand``), 3 s standing."""
    gait = setup.planner_params().gait
    if name not in PHYSICS_SCENARIOS:
        raise ValueError(f"unknown physics scenario {name!r}; choose one of "
                         f"{', '.join(PHYSICS_SCENARIOS)}")
    walking = name != "stand"
    return PairScenario(
        name, n_steps=10 if walking else 0, stand_s=0.5,
        speed_m_s=lp.PlannerParams().max_advance_m / gait.step_period_s,
        walk_s=10 * gait.step_period_s if walking else 0.0, tail_s=3.0 if walking else 2.5,
        slip_robot=2, slip_m=SLIP_M if name == "slip-recover" else 0.0,
        slip_time_s=SLIP_TIME_S - 0.5)


def run_physics(name: str, params: PhysicsParams | None = None,
                setup: Setup | None = None, duration_s: float | None = None,
                robot_cycles: int = ROBOT_CYCLES, plant: str = "mujoco") -> PhysicsRun:
    """Run scenario ``name`` closed loop through a plant with the server's pair loop
    (:func:`server.runs.pair_run.run_pair_scenario`); stops early once a robot fell. The default
    ``setup`` measures Δ as the server does: from the arm encoders (eq. 21–24), for both
    plants (the physics' arm compliance is in the arms' joints, which the encoders see)."""
    setup = setup or Setup(rel_source="arms")
    if plant not in LOCKSTEP_PLANTS:
        raise ValueError(f"unknown plant {plant!r}; choose one of {', '.join(LOCKSTEP_PLANTS)}")
    lock = make_plant(plant, setup, params=params, robot_cycles=robot_cycles)
    spec = physics_scenario(name, setup)
    margins, torso_z = [], []

    def observe(p: LockstepPlant, tr: Truth) -> bool:
        margins.append(tr.zmp_margin_m)
        torso_z.append(tr.torsos_in_world[:, 2, 3])
        return tr.fell
    cpu0 = time.thread_time()
    res = run_pair_scenario(spec, lock, setup, observe=observe, duration_s=duration_s)
    cpu = time.thread_time() - cpu0
    loop = res.metrics
    m = lock.metrics()
    t_end = float(res.t_s[-1])
    m.update({"scenario": name, "duration_s": t_end,
              "fell_at_s": t_end if m["fell"] else None,
              "loop_wall_s": loop["sim_wall_s"], "loop_realtime_factor": loop["realtime_factor"],
              "loop_cpu_realtime_factor": t_end / cpu,
              "final_abs_rel_disp_true_m": loop["final_abs_rel_disp_true_m"]})
    if spec.slip_m:
        m["slip_m"] = SLIP_M
        m["settle_s"] = math.inf if loop["settle_s"] is None else loop["settle_s"]
    return PhysicsRun(m, res.t_s, res.rel_disp_true_m, np.array(margins), np.array(torso_z))
