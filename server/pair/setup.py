"""What the pair's central modules are configured with: :class:`Setup`, the parameter set
every entry point starts from, and :class:`FixedWalk`, a walk planned in advance that replaces
the receding planner (§8.1)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controller import planner as lp
from controller.compliance import ArmComplianceParams
from controller.estimation import MassFilterParams
from controller.footsteps import ReferenceTrack, WalkPlan
from controller.frame_observer import FrameObserverParams
from controller.goal_closure import GoalClosureParams
from controller.model import coupled_zmp_model
from controller.params import MpcParams, PairParams
from controller.sync_fsm import SyncParams
from robots.nao_pair import nao_pair

__all__ = ["REL_SOURCES", "FixedWalk", "Setup"]

REL_SOURCES = ("arms", "com")


@dataclass(frozen=True)
class Setup:
    """Everything the central modules are configured with: the one place where an entry point
    (the server, the scenarios, the console's prediction) departs from a library default, each
    departure with its reason beside it."""

    pair: PairParams = field(default_factory=nao_pair)       # our NAOs and table, not §8.1's
    # Q_d 1e-4 (library 0, the paper's): removes the pole at z = 1 that every controller keeps
    # near K_eq* (docs/controller.md)
    mpc: MpcParams = field(default_factory=lambda: MpcParams(q_d=1e-4))
    # no FSM step-length changes (library 0.5): the frame correction already moves the feet by
    # the measured error, both would count it twice (docs/closed-loop.md)
    sync: SyncParams = field(default_factory=lambda: SyncParams(step_gain=0.0))
    arm: ArmComplianceParams = field(default_factory=ArmComplianceParams)
    start_pose: tuple[float, float, float] = (0.4, 0.0, 0.0)   # object centre (m, m, rad)
    observer: FrameObserverParams = field(default_factory=FrameObserverParams)
    # τ 2 s and a 20 N innovation clip (library 1 s, none): the live samples (FSR total minus
    # the robot's weight) swing with every step's impact; one step must not move m0
    # (docs/closed-loop.md)
    mass_filter: MassFilterParams = field(default_factory=lambda: MassFilterParams(
        time_constant_s=2.0, outlier_clip_n=20.0))
    rel_source: str = "arms"       # Δ_meas from the arm encoders (eq. 21–24) or reported CoMs
    goal_closure: GoalClosureParams = field(default_factory=GoalClosureParams)
    mass_from_estimate: bool = True   # eq. 29's estimate of m0 rebuilds the model (server)

    def __post_init__(self) -> None:
        if self.rel_source not in REL_SOURCES:
            raise ValueError(f"Setup.rel_source must be one of {REL_SOURCES}; "
                             f"got {self.rel_source!r}")

    def planner_params(self) -> lp.PlannerParams:
        """The planner centres each robot's feet on its static ZMP, which the carried load
        shifts toward the object (eq. 8–9 at rest): their spacing is less than L."""
        zmp = coupled_zmp_model(self.pair, "x").zmp(np.array([0, 0, 0, self.pair.distance_m, 0, 0]))
        return lp.PlannerParams(distance_m=float(zmp[1] - zmp[0]),
                                object_along_m=self.pair.object_length_m,
                                object_across_m=self.pair.object_width_m)


@dataclass(frozen=True)
class FixedWalk:
    """A walk planned in advance (the §8.1 scenarios' pace walk, ``controller.scenarios``):
    its footsteps and support phases, and its ZMP reference sampled from t = 0 on the
    controller grid. It replaces the receding planner and the FSM's step changes (the paper
    ran §8.1 without them); the footsteps go to each robot as planned, in its own frame."""

    plan: WalkPlan
    track: ReferenceTrack
    start_state: dict[str, np.ndarray]      # the pair at t = 0 (eq. 12 state per axis)
