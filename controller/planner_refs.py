"""What the MPC needs from a local plan (§6, §7): both robots' footsteps, support phases, and
ZMP references with support-polygon bounds sampled on the control grid in the layout of
footsteps.ReferenceTrack (zmp_ref_m[k, robot, axis], zmp_min_m, zmp_max_m, double_support).

Same conventions as footsteps.plan_pace_walk: in double support the ZMP reference moves from
the previous stance sole's centre to the next one and the bound is the hull of both soles; in
single support it sits at the stance sole's centre, bounded by that sole. Beyond the last
planned step the feet are taken to close (a safe assumption past the receding horizon).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from controller.footsteps import (
    Footstep,
    ReferenceTrack,
    SupportPhase,
    WalkPlan,
    sample_plan,
    sole_center,
    soles_hull,
)
from controller.params import check_range
from controller.planner import (
    SIDES,
    LocalPlan,
    PairStep,
    PlannerParams,
    swing_side,
)
from controller.ref_kernels import resample_from, sample_knots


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
    (t_start, t_end, double support, zmp_start x, y, zmp_end x, y, soles), ``soles`` the
    ((ankle x, y, yaw), side) of the touching soles: :func:`support_phases` without making the
    polygons. Plain floats (the same ones as :func:`sole_center`'s arrays): a re-sampling
    tick makes these for every planned step."""
    return _knots(plan.t_s, plan.start.feet[i], plan.start_zmp_m[i].tolist(), plan.steps,
                  params.gait.double_support_s, t_end_s, i)


def _knots(t: float, feet: tuple, zmp: tuple[float, float], steps: tuple[PairStep, ...],
           t_ds: float, t_end_s: float, i: int) -> list:
    """:func:`_phase_knots` from time ``t``, robot ``i``'s (left, right) ankle poses ``feet``
    and ZMP ``zmp`` then, and the ``steps`` planned from there."""
    left, right = feet
    zx, zy = zmp
    knots = []
    for s in steps:
        both = ((left, "left"), (right, "right"))
        if s.t_start_s > t:
            knots.append((t, s.t_start_s, True, zx, zy, zx, zy, both))
        swing = swing_side(i, s.side)
        stance, sole = (right, "right") if swing == "left" else (left, "left")
        tx, ty = _center_xy(*stance, sole)
        knots.append((s.t_start_s, s.lift_s, True, zx, zy, tx, ty, both))
        knots.append((s.lift_s, s.land_s, False, tx, ty, tx, ty, ((stance, sole),)))
        if swing == "left":
            left = s.after.feet[i][0]
        else:
            right = s.after.feet[i][1]
        zx, zy, t = tx, ty, s.land_s
        if s.closing or s is steps[-1]:   # beyond the last planned step: feet together
            (lx, ly), (rx, ry) = _center_xy(*left, "left"), _center_xy(*right, "right")
            mx, my = 0.5 * (lx + rx), 0.5 * (ly + ry)
            knots.append((t, t + t_ds, True, zx, zy, mx, my, ((left, "left"), (right, "right"))))
            zx, zy, t = mx, my, t + t_ds
    knots.append((t, max(t, t_end_s), True, zx, zy, zx, zy, ((left, "left"), (right, "right"))))
    return knots


@functools.lru_cache(maxsize=4096)
def _center_xy(x_m: float, y_m: float, yaw_rad: float, side: str) -> tuple[float, float]:
    """:func:`sole_center` as two floats (cached: the same feet come back every re-sampling)."""
    return tuple(sole_center(x_m, y_m, yaw_rad, side).tolist())


def support_phases(plan: LocalPlan, params: PlannerParams,
                   t_end_s: float) -> tuple[tuple[SupportPhase, ...], ...]:
    """Both robots' support phases from ``plan.t_s`` to at least ``t_end_s`` (world times)."""
    def hull(soles) -> np.ndarray:
        return soles_hull(*((*map(float, pose), side) for pose, side in soles))

    out = []
    for i in (0, 1):
        knots = _phase_knots(plan, params, t_end_s, i)
        zmp = np.array([k[3:7] for k in knots])
        out.append(tuple(SupportPhase(k[0], k[1], k[2], hull(k[7]), z[:2], z[2:])
                         for k, z in zip(knots, zmp)))
    return tuple(out)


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
    rows = np.array([k[:7] for k in knots], dtype=float)
    ref, lo, hi, ds = sample_knots(rows, split, plan.t_s, period_s,
                                   horizon_steps + 1, params.gait.zmp_style == "staircase")
    return ReferenceTrack(period_s, ref, lo, hi, ds)


def extend_zmp_reference(track: ReferenceTrack, t0_s: float, last: PairStep,
                         added: tuple[PairStep, ...], params: PlannerParams) -> ReferenceTrack:
    """``track`` (:func:`zmp_reference` of a plan, sampled at t0_s + k·period) once ``added``
    steps are planned past the plan's last step ``last`` (not a closing one): the samples from
    ``last`` landing on are re-made from the added steps' knots, the earlier ones are the same
    (the plans agree up to that landing). What a receding walk's new step costs, instead of
    the whole horizon."""
    period, n = track.period_s, track.n_samples
    t_land = last.land_s
    k0 = max(0, math.ceil((t_land - t0_s) / period))
    while k0 > 0 and t0_s + (k0 - 1) * period >= t_land:
        k0 -= 1
    while k0 < n and t0_s + k0 * period < t_land:
        k0 += 1
    if k0 >= n:
        return track
    feet, t_ds, t_end = last.after.feet, params.gait.double_support_s, t0_s + (n - 1) * period
    knots: list = []
    split = 0
    for i in (0, 1):             # the ZMP at the landing: the last step's stance sole centre
        stance = 1 - SIDES.index(swing_side(i, last.side))
        zmp = _center_xy(*feet[i][stance], SIDES[stance])
        knots += _knots(t_land, feet[i], zmp, added, t_ds, t_end, i)
        if i == 0:
            split = len(knots)
    rows = np.array([k[:7] for k in knots], dtype=float)
    ref, ds = resample_from(rows, split, t0_s, period, params.gait.zmp_style == "staircase", k0,
                            track.zmp_ref_m, track.double_support)
    return ReferenceTrack(period, ref, track.zmp_min_m, track.zmp_max_m, ds)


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
