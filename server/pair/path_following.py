"""A global path followed live (Fig. 3: "the local planner provides a high-level command to the
humanoid robots to follow the desired global plan"): a pose goal in a world is planned by the
global planner (:func:`controller.global_planner.plan_path`) off the tick, in a planning
process of its own (:mod:`server.pair.path_planning`; the newest request wins), then walked
waypoint by waypoint through the local planner, one :class:`~controller.planner.GoalCommand`
per waypoint, aimed in the plan's frame from the measured pose (:attr:`PathFollower.drift`).

The waypoint walked to changes once the pair is committed to stand on it (the configuration
after its last begun step is the waypoint): each segment is then walked from its waypoint, the
steps the global planner checked and costed (:mod:`controller.global_walk`). The
local planner's obstacle check (``World.obstacle_map()``, passed with every replan) stays the
last guard: a step that would hit an obstacle stops the pair (``BLOCKED``), and the follower
then replans from where the pair stands. A changed world (an obstacle added or moved) replans
from the committed configuration while the pair walks on the old path; a path that no longer
exists stops the pair with the planner's reason.

:class:`PathFollower` is used the same way by the live loop (``server.live.loop``) and the
in-process runs (``server.runs.door_run``): each tick, :meth:`PathFollower.command` says which
command the controller should plan with now (None: keep the current one).
"""

from __future__ import annotations

import logging
import math
from typing import Any, Callable

from controller import planner as lp
from controller.footprint import FootprintParams
from controller.global_planner import GlobalPlannerParams, plan_path
from controller.obstacles import EMPTY_MAP, ObstacleMap, Pose, compose_pose, relative_pose
from controller.world import World
from server.pair.goal_closing import measured_object_pose
from server.pair.path_planning import PlanRequest, Worker

log = logging.getLogger("tandem.server")

STATES = ("idle", "planning", "following", "blocked", "no_path", "reached")
PLAN_BUDGET_S = 0.5          # the global planner's anytime budget per request (s)
DRIFT_GAIN = 0.5             # how much of a fresh drift measurement is taken in per step
REAIM_M, REAIM_RAD = 0.005, 0.005   # a waypoint is re-aimed when its aim moved more than this
# the clearance planned for: the target 0.03 m plus the walking pair's sway about its planned
# poses, 5-7 cm (docs/global-planner.md, "Followed live")
FOLLOW_CLEARANCE_M = 0.09


def follow_params(setup) -> GlobalPlannerParams:
    """The global planner's parameters for the pair of ``setup`` (a ``Setup``): its local
    planner, the footprint with the robots' torsos L apart (where they walk; the planner's
    ``distance_m`` is the feet's spacing, a little less), :data:`FOLLOW_CLEARANCE_M`."""
    pp = setup.planner_params()
    fp = FootprintParams(setup.pair.distance_m, pp.object_along_m, pp.object_across_m)
    return GlobalPlannerParams(planner=pp, clearance_m=FOLLOW_CLEARANCE_M, footprint=fp)


def committed_pose(plan: lp.LocalPlan, t_s: float) -> Pose:
    """Where the pair stands once the steps it has begun are done (m, m, rad): the
    configuration after its last step with ``t_start_s`` ≤ ``t_s``, else the plan's start."""
    begun = [s for s in plan.steps if s.t_start_s <= t_s]
    return tuple(begun[-1].after.pose) if begun else tuple(plan.start.pose)


def next_pose(plan: lp.LocalPlan, t_s: float) -> Pose:
    """Where the pair stands after its next step (m, m, rad): the configuration after its
    first step not yet begun (the step will have begun by the time a replan is there), else
    :func:`committed_pose`."""
    ahead = [s for s in plan.steps if s.t_start_s > t_s]
    if ahead and not ahead[0].closing:
        return tuple(ahead[0].after.pose)
    return committed_pose(plan, t_s)


def at_waypoint(pose: Pose, waypoint: Pose, params: lp.PlannerParams) -> bool:
    """Whether ``pose`` is at ``waypoint`` within the local planner's goal tolerance (where a
    goal command to it would stop)."""
    d = relative_pose(pose, waypoint)
    return math.hypot(d[0], d[1]) <= params.goal_tolerance_m and \
        abs(d[2]) <= params.goal_tolerance_rad


def _nearest(poses: list[Pose], at: Pose) -> int:
    """The index of the path pose nearest ``at`` (position, then heading)."""
    def cost(p: Pose) -> float:
        d = relative_pose(at, p)
        return math.hypot(d[0], d[1]) + 0.1 * abs(d[2])
    return min(range(len(poses)), key=lambda i: cost(poses[i]))


class PathFollower:
    """The global path of the current pose goal in the current world, and its waypoint.

    Args:
        world: the world planned in (None: no world, goals go straight to the local planner).
        planner_params: the local planner's limits (one step's reach).
        params: the global planner's parameters.
        budget_s: the global planner's anytime budget per request (s).
        plan: the planning function (default :func:`controller.global_planner.plan_path`).
    """

    def __init__(self, world: World | None, planner_params: lp.PlannerParams,
                 params: GlobalPlannerParams | None = None, budget_s: float = PLAN_BUDGET_S,
                 plan: Callable[..., Any] = plan_path) -> None:
        self.planner_params = planner_params
        self.params = params or GlobalPlannerParams(planner=planner_params)
        self._worker = Worker(plan, budget_s, self.params)
        self._seq = 0
        self.world: World | None = None
        self.obstacles: ObstacleMap = EMPTY_MAP
        self.revision = 0
        self.path_revision = 0               # the world revision the path was planned in
        self.goal: Pose | None = None
        self.result: Any = None              # the GlobalPlan followed (or the last refused)
        self.poses: list[Pose] = []
        self.index = 0
        self.state = "idle"
        self.reason = ""
        self.replans = 0
        self._current: lp.GoalCommand | None = None
        # D = measured ∘ planned⁻¹: the plan's frame in the world, measured once per step
        self.drift: Pose = (0.0, 0.0, 0.0)
        self._drift_step = -1
        self._last_aimed = False             # the path's last pose is commanded
        self._pending: PlanRequest | None = None
        self.events: list[str] = []          # what the operator should be told (taken by the loop)
        if world is not None:
            self.set_world(world, None)

    def start(self) -> None:
        """Start the planning process before the first goal (a world is loaded)."""
        self._worker.start()

    # --- inputs ----------------------------------------------------------------------------
    def set_world(self, world: World, at: Pose | None, why: str = "the world changed") -> None:
        """Plan in ``world`` from now on; a path being followed is replanned from ``at``
        (where the pair will stand after its next step, :func:`next_pose`; None: not
        walking)."""
        self.world, self.obstacles = world, world.obstacle_map()
        self.revision += 1
        self._worker.start()
        if self.goal is not None and at is not None and self.state not in ("idle", "reached"):
            self._request(self.to_world(at), why)

    def set_goal(self, goal: Pose, at: Pose) -> None:
        """A new pose goal: plan from ``at`` (the pair's committed pose, plan frame); the
        pair stands until the path is there."""
        self.goal = goal
        self.poses, self.index, self._current, self.result = [], 0, None, None
        self._request(self.to_world(at), "new goal")

    def cancel(self) -> None:
        """No goal any more (a velocity command, a stop, an e-stop, a reset)."""
        self.goal, self.poses, self.index, self._current = None, [], 0, None
        self._pending = None
        self.state, self.reason = "idle", ""

    @property
    def active(self) -> bool:
        """Whether a goal is being planned or followed."""
        return self.goal is not None and self.state in ("planning", "following", "blocked")

    def _request(self, at: Pose, why: str) -> None:
        self._seq += 1
        self._pending = PlanRequest(self._seq, self.world, tuple(map(float, at)), self.goal, why,
                                    self.revision)
        if why == "new goal" or self.state not in ("following", "blocked"):
            self.state = "planning"       # (following and blocked go on until the new path)
        self._worker.submit(self._pending)

    # --- the tick ----------------------------------------------------------------------------
    def command(self, plan: lp.LocalPlan, t_s: float,
                measure: Callable[[], Pose | None] | None = None) -> lp.Command | None:
        """The command to plan with this tick (None: keep the current one).

        Args:
            plan: the local plan of the last tick.
            t_s: now (s, the controller's clock).
            measure: the object's measured pose now (world), called once per step (~2 ms);
                None, or returning None: not known, the plan's odometry is the world.
        Returns:
            A stop while the first path of a goal is being planned or when none exists, the
            waypoint's goal when it changes, else None.
        """
        if self.goal is None:
            return None
        self._measure_drift(plan, t_s, measure)
        done = self._worker.take()
        if done is not None and self._pending is not None and done[0].seq == self._pending.seq:
            self._pending = None
            return self._install(done[0], done[1], plan, t_s)
        if self.state == "planning":
            return None if isinstance(self._current, lp.StopCommand) else self._stop()
        if self.state == "blocked":
            return None                 # the local planner's closing step stops the pair
        if self.state != "following" or not self.poses:
            return None
        if plan.status is lp.PlannerStatus.BLOCKED and self._pending is None:
            why = plan.refusals[0].reason if plan.refusals else "a step hits an obstacle"
            self.state, self.reason = "blocked", why
            self._tell(f"path blocked: {why}; replanning from where the pair stands")
            self._request(self.to_world(committed_pose(plan, t_s)), "blocked")
            return None
        if plan.status is lp.PlannerStatus.GOAL_REACHED and self.index == len(self.poses) - 1:
            self.state = "reached"
            return None
        return self._aim(committed_pose(plan, t_s))

    def steer(self, ctrl, states, t_s: float) -> list[str]:
        """One tick of following, as the live loop and the in-process runs do it: this tick's
        command (:meth:`command`) set on ``ctrl`` when it changes, the last waypoint closed on
        the measured pose (:attr:`close_on`).

        Args:
            ctrl: the pair's :class:`~server.pair.controller.PairController`.
            states: both robots' latest states (the object's measured pose, once per step).
            t_s: now (s, the controller's clock).
        Returns:
            What the operator should be told since the last tick (blocked, no path).
        """
        cmd = self.command(ctrl.plan, t_s,
                           lambda: measured_object_pose(states, ctrl.estimator()))
        if cmd is not None:
            ctrl.set_command(cmd, self.close_on)
        return self.take_events()

    def _stop(self) -> lp.StopCommand:
        self._current = lp.StopCommand()          # type: ignore[assignment]
        return self._current

    def _install(self, job: PlanRequest, result: Any, plan: lp.LocalPlan,
                 t_s: float) -> lp.Command | None:
        self.result, self.path_revision = result, job.revision
        if isinstance(result, Exception) or not getattr(result, "found", False):
            reason = str(result) if isinstance(result, Exception) else \
                (getattr(result, "reason", "") or "no way through")
            self.state, self.reason, self.poses = "no_path", reason, []
            self._tell(f"no path to ({job.goal[0]:.2f}, {job.goal[1]:.2f}): {reason}; the "
                       "pair stops")
            return self._stop()
        self.poses = [tuple(map(float, p)) for p in result.path]
        if job.why != "new goal":
            self.replans += 1
            log.info("replanned (%s) in %.3f s: %.2f m", job.why, result.plan_time_s,
                     result.length_m)
        self.state, self.reason = "following", ""
        at = committed_pose(plan, t_s)
        self.index = _nearest(self.poses, self.to_world(at))   # the start: the next step's end
        self._last_aimed = False
        if self.index < len(self.poses) - 1 and at_waypoint(
                at, self.to_plan(self.poses[self.index]), self.planner_params):
            self.index += 1
        self._current = None
        return self._aim(at)

    def _aim(self, at: Pose) -> lp.Command | None:
        """The waypoint's goal in the plan's frame (:meth:`to_plan`): the next path pose once
        the pair is committed to stand at the current one's aim (the step landing on it has
        begun), so each segment is walked from its waypoint as the global planner checked
        it; re-aimed when the measured drift moved it; None when it is already commanded."""
        last = len(self.poses) - 1
        cur = self._current
        if isinstance(cur, lp.GoalCommand) and self.index < last and at_waypoint(
                at, (cur.x_m, cur.y_m, cur.yaw_rad), self.planner_params):
            self.index += 1
        target = self.to_plan(self.poses[self.index])
        if isinstance(cur, lp.GoalCommand):
            if self.index == last and self._last_aimed:
                return None        # the goal's closing on the measured pose takes over
            d = relative_pose((cur.x_m, cur.y_m, cur.yaw_rad), target)
            if math.hypot(d[0], d[1]) <= REAIM_M and abs(d[2]) <= REAIM_RAD:
                return None
        self._current = lp.GoalCommand(*target)
        self._last_aimed = self.index == last
        return self._current

    @property
    def close_on(self) -> lp.GoalCommand | None:
        """The goal the measured pose must reach once the plan stands at its aim: the path's
        last pose (world) while it is walked to; None before."""
        if self.poses and self.index == len(self.poses) - 1:
            return lp.GoalCommand(*self.poses[-1])
        return None

    def to_plan(self, pose: Pose) -> Pose:
        """A world pose in the plan's frame (``D⁻¹ ∘ pose``, :attr:`drift`)."""
        return relative_pose(self.drift, pose)

    def to_world(self, pose: Pose) -> Pose:
        """A pose of the plan's frame in the world (``D ∘ pose``)."""
        return compose_pose(self.drift, pose)

    def _measure_drift(self, plan: lp.LocalPlan, t_s: float,
                       measure: Callable[[], Pose | None] | None) -> None:
        """Once per step, half-way through its double support (the sway then crosses the
        pair's line), the measured pose against the configuration the step starts from."""
        if measure is None:
            return
        begun = [s for s in plan.steps if s.t_start_s <= t_s]
        if not begun or begun[-1].index == self._drift_step:
            return
        step = begun[-1]
        if t_s < 0.5 * (step.t_start_s + step.lift_s):
            return
        self._drift_step = step.index
        measured = measure()
        if measured is None:
            return
        fresh = compose_pose(measured, relative_pose(step.before.pose, (0.0, 0.0, 0.0)))
        d = relative_pose(self.drift, fresh)
        self.drift = compose_pose(self.drift, tuple(DRIFT_GAIN * v for v in d))

    def _tell(self, text: str) -> None:
        log.warning(text)
        self.events.append(text)

    def take_events(self) -> list[str]:
        """What happened since the last call that the operator should see (blocked, no path)."""
        out, self.events = self.events, []
        return out

    def wait_idle(self, timeout_s: float = 30.0) -> bool:
        """Wait for the planning worker (in-process runs only; the live tick never waits)."""
        return self._worker.wait_idle(timeout_s)

    def planned(self) -> Any:
        """The plan made but not yet taken by a tick (a ``GlobalPlan``), or None."""
        done = self._worker.peek()
        return None if done is None else done[1]

    def close(self) -> None:
        self._worker.close()

    # --- what is published -------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The fields of a ``PathInfo`` message (robots.wire.schemas) for the current path."""
        r = self.result
        found = bool(getattr(r, "found", False)) and self.state in ("following", "blocked",
                                                                     "reached", "planning")
        return {"state": self.state, "goal_pose": self.goal, "found": found,
                "poses": _decimated(self.poses, 128) if found else [],
                "length_m": float(getattr(r, "length_m", 0.0) or 0.0) if found else 0.0,
                "turn_rad": float(getattr(r, "turn_rad", 0.0) or 0.0) if found else 0.0,
                "plan_time_s": float(getattr(r, "plan_time_s", 0.0) or 0.0)
                if r is not None and not isinstance(r, Exception) else 0.0,
                "min_clearance_m": _finite(getattr(r, "min_clearance_m", None)) if found else None,
                "waypoint": self.index, "reason": self.reason[:256],
                "world_revision": self.path_revision}


def _decimated(poses: list[Pose], n: int) -> list[Pose]:
    """At most ``n`` of ``poses``, the first and the last kept, evenly spread."""
    if len(poses) <= n:
        return list(poses)
    step = (len(poses) - 1) / (n - 1)
    return [poses[round(k * step)] for k in range(n)]


def _finite(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None
