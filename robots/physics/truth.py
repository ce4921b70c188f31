"""What a scenario's plant offers the pair loop (:class:`Plant`) and what only it knows
(:class:`Truth`): the world's true CoMs, ZMPs and margins, falls, the table's pose."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controller.frozen import frozen_from
from robots.wire import schemas


def replaced(truth: "Truth", **changes) -> "Truth":
    """``dataclasses.replace(truth, **changes)`` without the frozen dataclass's per-field
    ``object.__setattr__`` (a :class:`Truth` has no ``__post_init__``; the same object)."""
    return frozen_from(Truth, {**truth.__dict__, **changes})


def rel_pose_err_m(est_m: list[float], t1: np.ndarray, t2: np.ndarray) -> float:
    """|est − R₁ᵀ (p₂ − p₁)| (m): an estimate ``est_m`` (x, y, z) of robot 2's torso position in
    robot 1's against the true torsos ``t1``, ``t2`` (4 × 4, world). On floats as numpy's
    ``np.linalg.norm(est - t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3]))``: its product's and its
    norm's sums of three in order."""
    (r00, r01, r02, x1), (r10, r11, r12, y1), (r20, r21, r22, z1), _ = t1.tolist()
    x2, y2, z2 = t2[:3, 3].tolist()
    dx, dy, dz = x2 - x1, y2 - y1, z2 - z1
    ex = est_m[0] - ((r00 * dx + r10 * dy) + r20 * dz)
    ey = est_m[1] - ((r01 * dx + r11 * dy) + r21 * dz)
    ez = est_m[2] - ((r02 * dx + r12 * dy) + r22 * dz)
    return math.sqrt((ex * ex + ey * ey) + ez * ez)


@dataclass(frozen=True)
class Truth:
    """What only the plant knows, at one instant (world frame, SI units).

    Attributes:
        t_s: the plant's time (s).
        com_m: (2, 2) each robot's CoM x, y (m).
        rel_disp_m: Δ = x_c2 − x_c1 − L (eq. 9, m).
        zmp_m: (2, 2) each robot's ZMP x, y (eq. 2, m).
        zmp_margins_m: (2,) each robot's signed ZMP distance to its support polygon (> 0
            inside, m); None where the plant has no feet (the model).
        min_zmp_margins_m: (2,) each robot's smallest margin so far (m; nan: not known).
        robots_fell: each robot's fall so far (latched).
        fell: either robot fell (the physics) or would have (the kinematic monitors).
        rel_pose_err_m: eq. 21–22's relative pose from the encoders against the true
            torsos (m; 0 for the model, nan where not known).
        arm_limit_ticks: ticks with an arm at its range (the kinematic plants' monitor).
        load_mass_kg: the object's true mass (kg).
        ik_failures: whole-body IK failures so far.
        commands_dropped: commands the robots dropped so far.
        object_in_world: (4, 4) the table's pose, None where there is none (the model).
        feet_m_rad: ``[robot][left, right] = (x m, y m, yaw rad)`` ankles, or None.
        torsos_in_world: (2, 4, 4) each robot's torso pose, or None.
    """
    t_s: float
    com_m: np.ndarray
    rel_disp_m: float
    zmp_m: np.ndarray
    zmp_margins_m: np.ndarray | None
    min_zmp_margins_m: np.ndarray
    robots_fell: tuple[bool, bool]
    fell: bool
    rel_pose_err_m: float
    arm_limit_ticks: int
    load_mass_kg: float
    ik_failures: int
    commands_dropped: int
    object_in_world: np.ndarray | None = None
    feet_m_rad: list | None = None
    torsos_in_world: np.ndarray | None = None

    @property
    def zmp_margin_m(self) -> float:
        """The smaller robot's ZMP margin now (m; nan where not known)."""
        return math.nan if self.zmp_margins_m is None else float(np.min(self.zmp_margins_m))

    @property
    def min_zmp_margin_m(self) -> float:
        """The smallest ZMP margin of either robot so far (m; nan where not known)."""
        return float(np.min(self.min_zmp_margins_m))


class Plant(Protocol):
    """What the pair loop drives: wire states in, wire commands out, one tick per ``step``.

    ``physics``: whether the plant is rigid-body physics (a fall ends a run; its arm
    compliance is in the arms' joints; it has :meth:`LockstepPlant.metrics`)."""

    period_s: float
    physics: bool

    def states(self) -> tuple[schemas.RobotState, schemas.RobotState]: ...
    def command(self, robot: int, cmd: schemas.RobotCommand) -> None: ...
    def step(self) -> None: ...
    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None: ...
    def truth(self) -> Truth: ...
