"""The global planner (Fig. 3): a path of the pair's footprint (both robots and the object,
§2) through a world, as waypoints of the object's centre that the local planner walks with
goal commands one after another (§3.2).

Anytime: a first path from a guided try — the pair's fastest motions along a 2-D path through
the middle of the passages (:mod:`controller.global_planner_guide`) — or, when that fails, a
weighted hybrid A* over motion primitives sized from the step limits
(:mod:`controller.global_planner_search`); then made quicker to walk while time allows
(:mod:`controller.global_planner_improve`), each change kept only when its walk keeps the
clearance and takes less time. Every pose the pair walks through, interpolated within each
step, is checked (:mod:`controller.global_planner_check`); a pose is accepted with
``clearance_m`` plus half the sampling distance, so the poses between two samples keep
``clearance_m`` too (the start and the goal may be nearer: the path keeps what they have).
docs/global-planner.md.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from controller.footprint import FootprintParams
from controller.global_planner_check import FootprintChecker
from controller.global_planner_guide import guided_path, straighten
from controller.global_planner_improve import improve, merge_runs
from controller.global_planner_search import (
    CostToGo,
    Primitive,
    SearchResult,
    hybrid_astar,
    make_primitives,
    torsos_connected,
)
from controller.global_planner_walk import interpolate, length_and_turn, path_walk, segment_steps
from controller.obstacles import Pose, relative_pose
from controller.params import check_range
from controller.planner import max_pair_turn_rad
from controller.planner_types import PlannerParams
from controller.world import World

GOAL_IN_COLLISION = "goal in collision"
GOAL_OUTSIDE = "goal outside the bounds"
START_IN_COLLISION = "start in collision"
START_OUTSIDE = "start outside the bounds"
NO_WAY = "no way through"
REPORT_MOVE_M = 0.005          # sampling of the reported min_clearance_m (m of motion)
DIRECT_CONNECT_M = 1.5         # the goal is tried by one turning walk from this near (m)


@dataclass(frozen=True)
class GlobalPlannerParams:
    """The global planner's settings. ``planner``: the local planner's formation and step
    limits (the server's: ``Setup.planner_params()``); ``clearance_m``: kept between the
    footprint and every obstacle and wall; ``sample_move_m``: the most any footprint point
    moves between two checked poses; ``resolution_m`` and ``heading_bins``: the search's
    cells; primitives of ``forward_steps`` steps at ``max_advance_m`` along the axis,
    ``sideways_steps`` at ``max_lateral_m`` sideways, turns of one heading bin; ``weight``:
    the first search's A* weight; ``time_budget_s``: the anytime improvement's whole budget
    (s, from the call); ``first_path_limit_s``: the most the first search may take before
    "no way through"; ``segment_cost_steps``: the cost of one more waypoint (steps)."""

    planner: PlannerParams
    clearance_m: float = 0.05
    sample_move_m: float = 0.02
    resolution_m: float = 0.05
    heading_bins: int = 32
    forward_steps: int = 3
    sideways_steps: int = 4
    weight: float = 2.5
    time_budget_s: float = 0.5
    first_path_limit_s: float = 5.0
    segment_cost_steps: float = 1.0
    footprint: FootprintParams | None = field(default=None)

    def __post_init__(self) -> None:
        o = "GlobalPlannerParams"
        if not isinstance(self.planner, PlannerParams):
            raise ValueError(f"{o}.planner must be a PlannerParams")
        if self.footprint is None:
            object.__setattr__(self, "footprint", FootprintParams.from_planner(self.planner))
        elif not isinstance(self.footprint, FootprintParams):
            raise ValueError(f"{o}.footprint must be a FootprintParams or None")
        for name, lo, hi in (("clearance_m", 0.0, 1.0), ("sample_move_m", 1e-3, 0.2),
                             ("resolution_m", 0.01, 1.0), ("weight", 1.0, 10.0),
                             ("time_budget_s", 0.0, 60.0), ("first_path_limit_s", 0.01, 600.0),
                             ("segment_cost_steps", 0.0, 100.0)):
            check_range(o, name, getattr(self, name), lo, hi)
        for name, lo, hi in (("heading_bins", 4, 256), ("forward_steps", 1, 50),
                             ("sideways_steps", 1, 50)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"{o}.{name} must be an integer in [{lo}, {hi}]; got {v!r}")

    @property
    def margin_m(self) -> float:
        """Added to the clearance at each checked pose: half the sampling distance (m)."""
        return 0.5 * self.sample_move_m

    @property
    def step_period_s(self) -> float:
        return self.planner.gait.step_period_s


@dataclass(frozen=True)
class GlobalPlan:
    """A global path: ``path`` the waypoints (start first, goal last; object centre, m, m,
    rad), its length (m) and total turn (rad) as walked, the planning time (s), the least
    clearance (m) over every walked pose, ``reason`` when none was found ("goal in collision
    (bench)", "goal outside the bounds", "start in collision (wall)", "no way through");
    ``first_path_s`` when the first path was found (s), ``walk_time_s`` the walking time (s),
    ``expansions`` the hybrid A*'s (0: the guided try found it), ``first_walk_time_s`` the
    first path's walking time (s; the anytime improvement's gain is the difference)."""

    found: bool
    path: tuple[Pose, ...]
    length_m: float
    turn_rad: float
    plan_time_s: float
    min_clearance_m: float
    reason: str = ""
    first_path_s: float = math.nan
    walk_time_s: float = math.nan
    expansions: int = 0
    first_walk_time_s: float = math.nan


def plan_to_json(plan: GlobalPlan) -> dict:
    """The plan as JSON (``path`` as [x, y, yaw] lists, NaN as null)."""
    def num(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None
    return {"found": plan.found, "path": [[float(v) for v in p] for p in plan.path],
            "length_m": num(plan.length_m), "turn_rad": num(plan.turn_rad),
            "plan_time_s": num(plan.plan_time_s), "min_clearance_m": num(plan.min_clearance_m),
            "reason": plan.reason, "first_path_s": num(plan.first_path_s),
            "walk_time_s": num(plan.walk_time_s), "expansions": plan.expansions,
            "first_walk_time_s": num(plan.first_walk_time_s)}


def _pose(p: object, what: str) -> Pose:
    try:
        x, y, yaw = (float(v) for v in p)             # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"plan_path: {what} must be (x m, y m, yaw rad); got {p!r}") from None
    if not all(map(math.isfinite, (x, y, yaw))):
        raise ValueError(f"plan_path: {what} must be finite; got {p!r}")
    return (x, y, yaw)


class _Planning:
    """One planning call's state: the checker, the thresholds and the walk of a segment."""

    def __init__(self, world: World, start: Pose, goal: Pose, params: GlobalPlannerParams):
        self.p = params
        self.start, self.goal = start, goal
        self.checker = FootprintChecker(world, params.footprint, params.clearance_m
                                        + params.margin_m)
        self.required = params.clearance_m + params.margin_m
        self.reach = params.footprint.radius_m
        self.turn_step = max_pair_turn_rad(params.planner)
        self.start_clear = self.checker.clearance(start)
        self.goal_clear = self.checker.clearance(goal)

    def segment_ok(self, a: Pose, b: Pose) -> tuple[bool, int]:
        """Whether the walk a → b keeps the clearance, and its steps."""
        try:
            steps = segment_steps(a, b, self.p.planner)
        except ValueError:
            return False, 0
        samples = interpolate(steps, self.p.sample_move_m, self.reach)[1:]
        ok = self.checker.valid(samples)
        if not ok.all():
            need = self.required        # the start's and goal's own clearance, if less
            if a == self.start:
                need = min(need, self.start_clear)
            if b == self.goal:
                need = min(need, self.goal_clear)
            if need >= self.required or (self.checker.clearances(samples[~ok]) < need).any():
                return False, 0
        return True, len(steps) - 1

    @property
    def planner(self) -> PlannerParams:
        """The local planner's parameters."""
        return self.p.planner

    def cost(self, steps: int) -> float:
        return (steps + self.p.segment_cost_steps) * self.p.step_period_s

    def legs(self, a: Pose, b: Pose, direct: bool = True) -> list[list[Pose]]:
        """Ways from ``a`` to ``b``, as the waypoints after ``a``: one goal command (a pure move
        when a → b is one: a translation at a constant heading, a turn in place), turn then
        walk, walk then turn, and turn to walk along the object's axis, walk, turn (without the
        one goal command that turns while it walks unless ``direct``)."""
        rel = relative_pose(a, b)
        if abs(rel[2]) < 1e-9 or math.hypot(rel[0], rel[1]) < 1e-9:
            return [[b]]
        out = [[b]] if direct else []
        out += [[(a[0], a[1], b[2]), b], [(b[0], b[1], a[2]), b]]
        heading = math.atan2(b[1] - a[1], b[0] - a[0])
        for yaw in (heading, heading + math.pi):
            yaw = a[2] + relative_pose(a, (a[0], a[1], yaw))[2]
            out.append([(a[0], a[1], yaw), (b[0], b[1], yaw), b])
        return out

    def walk_ok(self, a: Pose, legs: list[Pose]) -> tuple[bool, float]:
        """Whether walking ``legs`` from ``a`` keeps the clearance, and its cost (s)."""
        total = 0.0
        for u, v in zip([a] + legs[:-1], legs):
            ok, n = self.segment_ok(u, v)
            if not ok:
                return False, math.inf
            total += self.cost(n)
        return True, total

    def connect(self, pose: Pose) -> list[Pose] | None:
        """Waypoints after ``pose`` to the goal (:meth:`legs`; turning while walking only within
        DIRECT_CONNECT_M of it), the cheapest by estimate that keeps the clearance, or None."""
        near = math.dist(pose[:2], self.goal[:2]) <= DIRECT_CONNECT_M
        options = sorted(self.legs(pose, self.goal, direct=near),
                         key=lambda legs: self.estimate(pose, legs))
        for legs in options:                # the cheapest first: the first that keeps it
            if self.walk_ok(pose, legs)[0]:
                return legs
        return None

    def estimate(self, a: Pose, legs: list[Pose]) -> float:
        """A quick estimate of the walking time of pure-move ``legs`` from ``a`` (s)."""
        p = self.p.planner
        steps = 0.0
        for u, v in zip([a] + legs[:-1], legs):
            dx, dy, dth = relative_pose(u, v)
            steps += max(abs(dx) / p.max_advance_m, abs(dy) / p.max_lateral_m,
                         abs(dth) / self.turn_step) + self.p.segment_cost_steps
        return steps * self.p.step_period_s


def _refused(reason: str, t0: float, clearance: float) -> GlobalPlan:
    return GlobalPlan(False, (), math.nan, math.nan, time.perf_counter() - t0, clearance,
                      reason)


def plan_path(world: World, start: Pose, goal: Pose, params: GlobalPlannerParams, *,
              time_budget_s: float | None = None) -> GlobalPlan:
    """Plan the pair's path from ``start`` to ``goal`` (object centre poses, m, m, rad).

    Args:
        world: the room.
        start: where the pair is.
        goal: where the object should go.
        params: the planner's settings.
        time_budget_s: the anytime budget (s); None: ``params.time_budget_s``. The first path
            is returned whatever the budget; the rest improves it.
    Returns:
        The :class:`GlobalPlan`; ``found`` false with ``reason`` when there is no path.
    Raises:
        ValueError: a pose is not three finite numbers, or the budget is not in [0, 60] s.
    """
    t0 = time.perf_counter()
    start, goal = _pose(start, "start"), _pose(goal, "goal")
    budget = params.time_budget_s if time_budget_s is None else time_budget_s
    check_range("plan_path", "time_budget_s", budget, 0.0, 60.0)
    run = _Planning(world, start, goal, params)
    ck = run.checker
    if not ck.in_bounds(goal):
        return _refused(GOAL_OUTSIDE, t0, run.goal_clear)
    if run.goal_clear < params.clearance_m:
        return _refused(f"{GOAL_IN_COLLISION} ({ck.blame(goal, params.clearance_m)})", t0,
                        run.goal_clear)
    if not ck.in_bounds(start):
        return _refused(START_OUTSIDE, t0, run.start_clear)
    if run.start_clear < 0.0:
        return _refused(f"{START_IN_COLLISION} ({ck.blame(start, 0.0)})", t0, run.start_clear)
    p = params
    primitives = _primitives(p)
    turn_step = max_pair_turn_rad(p.planner)
    fastest = math.hypot(p.planner.max_advance_m, p.planner.max_lateral_m) / p.step_period_s
    disc = 0.5 * min(p.footprint.object_along_m, p.footprint.object_across_m) + p.clearance_m
    body = 0.5 * min(p.footprint.body_width_m, p.footprint.body_depth_m) + run.required
    if not torsos_connected(ck, start, goal, p.footprint.distance_m, body,
                            0.5 * p.resolution_m):
        return _refused(f"{NO_WAY} (no passage wide enough for a robot)", t0, math.nan)
    ctg = CostToGo(ck, goal, p.resolution_m, disc, fastest)
    if not math.isfinite(ctg.seconds(start[0], start[1])):
        return _refused(f"{NO_WAY} (no passage wide enough for the object's centre)", t0,
                        math.nan)
    guide = ctg.guide(start[0], start[1])
    first = None
    if guide is not None:
        guide[0], guide[-1] = start[:2], goal[:2]
        turn_radius = run.reach + run.required

        def can_turn(pts: np.ndarray) -> np.ndarray:
            return ck.disc_free(pts[:, 0], pts[:, 1], turn_radius)
        guide, turnable = straighten(guide, can_turn(guide), ctg.room_at, can_turn,
                                     p.resolution_m, run.reach)
        first = guided_path(run, start, guide, turnable)
    if first is not None:
        found = SearchResult(first, 0, time.perf_counter() - t0, False)
    else:
        found = hybrid_astar(ck, start, goal, primitives, ctg, run.connect, weight=p.weight,
                             resolution_m=p.resolution_m, heading_bins=p.heading_bins,
                             step_period_s=p.step_period_s,
                             turn_rate_rad_s=turn_step / p.step_period_s,
                             deadline=t0 + p.first_path_limit_s)
    if found.path is None:
        why = "every reachable pose searched" if found.exhausted else \
            f"none found in {p.first_path_limit_s:g} s"
        return _refused(f"{NO_WAY} ({why})", t0, math.nan)
    first_s = time.perf_counter() - t0
    path = merge_runs(found.path)
    first_walk_s = (len(path_walk(path, p.planner)) - 1) * p.step_period_s
    path = improve(run, path, t0 + budget)
    return _report(run, path, t0, first_s, found.expansions, first_walk_s)


@functools.lru_cache(maxsize=16)
def _primitives(p: GlobalPlannerParams) -> tuple[Primitive, ...]:
    return make_primitives(p.planner, p.forward_steps * p.planner.max_advance_m,
                           p.sideways_steps * p.planner.max_lateral_m,
                           2.0 * math.pi / p.heading_bins, p.sample_move_m,
                           p.footprint.radius_m)


def _report(run: _Planning, path: list[Pose], t0: float, first_s: float,
            expansions: int, first_walk_s: float) -> GlobalPlan:
    walk = path_walk(path, run.p.planner)
    dense = interpolate(walk, REPORT_MOVE_M, run.reach)
    length, turn = length_and_turn(walk)
    clearance = float(run.checker.clearances(dense).min())
    return GlobalPlan(True, tuple(tuple(map(float, q)) for q in path), length, turn,
                      time.perf_counter() - t0, clearance, "", first_s,
                      (len(walk) - 1) * run.p.step_period_s, expansions, first_walk_s)
