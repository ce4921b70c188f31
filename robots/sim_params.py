"""The kinematic simulator's parameters (:class:`SimParams`, :class:`DisturbanceParams`):
the pair, the load, the tracking lag, the posture, the sensors, the monitors and the
disturbances (step errors, command latency and drops) of :class:`robots.sim.SimPair`, which
re-exports them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from controller.params import PairParams, check_ranges
from robots.nao_pair import NAO_WALK_COM_HEIGHT_M
from robots.sim_monitors import MonitorParams
from robots.sim_sensors import SensorParams


@dataclass(frozen=True)
class DisturbanceParams:
    """Step-length error added at every landing: ``step_error_m`` fixed plus Gaussian
    ``step_error_std_m`` (Fig. 12); commands delivered ``latency_ticks`` late and dropped with
    probability ``drop_probability`` (the robot holds its last command)."""

    step_error_m: tuple[float, float] = (0.0, 0.0)
    step_error_std_m: float = 0.0
    latency_ticks: int = 0
    drop_probability: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_ranges(self, {"step_error_std_m": (0.0, 0.05, False),
                         "drop_probability": (0.0, 1.0, False)})
        if not (isinstance(self.latency_ticks, int) and 0 <= self.latency_ticks <= 1000):
            raise ValueError(f"DisturbanceParams.latency_ticks must be an integer in "
                             f"[0, 1000]; got {self.latency_ticks!r}")
        e = np.asarray(self.step_error_m, dtype=float)
        if e.shape != (2,) or not np.all(np.abs(e) <= 0.05):
            raise ValueError("DisturbanceParams.step_error_m: one error per robot, |e| ≤ 0.05 m")


@dataclass(frozen=True)
class SimParams:
    """The simulated pair. ``pair``: masses, CoM heights z_ci (used by eq. 2), hand references
    h_i, arm stiffnesses K_i, table size; ``load_mass_kg`` (None: the pair's m0) sits at
    ``load_x_on_table_m`` from the table centre towards robot 2 and sets the shares.
    ``span_m``: distance of the grip lines (None: the table length). ``lag_s``: tracking time
    constant τ. ``ik_com_height_m``: the posture's CoM height (the legs of our URDF reach
    ≈ 0.28 m; z_c of eq. 2 is the pair's). ``rigid_stiffness_n_per_m``: an arm beyond its
    operational space (§6.3). ``ik_every_ticks``: solve the IK (joints, encoders) every n-th
    tick only; the truth (CoM, feet, springs, ZMP) is computed every tick."""

    pair: PairParams = field(default_factory=PairParams)
    load_mass_kg: float | None = None
    load_x_on_table_m: float = 0.0
    span_m: float | None = None
    period_s: float | None = None
    lag_s: float = 0.03
    ik_com_height_m: float = NAO_WALK_COM_HEIGHT_M
    hand_height_rel_com_m: float = -0.01
    step_height_m: float = 0.02
    step_width_m: float = 0.10
    ik_every_ticks: int = 1
    rigid_stiffness_n_per_m: float = 5000.0
    sensors: SensorParams = field(default_factory=SensorParams)
    monitors: MonitorParams = field(default_factory=MonitorParams)
    disturbances: DisturbanceParams = field(default_factory=DisturbanceParams)

    def __post_init__(self) -> None:
        check_ranges(self, {"load_x_on_table_m": (-5.0, 5.0, False), "lag_s": (0.0, 2.0, False),
                         "ik_com_height_m": (0.15, 0.30, False),
                         "hand_height_rel_com_m": (-0.1, 0.1, False),
                         "step_height_m": (0.0, 0.05, False),
                         "rigid_stiffness_n_per_m": (1.0, 1e7, False)})
        if not (isinstance(self.ik_every_ticks, int) and 1 <= self.ik_every_ticks <= 100):
            raise ValueError(f"SimParams.ik_every_ticks must be an integer in [1, 100]; "
                             f"got {self.ik_every_ticks!r}")
        check_ranges(self, {"step_width_m": (0.05, 0.3, False)})
        for name in ("load_mass_kg", "span_m", "period_s"):
            if getattr(self, name) is not None:
                check_ranges(self, {name: (0.0, 100.0, name != "load_mass_kg")})

    def replace(self, **changes: object) -> "SimParams":
        return dataclasses.replace(self, **changes)

    @property
    def grip_span_m(self) -> float:
        return self.pair.object_length_m if self.span_m is None else self.span_m

    @property
    def rest_distance_m(self) -> float:
        """CoM spacing x_c2 − x_c1 at which the springs are at rest (world)."""
        return self.grip_span_m + self.pair.robot1.hand_ref_x_m - self.pair.robot2.hand_ref_x_m
