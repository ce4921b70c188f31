"""What a goal run or a walk records per tick and the safety figures made from it (the goal
suite's and the walks' shared part): the object's true and planned path, the ZMP margins, the
planned and true footsteps, a fall; :func:`run_metrics` adds them to the plant's own figures
(:func:`server.runs.pair_loop.safety_metrics`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.obstacles import Pose, wrap_angle
from robots.physics.plant import ZMP_EDGE_M  # "inside": this far in
from robots.physics.truth import Truth
from server.pair.controller import PairController
from server.runs.pair_loop import LoopRun, safety_metrics
from server.runs.plants import Plant

PATH_EVERY_TICKS = 3     # the object's path is recorded every few ticks (plot)


def object_pose(truth: Truth) -> Pose:
    """The carried object's true pose in the world (m, m, rad): the table where the plant
    has one (simulators), else the midpoint of the robots' CoMs and their axis."""
    t = truth.object_in_world
    if t is not None:
        t = np.asarray(t)
        return float(t[0, 3]), float(t[1, 3]), math.atan2(float(t[1, 0]), float(t[0, 0]))
    c = truth.com_m
    d = c[1] - c[0]
    return float(0.5 * (c[0, 0] + c[1, 0])), float(0.5 * (c[0, 1] + c[1, 1])), \
        math.atan2(float(d[1]), float(d[0]))


def true_feet(truth: Truth) -> list | None:
    """Each robot's ankles in the world now, ``[robot][left, right] = (x m, y m, yaw rad)``:
    the simulators' feet; None where the plant has none (the model)."""
    return truth.feet_m_rad


def feet_error(planned: list, true: list) -> tuple[float, float]:
    """The largest position (m) and yaw (rad) error of the true ankles against the planned
    ones (both ``[robot][left, right] = (x, y, yaw)``)."""
    pos, yaw = 0.0, 0.0
    for pr, tr in zip(planned, true):
        for a, b in zip(pr, tr):
            pos = max(pos, math.hypot(b[0] - a[0], b[1] - a[1]))
            yaw = max(yaw, abs(wrap_angle(b[2] - a[2])))
    return pos, yaw


@dataclass
class RunTrace:
    """Per-tick records of a run (for the metrics not kept by the plant, and the plot)."""

    path: list = field(default_factory=list)        # (t s, x, y, yaw) true object pose
    planned: list = field(default_factory=list)     # (t s, x, y, yaw) planner's object pose
    margin: list = field(default_factory=list)      # (t s, min ZMP margin m)
    inside: int = 0
    counted: int = 0
    steps: dict = field(default_factory=dict)       # step index → planned ankle poses
    landed: dict = field(default_factory=dict)      # step index → true ankle poses, once down
    feet_err_m: float = 0.0                         # max true − planned ankles, once down
    feet_yaw_err_rad: float = 0.0
    ticks: int = 0
    fell: bool = False
    fell_at_s: float | None = None

    def record(self, truth: Truth, ctrl: PairController, t_s: float) -> None:
        self.ticks += 1
        margins = truth.zmp_margins_m
        if margins is not None:
            self.counted += len(margins)
            self.inside += sum(1 for m in margins if m >= ZMP_EDGE_M)
        self.margin.append((t_s, truth.zmp_margin_m))
        self.fell = self.fell or truth.fell
        if self.fell and self.fell_at_s is None:
            self.fell_at_s = t_s
        if self.ticks % PATH_EVERY_TICKS == 1:
            self.path.append((t_s, *object_pose(truth)))
            self.planned.append((t_s, *ctrl.plan.start.pose))
        down_s = 0.5 * ctrl.pparams.gait.double_support_s     # the swing feet are down
        for st in ctrl.plan.steps:
            if st.t_start_s <= t_s and st.index not in self.steps:
                self.steps[st.index] = [[list(f) for f in robot] for robot in st.after.feet]
            if st.land_s + down_s <= t_s and st.index not in self.landed:
                feet = true_feet(truth)
                if feet is None:
                    continue
                self.landed[st.index] = [[list(f) for f in robot] for robot in feet]
                pos, yaw = feet_error(st.after.feet, feet)
                self.feet_err_m = max(self.feet_err_m, pos)
                self.feet_yaw_err_rad = max(self.feet_yaw_err_rad, yaw)

    def as_dict(self) -> dict:
        return {"path": self.path, "planned_path": self.planned, "zmp_margin": self.margin,
                "footsteps": [self.steps[k] for k in sorted(self.steps)],
                "footsteps_true": [self.landed[k] for k in sorted(self.landed)]}


def run_metrics(p: Plant, run: LoopRun, trace: RunTrace) -> dict:
    """The safety figures of a run: the plant's (:func:`safety_metrics`) and, where the plant
    keeps none, the trace's; ``fell`` is the physics' fall or the kinematic monitors'
    ``would_have_fallen``; ``arm_limit_ticks`` is None where the plant has no arm monitor."""
    m = safety_metrics(p, run)
    if "zmp_inside_support_ratio" not in m:
        m["zmp_inside_support_ratio"] = trace.inside / trace.counted if trace.counted else None
    if "fell" not in m:
        m["fell"] = bool(m["would_have_fallen"])
    m["fell"] = bool(m["fell"]) or trace.fell
    m["max_feet_err_m"] = trace.feet_err_m if trace.landed else None
    m["max_feet_yaw_err_rad"] = trace.feet_yaw_err_rad if trace.landed else None
    if p.physics:
        m["arm_limit_ticks"] = None          # the physics' compliance is in its arm joints
    zr = m["zmp_inside_support_ratio"]
    if zr is not None and not math.isfinite(zr):
        m["zmp_inside_support_ratio"] = None
    return m


def ends_on_fall(p: Plant) -> bool:
    """Whether a fall ends the run: the physics (robots on the floor); the kinematic
    simulator's monitor only says a fall would have happened, and the run goes on."""
    return p.physics
