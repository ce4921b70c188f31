"""What the MPC needs from a local plan (§6, §7): both robots' footsteps, support phases, and
ZMP references with support-polygon bounds sampled on the control grid in the layout of
footsteps.ReferenceTrack (zmp_ref_m[k, robot, axis], zmp_min_m, zmp_max_m, double_support).

Same conventions as footsteps.plan_pace_walk: in double support the ZMP reference moves from
the previous stance sole's centre to the next one and the bound is the hull of both soles; in
single support it sits at the stance sole's centre, bounded by that sole. Beyond the last
planned step the feet are taken to close (a safe assumption past the receding horizon).
"""

from __future__ import annotations

import numpy as np

from controller.footsteps import (
    Footstep,
    ReferenceTrack,
    SupportPhase,
    WalkPlan,
    interpolate_zmp,
    sample_plan,
    sole_center,
    soles_hull,
)
from controller.params import check_range
from controller.ref_kernels import sample_knots
from controller.planner import SIDES, LocalPlan, PlannerParams, swing_side


def footsteps(plan: LocalPlan) -> tuple[Footstep, ...]:
    """Every kept and planned landing of both robots, in time order."""
    out = []
    for s in plan.steps:
        for i in (0, 1):
            name = swing_side(i, s.side)
            x, y, yaw = s.after.feet[i][SIDES.index(name)]
            out.append(Footstep(i, name, x, y, yaw, s.lift_s, s.land_s))
    return tuple(out)


def _phase_knots(plan: LocalPlan, params: PlannerParams, t_end_s: float, i: int) -> list:
    """Robot ``i``'s support phases from ``plan.t_s`` to at least ``t_end_s`` as tuples
    (t_start, t_end, double support, soles, zmp_start, zmp_end), ``soles`` the ((ankle x, y,
    yaw), side) of the touching soles: :func:`support_phases` without making the polygons."""
    t_ds = params.gait.double_support_s
    feet = {s: plan.start.feet[i][k] for k, s in enumerate(SIDES)}

    def both() -> tuple:
        return (feet["left"], "left"), (feet["right"], "right")

    def mid() -> np.ndarray:
        return 0.5 * (sole_center(*feet["left"], "left") + sole_center(*feet["right"], "right"))

    zmp, t, knots = plan.start_zmp_m[i], plan.t_s, []
    for s in plan.steps:
        if s.t_start_s > t:
            knots.append((t, s.t_start_s, True, both(), zmp, zmp))
        swing = swing_side(i, s.side)
        stance = SIDES[1 - SIDES.index(swing)]
        target = sole_center(*feet[stance], stance)
        knots.append((s.t_start_s, s.lift_s, True, both(), zmp, target))
        knots.append((s.lift_s, s.land_s, False, ((feet[stance], stance),), target, target))
        feet[swing] = s.after.feet[i][SIDES.index(swing)]
        zmp, t = target, s.land_s
        if s.closing or s is plan.steps[-1]:   # beyond the last planned step: feet together
            together = mid()
            knots.append((t, t + t_ds, True, both(), zmp, together))
            zmp, t = together, t + t_ds
    knots.append((t, max(t, t_end_s), True, both(), zmp, zmp))
    return knots


def support_phases(plan: LocalPlan, params: PlannerParams,
                   t_end_s: float) -> tuple[tuple[SupportPhase, ...], ...]:
    """Both robots' support phases from ``plan.t_s`` to at least ``t_end_s`` (world times)."""
    def hull(soles) -> np.ndarray:
        return soles_hull(*((*map(float, pose), side) for pose, side in soles))

    return tuple(tuple(SupportPhase(t0, t1, ds, hull(soles), z0, z1)
                       for t0, t1, ds, soles, z0, z1 in _phase_knots(plan, params, t_end_s, i))
                 for i in (0, 1))


def zmp_reference(plan: LocalPlan, params: PlannerParams, period_s: float,
                  horizon_steps: int) -> ReferenceTrack:
    """``reference_track(..., bounds=False)`` from the phases' knots alone, without the support
    polygons: the ZMP references and support phases a tick needs when the ZMP is not
    constrained (the bounds are ∓inf)."""
    check_range("zmp_reference", "period_s", period_s, 1e-4, 1.0)
    t_end = plan.t_s + horizon_steps * period_s
    knots = _phase_knots(plan, params, t_end, 0)
    split = len(knots)
    knots += _phase_knots(plan, params, t_end, 1)
    rows = [(t0, t1, dbl, *z0, *z1) for t0, t1, dbl, _, z0, z1 in knots]
    ref, lo, hi, ds = sample_knots(np.array(rows, dtype=float), split, plan.t_s, period_s,
                                   horizon_steps + 1, params.gait.zmp_style == "staircase")
    return ReferenceTrack(period_s, ref, lo, hi, ds)


def reference_track(plan: LocalPlan, params: PlannerParams, period_s: float,
                    horizon_steps: int, bounds: bool = True,
                    phases: tuple[tuple[SupportPhase, ...], ...] | None = None) -> ReferenceTrack:
    """ZMP references and support bounds at t_k = plan.t_s + k·period_s, k = 0 … horizon_steps
    (``track.window(0, horizon_steps)`` is the MPC's preview), layout of ReferenceTrack.
    ``bounds=False`` skips the support-polygon chords; ``phases`` reuses support_phases'
    result for the same plan and span."""
    check_range("reference_track", "period_s", period_s, 1e-4, 1.0)
    span = horizon_steps * period_s
    if phases is None:
        phases = support_phases(plan, params, plan.t_s + span)
    track = sample_plan(WalkPlan((), phases, span), period_s, params.gait.zmp_style,
                        bounds=bounds, t0_s=plan.t_s)
    n = horizon_steps + 1
    return ReferenceTrack(period_s, track.zmp_ref_m[:n], track.zmp_min_m[:n],
                          track.zmp_max_m[:n], track.double_support[:n])
