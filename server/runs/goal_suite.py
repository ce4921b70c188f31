"""The goal suite of ``tandem scenario goals``: goal poses of the object's centre (and timed
sequences of them), each from standing,
through the server's own pair loop (:func:`server.runs.pair_loop.drive_pair`) over a plant,
with the same safety figures as the recovery scenarios and the targets they are held to.

A goal is set on the :class:`~server.pair.controller.PairController` as the server does on a
Goal message (``controller.planner.GoalCommand``). A goal run ends ``SETTLE_S`` after the
planner reports the goal reached, when its time budget (:func:`budget_s`) runs out, when a
robot fell (physics) or when the controller or a robot side stops.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

from controller import planner as lp
from controller.obstacles import Pose, relative_pose, wrap_angle
from server.pair.controller import PairController
from server.pair.setup import Setup
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import Plant, Truth, make_plant
from server.runs.run_trace import RunTrace, ends_on_fall, feet_error, object_pose, run_metrics, true_feet

STAND_S = 1.0            # standing before the first command (s)
SETTLE_S = 1.0           # standing after the planner reports the goal reached (s)
BUDGET_SLACK_S = 5.0     # time budget beyond the planner's own time (s), at least …
BUDGET_SLACK_RATIO = 0.25   # … or this fraction of it
MAX_PLAN_S = 300.0       # the longest goal run (s)


@dataclass(frozen=True)
class Goal:
    """One goal run from standing: ``legs`` are (send time s after ``STAND_S``, goal pose
    (dx m, dy m, dyaw rad) from the start pose, world axes); a later leg replaces the goal
    while the pair walks to the earlier one. ``budget_s``: the time allowed after the first
    leg (None: :func:`budget_s`)."""

    name: str
    legs: tuple[tuple[float, Pose], ...]
    budget_s: float | None = None

    def poses(self, start: Pose) -> list[Pose]:
        """The legs' goal poses in the world (m, m, rad)."""
        return [(start[0] + d[0], start[1] + d[1], wrap_angle(start[2] + d[2]))
                for _, d in self.legs]


def _goal(name: str, dx: float, dy: float, dyaw: float) -> Goal:
    return Goal(name, ((0.0, (dx, dy, dyaw)),))


HALF_PI = 0.5 * math.pi
GOALS: tuple[Goal, ...] = (
    _goal("turn-left-90", 0.0, 0.0, HALF_PI),
    _goal("turn-right-90", 0.0, 0.0, -HALF_PI),
    _goal("turn-180", 0.0, 0.0, math.pi),
    _goal("turn-left-45", 0.0, 0.0, 0.25 * math.pi),
    _goal("side-left-0.3", 0.0, 0.3, 0.0),
    _goal("side-right-0.3", 0.0, -0.3, 0.0),
    _goal("forward-0.3", 0.3, 0.0, 0.0),        # robot 2 walks backward
    _goal("backward-0.3", -0.3, 0.0, 0.0),      # robot 1 walks backward
    _goal("diag-0.5-0.3-turn-0.8", 0.5, 0.3, 0.8),
    _goal("diag-1-1-turn-180", 1.0, 1.0, math.pi),
    _goal("diag-back-left-turn-right-90", -0.4, 0.3, -HALF_PI),
    _goal("diag-fwd-right-turn-left-45", 0.3, -0.3, 0.25 * math.pi),
    Goal("sequence", ((0.0, (0.3, 0.0, 0.0)),               # each replaced before arrival
                      (3.0, (0.3, 0.3, HALF_PI)),
                      (8.0, (0.0, 0.3, math.pi)))),
)
GOAL_NAMES = tuple(g.name for g in GOALS)


@dataclass(frozen=True)
class Target:
    """A metric's target: ``op`` "true"/"false"/"<="/">=" against ``value``; ``plants``: the
    plants it applies to (empty: all)."""

    metric: str
    op: str
    value: float | bool
    plants: tuple[str, ...] = ()

    def applies(self, plant: str) -> bool:
        return not self.plants or plant in self.plants

    def met(self, v: object) -> bool:
        """Whether the value ``v`` meets the target (None, not measured, does not)."""
        if v is None:
            return False
        if self.op == "==":
            return v == self.value
        if isinstance(v, float) and not math.isfinite(v):
            return False
        return v <= self.value if self.op == "<=" else v >= self.value

    def label(self) -> str:
        return f"{self.metric} {self.op} {self.value}".replace("== True", "true").replace(
            "== False", "false")


TARGETS: tuple[Target, ...] = (
    Target("reached", "==", True),
    Target("centre_err_m", "<=", 0.02),
    Target("yaw_err_rad", "<=", 0.05),
    Target("fell", "==", False),
    Target("ik_failures", "<=", 0),
    Target("arm_limit_ticks", "<=", 0, ("model", "sim")),     # the physics has no arm monitor
    Target("max_abs_rel_disp_true_m", "<=", 0.015),
    Target("min_zmp_margin_m", ">=", 0.005, ("sim",)),
    Target("zmp_inside_support_ratio", ">=", 0.99, ("mujoco",)),
)
WALK_TARGETS = tuple(t for t in TARGETS if t.metric not in
                     ("reached", "centre_err_m", "yaw_err_rad"))


def planned_time_s(start: Pose, goal: Goal, params: lp.PlannerParams, dt_s: float,
                   cap_s: float = MAX_PLAN_S) -> float | None:
    """When the planner alone, re-planning every ``dt_s`` with no FSM adjustment (what the
    closed loop does with ``step_gain`` 0), reports the goal reached: its own step count at
    its own limits (s after the first leg).

    Args:
        start: the object's pose when standing (m, m, rad).
        goal: the goal run (legs at their send times).
        params: the planner's parameters.
        dt_s: the re-planning period (the controller's tick, s).
        cap_s: give up after this long (s).

    Returns:
        The time (s), or None if not reached within ``cap_s``.
    """
    plan = lp.initial_plan(params, start, 0.0)
    legs = [(t, lp.GoalCommand(*pose)) for (t, _), pose in zip(goal.legs, goal.poses(start))]
    command: lp.Command = lp.StopCommand()
    k, sent = 0, 0
    while (t := k * dt_s) <= cap_s:
        while sent < len(legs) and legs[sent][0] <= t:
            command, sent = legs[sent][1], sent + 1
        plan = lp.replan(plan, t, command, params)
        if sent == len(legs) and plan.status is lp.PlannerStatus.GOAL_REACHED:
            return t
        k += 1
    return None


def budget_s(start: Pose, goal: Goal, params: lp.PlannerParams, dt_s: float) -> float:
    """The time a goal run is allowed after its first leg is sent (s): the planner's own time
    (:func:`planned_time_s`) plus :data:`BUDGET_SLACK_S` or a quarter of it, whichever is more.

    Args:
        start: the object's pose when standing (m, m, rad).
        goal: the goal run.
        params: the planner's parameters (limits, step period).
        dt_s: the controller's tick (s).

    Returns:
        The budget (s): ``goal.budget_s`` when given; :data:`MAX_PLAN_S` if the planner alone
        does not reach the goal within it.
    """
    if goal.budget_s is not None:
        return goal.budget_s
    planned = planned_time_s(start, goal, params, dt_s)
    if planned is None:
        return MAX_PLAN_S
    return planned + max(BUDGET_SLACK_S, BUDGET_SLACK_RATIO * planned)


def run_goal(goal: Goal, plant: "str | Plant" = "sim", setup: Setup | None = None,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """Run one goal through ``plant`` with the server's pair loop.

    Args:
        goal: the goal run (legs, budget).
        plant: a plant's name (``model``, ``sim``, ``mujoco``) or a plant.
        setup: the central modules' setup (default: the live server's for the plant).
        progress: ``progress(done, total)`` ticks.

    Returns:
        The goal's metrics: ``reached``, ``centre_err_m``, ``yaw_err_rad``, ``time_s``,
        ``fell``, ``min_zmp_margin_m``, ``zmp_inside_support_ratio``,
        ``max_abs_rel_disp_true_m``, ``arm_limit_ticks``, ``ik_failures`` and more, with the
        run's ``trace`` (path, planned path, ZMP margins, footsteps).
    """
    name = plant if isinstance(plant, str) else getattr(plant, "name", "plant")
    setup = setup or scenario_setup(name)
    p = make_plant(plant, setup, (0.0, 0.0)) if isinstance(plant, str) else plant
    ctrl = PairController(setup)
    start = tuple(setup.start_pose)
    targets = goal.poses(start)
    final = targets[-1]
    period = p.period_s
    budget = budget_s(start, goal, ctrl.pparams, period)
    k_total = int(math.ceil((STAND_S + budget + SETTLE_S) / period))
    sends = [(STAND_S + t, lp.GoalCommand(*pose)) for (t, _), pose in zip(goal.legs, targets)]
    trace = RunTrace()
    state = {"leg": 0, "reached_s": None, "t": 0.0}
    stop_on_fall = ends_on_fall(p)

    def schedule(t_s: float, c: PairController):
        state["t"] = t_s
        leg = state["leg"]
        if leg < len(sends) and t_s >= sends[leg][0]:
            state["leg"] = leg + 1
            return sends[leg][1]
        return None

    def observe(pl: Plant, truth: Truth) -> bool:
        t_s = state["t"] + period
        trace.record(truth, ctrl, t_s)
        if stop_on_fall and trace.fell:
            return True
        if state["leg"] == len(sends) and state["reached_s"] is None \
                and (ctrl.goal_reached or ctrl.goal_missed_by is not None):
            state["reached_s"] = t_s                       # closed: at the goal, or missed
        if state["reached_s"] is not None:
            return t_s >= state["reached_s"] + SETTLE_S
        return t_s >= STAND_S + budget                     # out of time

    run = drive_pair(p, ctrl, k_total, schedule, observe, progress)
    truth = p.truth()
    pose = object_pose(truth)
    m = run_metrics(p, run, trace)
    reached_s = state["reached_s"] if run.error is None else None
    feet = true_feet(truth) if reached_s is not None else None      # standing at the goal
    feet_err = feet_error(ctrl.plan.start.feet, feet) if feet is not None else (None, None)
    if feet_err[0] is not None and m["max_feet_err_m"] is not None:     # the end counts too
        m["max_feet_err_m"] = max(m["max_feet_err_m"], feet_err[0])
        m["max_feet_yaw_err_rad"] = max(m["max_feet_yaw_err_rad"], feet_err[1])
    if run.ended_by != "observe":
        ended = run.ended_by                # duration (the last tick), controller, robot
    elif reached_s is not None:
        ended = "missed" if ctrl.goal_missed_by is not None else "reached"
    else:
        ended = "fell" if stop_on_fall and trace.fell else "timeout"
    return {
        "goal": goal.name, "plant": name,
        "reached": reached_s is not None,
        "centre_err_m": math.hypot(pose[0] - final[0], pose[1] - final[1]),
        "yaw_err_rad": abs(relative_pose(final, pose)[2]),
        "time_s": None if reached_s is None else reached_s - STAND_S,
        **m,
        "goal_pose": list(final),
        "legs": [[STAND_S + t, *q] for (t, _), q in zip(goal.legs, targets)],
        "fell_at_s": trace.fell_at_s,
        "final_pose": list(pose), "planned_pose": list(ctrl.plan.start.pose),
        "final_feet_err_m": feet_err[0], "final_feet_yaw_err_rad": feet_err[1],
        "planner_status": ctrl.plan.status.value, "goal_corrections": ctrl.goal_corrections,
        "goal_missed_by": None if ctrl.goal_missed_by is None else list(ctrl.goal_missed_by),
        "budget_s": budget, "ended_by": ended,
        "error": run.error,
        "duration_s": float(run.t_s[-1]) if len(run.t_s) else 0.0,
        "sim_wall_s": run.wall_s,
        "trace": trace.as_dict(),
    }


def check(results: list[dict], plant: str, targets: tuple[Target, ...] = TARGETS,
          key: str = "goal") -> dict:
    """Which runs meet each target that applies to ``plant``.

    Args:
        results: per-run metrics (:func:`run_goal` or :func:`server.runs.walk_run.run_walk`).
        plant: the plant's name (some targets hold for one plant only).
        targets: the targets to check.
        key: the runs' name key.

    Returns:
        ``{"targets": {label: {"metric", "op", "value", "pass": [...], "fail": [...]}},
        "all_met": bool}``.
    """
    out = {}
    ok = True
    for tg in targets:
        if not tg.applies(plant):
            continue
        passed = [r[key] for r in results if tg.met(r.get(tg.metric))]
        failed = [r[key] for r in results if not tg.met(r.get(tg.metric))]
        ok = ok and not failed
        out[tg.label()] = {"metric": tg.metric, "op": tg.op, "value": tg.value,
                           "pass": passed, "fail": failed}
    return {"targets": out, "all_met": ok}


def select_goals(names: str | None) -> tuple[Goal, ...]:
    """The goals named in ``names`` (comma-separated; None: all). ValueError on unknown."""
    if not names:
        return GOALS
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    unknown = [n for n in wanted if n not in GOAL_NAMES]
    if unknown:
        raise ValueError(f"unknown goal(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(GOAL_NAMES)}")
    return tuple(g for g in GOALS if g.name in wanted)


def with_sets(goals: tuple[Goal, ...], sets: dict[str, str]) -> tuple[Goal, ...]:
    """``goals`` with ``--set`` values: ``budget_s`` (every goal's time budget, s)."""
    unknown = [k for k in sets if k != "budget_s"]
    if unknown:
        raise ValueError(f"goals: unknown --set key(s) {', '.join(unknown)}; choose from "
                         f"budget_s")
    if "budget_s" not in sets:
        return goals
    budget = float(sets["budget_s"])
    if not (math.isfinite(budget) and budget > 0.0):
        raise ValueError(f"goals: budget_s must be a positive number of seconds; got {budget}")
    return tuple(dataclasses.replace(g, budget_s=budget) for g in goals)


# --- velocity walks -------------------------------------------------------------------------
