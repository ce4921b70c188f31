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

from controller.footsteps import (Footstep, ReferenceTrack, SupportPhase, WalkPlan,
                                  sample_plan, sole_center, soles_hull)
from controller.params import check_range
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


def support_phases(plan: LocalPlan, params: PlannerParams,
                   t_end_s: float) -> tuple[tuple[SupportPhase, ...], ...]:
    """Both robots' support phases from ``plan.t_s`` to at least ``t_end_s`` (world times)."""
    t_ds = params.gait.double_support_s
    out = []
    for i in (0, 1):
        feet = {s: plan.start.feet[i][k] for k, s in enumerate(SIDES)}

        def hull(*sides: str) -> np.ndarray:
            return soles_hull(*((*map(float, feet[s]), s) for s in sides))

        def mid() -> np.ndarray:
            return 0.5 * (sole_center(*feet["left"], "left") + sole_center(*feet["right"], "right"))

        zmp, t, phases = plan.start_zmp_m[i], plan.t_s, []
        for s in plan.steps:
            if s.t_start_s > t:
                phases.append(SupportPhase(t, s.t_start_s, True, hull(*SIDES), zmp, zmp))
            swing = swing_side(i, s.side)
            stance = SIDES[1 - SIDES.index(swing)]
            target = sole_center(*feet[stance], stance)
            phases.append(SupportPhase(s.t_start_s, s.lift_s, True, hull(*SIDES), zmp, target))
            phases.append(SupportPhase(s.lift_s, s.land_s, False, hull(stance), target, target))
            feet[swing] = s.after.feet[i][SIDES.index(swing)]
            zmp, t = target, s.land_s
            if s.closing or s is plan.steps[-1]:   # beyond the last planned step: feet together
                phases.append(SupportPhase(t, t + t_ds, True, hull(*SIDES), zmp, mid()))
                zmp, t = mid(), t + t_ds
        phases.append(SupportPhase(t, max(t, t_end_s), True, hull(*SIDES), zmp, zmp))
        out.append(tuple(phases))
    return tuple(out)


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
