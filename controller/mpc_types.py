"""What the centralized controller (:mod:`controller.mpc`) takes and gives per tick, on one
axis and for the pair: the horizon's reference (eq. 15's Y^ref and the support bounds), each
axis's plan and the tick's result."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class AxisReference:
    """What the planner wants over the horizon on one axis, at steps k+1 … k+N.

    zmp_ref_m: (N, 2) physical ZMP reference of robots 1 and 2 (m).
    zmp_min_m / zmp_max_m: (N, 2) support-polygon bounds of each ZMP (m), or None.
    """

    zmp_ref_m: np.ndarray
    zmp_min_m: np.ndarray | None = None
    zmp_max_m: np.ndarray | None = None


@dataclass(frozen=True)
class AxisPlan:
    """One axis of a tick's result. ``trajectories()`` gives the predicted CoMs and physical
    ZMPs (N, 2) of the horizon; they are made on first use (``predicted_com_m``,
    ``predicted_zmp_m``): a tick that applies the closed form needs only u_0 and X_{k+1}."""

    jerk_m_s3: np.ndarray        # (2,) u applied this tick
    next_state: np.ndarray            # (6,) integrated CoM pos/vel/acc references at k+1
    status: str
    iterations: int
    solver_time_s: float
    fallback: str | None              # why the closed form was used instead of the QP
    active_zmp_bounds: int
    active_rel_disp_bounds: int
    trajectories: Callable[[], tuple[np.ndarray, np.ndarray]] = field(repr=False,
                                                                       compare=False)

    @functools.cached_property
    def _predicted(self) -> tuple[np.ndarray, np.ndarray]:
        return self.trajectories()

    @property
    def predicted_com_m(self) -> np.ndarray:
        """(N, 2) CoM positions of both robots at k+1 … k+N."""
        return self._predicted[0]

    @property
    def predicted_zmp_m(self) -> np.ndarray:
        """(N, 2) physical ZMPs of both robots at k+1 … k+N."""
        return self._predicted[1]


@dataclass(frozen=True)
class ControlResult:
    """A tick's outcome: a command for both robots, or an error and no command."""

    ok: bool
    error: str | None = None
    axes: dict[str, AxisPlan] = field(default_factory=dict)
    zmp_ref_offset_m: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def fallback(self) -> bool:
        return any(p.fallback is not None for p in self.axes.values())

    @property
    def solver_time_s(self) -> float:
        return sum(p.solver_time_s for p in self.axes.values())

    @property
    def iterations(self) -> int:
        return sum(p.iterations for p in self.axes.values())
