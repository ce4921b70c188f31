"""Parameters of the robot–object–robot system and of its controllers.

Every parameter set is a frozen dataclass whose defaults are the paper's §8.1 values, in SI
units. Construction validates every field: a non-finite, negative or out-of-range value raises
``ValueError`` naming the field and its allowed range, so a bad slider value or message can never
reach a solver.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

GRAVITY_M_S2 = 9.81


def check_range(owner: str, name: str, value: float, lo: float, hi: float,
                lo_open: bool = False) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number in [lo, hi] (or (lo, hi])."""
    if type(value) is float and lo <= value <= hi and (value != lo or not lo_open):
        return                      # a float in range (NaN is in none): the common case, at once
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value < lo or value > hi or (lo_open and value == lo):
        bracket = "(" if lo_open else "["
        raise ValueError(f"{owner}.{name} must be a finite number in {bracket}{lo:g}, {hi:g}]; "
                         f"got {value!r}")


def k_eq(k1_n_per_m: float, k2_n_per_m: float) -> float:
    """Two arm springs in series, K_eq = K1 K2 / (K1 + K2) (eq. 6), N/m."""
    return k1_n_per_m * k2_n_per_m / (k1_n_per_m + k2_n_per_m)


def check_ranges(obj: object, ranges: dict[str, tuple[float, float, bool]]) -> None:
    """check_range for each named field of a parameter dataclass: name → (lo, hi, lo_open)."""
    owner = type(obj).__name__
    for name, (lo, hi, lo_open) in ranges.items():
        check_range(owner, name, getattr(obj, name), lo, hi, lo_open)


@dataclass(frozen=True)
class RobotParams:
    """One humanoid as seen by the coupled ZMP model (eq. 2–9).

    mass_kg: total mass M_ci; com_height_m: constant CoM height z_ci;
    hand_ref_x_m / hand_ref_y_m: reference hand position w.r.t. the CoM in the world axes
    (x_i^{h,ref}); stiffness_x/y_n_per_m: arm compliance K_i per axis (eq. 1, stiffness only).
    """

    mass_kg: float = 5.1
    com_height_m: float = 0.315
    hand_ref_x_m: float = 0.1
    hand_ref_y_m: float = 0.0
    stiffness_x_n_per_m: float = 100.0
    stiffness_y_n_per_m: float = 100.0

    def __post_init__(self) -> None:
        check_ranges(self, {
            "mass_kg": (0.0, 500.0, True),
            "com_height_m": (0.0, 3.0, True),
            "hand_ref_x_m": (-2.0, 2.0, False),
            "hand_ref_y_m": (-2.0, 2.0, False),
            "stiffness_x_n_per_m": (0.0, 1e6, True),
            "stiffness_y_n_per_m": (0.0, 1e6, True),
        })

    def replace(self, **changes: float) -> "RobotParams":
        return dataclasses.replace(self, **changes)


def _robot2_default() -> RobotParams:
    return RobotParams(hand_ref_x_m=-0.1)


@dataclass(frozen=True)
class PairParams:
    """Two robots and the carried object (§5, §8.1).

    Robot 1 walks forward (+x), robot 2 faces it at ``distance_m`` (L) ahead and walks backward.
    ``load_mass_kg`` is m0; ``load_share_robot1`` the fraction of m0 carried by robot 1 (0.5 is
    the paper's centred load, §5). ``distance_y_m`` is the lateral reference offset of robot 2's
    CoM w.r.t. robot 1's (0 when they face each other squarely). ``sample_period_s`` is T.
    """

    robot1: RobotParams = field(default_factory=RobotParams)
    robot2: RobotParams = field(default_factory=_robot2_default)
    load_mass_kg: float = 1.0
    load_share_robot1: float = 0.5
    distance_m: float = 0.20
    distance_y_m: float = 0.0
    object_length_m: float = 0.60
    object_width_m: float = 0.20
    sample_period_s: float = 1.0 / 60.0
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        for name in ("robot1", "robot2"):
            if not isinstance(getattr(self, name), RobotParams):
                raise ValueError(f"PairParams.{name} must be a RobotParams")
        check_ranges(self, {
            "load_mass_kg": (0.0, 100.0, False),
            "load_share_robot1": (0.0, 1.0, False),
            "distance_m": (0.0, 10.0, True),
            "distance_y_m": (-10.0, 10.0, False),
            "object_length_m": (0.0, 10.0, True),
            "object_width_m": (0.0, 10.0, True),
            "sample_period_s": (1e-4, 1.0, False),
            "gravity_m_s2": (0.0, 100.0, True),
        })

    # Derived quantities (eq. 4, 6).
    @property
    def robots(self) -> tuple[RobotParams, RobotParams]:
        return (self.robot1, self.robot2)

    def carried_mass_kg(self, i: int) -> float:
        """m_i: the share of m0 carried by robot i (m0/2 for a centred load)."""
        share = self.load_share_robot1 if i == 0 else 1.0 - self.load_share_robot1
        return self.load_mass_kg * share

    def m_hat_kg(self, i: int) -> float:
        """M̂_i = M_ci + m_i (eq. 4)."""
        return self.robots[i].mass_kg + self.carried_mass_kg(i)

    def k_eq_n_per_m(self, axis: str = "x") -> float:
        """K_eq = K1 K2 / (K1 + K2), the springs in series (eq. 6)."""
        k1, k2 = (r.stiffness_x_n_per_m if axis == "x" else r.stiffness_y_n_per_m
                  for r in self.robots)
        return k_eq(k1, k2)

    def replace(self, **changes: object) -> "PairParams":
        return dataclasses.replace(self, **changes)

    def with_k_eq(self, k_eq_n_per_m: float, axis: str = "x") -> "PairParams":
        """Equal arm stiffnesses K1 = K2 = 2 K_eq on ``axis`` (how Fig. 5 sweeps K_eq)."""
        check_range("PairParams", "k_eq_n_per_m", k_eq_n_per_m, 0.0, 5e5, True)
        key = "stiffness_x_n_per_m" if axis == "x" else "stiffness_y_n_per_m"
        k = 2.0 * k_eq_n_per_m
        return self.replace(robot1=self.robot1.replace(**{key: k}),
                            robot2=self.robot2.replace(**{key: k}))


CONTROLLERS = ("mpc", "mpc-terminal", "lqr")
SOLVERS = ("daqp", "osqp")


@dataclass(frozen=True)
class MpcParams:
    """Weights and options of the centralized controller (eq. 15–20).

    Weights are scalars applied to both robots: ``q_e`` on the ZMP error, ``q_x`` on every
    state component, ``r`` on the CoM jerk, ``q_d`` on Δx_c = x_c2 − x_c1 − L (eq. 19).
    ``horizon_steps`` is N. ``controller`` selects the formulation: ``mpc`` (eq. 17 exactly as
    printed, no terminal cost), ``mpc-terminal`` (eq. 17 plus the infinite-horizon DARE cost on
    the final state: stable for every K_eq, §6.4) or ``lqr`` (§6.2.1 preview LQR from the DARE).
    ``rel_disp_min_m`` / ``rel_disp_max_m`` are e⁻, e⁺ of eq. 20, applied when
    ``constrain_rel_disp``; ``constrain_zmp`` keeps each ZMP inside its support polygon.
    ``zmp_ref_offset_on_error`` shifts a robot's ZMP reference by any jump larger than
    ``error_detect_threshold_m`` between its measured and predicted CoM position (Fig. 14).
    ``solver`` solves the constrained QP (eq. 18): ``daqp`` (default: the dual active-set solver
    on the condensed form, exact on its working set) or ``osqp`` (ADMM on the sparse
    multiple-shooting form). Either runs at most ``max_iter`` iterations and ``time_limit_s``
    seconds per tick; ``daqp_primal_tol_m`` is DAQP's bound tolerance (m), OSQP stops at
    ``eps_abs``/``eps_rel`` and ``polish`` refines its answer on the detected active set. A tick
    whose closed-form optimum violates no bound skips the solver (it is then the QP's exact
    optimum) unless ``osqp_every_tick`` is set (for benchmarks; it applies to either solver).
    """

    horizon_steps: int = 72
    q_e: float = 1.0
    q_x: float = 0.0
    r: float = 1e-6
    q_d: float = 0.0
    controller: str = "mpc-terminal"
    constrain_rel_disp: bool = False
    rel_disp_min_m: float = -0.05
    rel_disp_max_m: float = 0.05
    constrain_zmp: bool = False
    zmp_margin_m: float = 0.0
    zmp_ref_offset_on_error: bool = False
    error_detect_threshold_m: float = 0.005
    max_iter: int = 400
    time_limit_s: float = 0.004
    eps_abs: float = 1e-6
    eps_rel: float = 1e-3
    polish: bool = False
    osqp_every_tick: bool = False
    solver: str = "daqp"
    daqp_primal_tol_m: float = 1e-9

    def __post_init__(self) -> None:
        if isinstance(self.horizon_steps, bool) or not isinstance(self.horizon_steps, int) \
                or not 2 <= self.horizon_steps <= 600:
            raise ValueError(f"MpcParams.horizon_steps must be an integer in [2, 600]; "
                             f"got {self.horizon_steps!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"MpcParams.controller must be one of {CONTROLLERS}; "
                             f"got {self.controller!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"MpcParams.solver must be one of {SOLVERS}; got {self.solver!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) \
                or not 1 <= self.max_iter <= 100000:
            raise ValueError(f"MpcParams.max_iter must be an integer in [1, 100000]; "
                             f"got {self.max_iter!r}")
        for name in ("constrain_rel_disp", "constrain_zmp", "zmp_ref_offset_on_error", "polish",
                     "osqp_every_tick"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"MpcParams.{name} must be a bool; got {getattr(self, name)!r}")
        check_ranges(self, {
            "q_e": (0.0, 1e6, True),
            "q_x": (0.0, 1e6, False),
            "r": (1e-12, 1e3, False),
            "q_d": (0.0, 1e6, False),
            "rel_disp_min_m": (-1.0, 0.0, False),
            "rel_disp_max_m": (0.0, 1.0, False),
            "zmp_margin_m": (0.0, 0.05, False),
            "error_detect_threshold_m": (0.0, 0.5, False),
            "time_limit_s": (1e-5, 1.0, False),
            "eps_abs": (1e-14, 1e-2, False),
            "eps_rel": (1e-14, 1e-2, False),
            "daqp_primal_tol_m": (1e-14, 1e-3, False),
        })

    def replace(self, **changes: object) -> "MpcParams":
        return dataclasses.replace(self, **changes)
