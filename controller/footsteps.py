"""Pace-gait footsteps for the pair, ZMP references and support polygons (§8.1, §8.2.3).

Robot 1 faces +x; robot 2 faces it (yaw π) and walks backward, so the pair moves along +x.
In a pace gait the legs on the same side of the carried object step together: robot 1's left
foot and robot 2's right foot (both on +y) swing at the same time, then the two −y feet. Both
ZMPs therefore sway laterally in phase and the object is barely pulled sideways.

A step length is the forward distance of the landing foot ahead of the stance foot; a walk
starts and ends with the feet side by side. The ZMP reference sits at the centre of the sole of
the stance foot during single support, and moves to the next one during double support
(linearly, or in one jump at mid double support for the staircase style). The support polygon
is the stance sole in single support and the convex hull of both soles in double support.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from controller.params import check_range

# NAO sole in the ankle frame of the left foot (docs/nao-facts.md); mirror y for the right foot.
SOLE_X_M = (-0.047, 0.110)
SOLE_Y_LEFT_M = (-0.038, 0.050)


def swing_fraction(s: float | np.ndarray) -> float | np.ndarray:
    """How far a swinging foot has gone at swing phase ``s`` (clamped to [0, 1]): the
    smoothstep h = s²(3 − 2s), zero velocity at lift-off and touch-down. Its x, y and yaw follow
    it (robots.swing), and so does the torso's heading, the mean of the soles' yaws.

    Args:
        s: phase (lift-off 0, landing 1), a float or an array.
    Returns:
        h in [0, 1], of the same shape.
    """
    if isinstance(s, float):            # a scalar: as numpy's, without its dispatch
        s = min(max(s, 0.0), 1.0)
    else:
        s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@dataclass(frozen=True)
class StepLimits:
    """ALMotion's clip on one step, in its stance foot's frame (docs/nao-facts.md): forward
    x ∈ [``x_min_m``, ``x_max_m``] m, lateral |y| ≤ ``y_max_m`` m, turn |θ| ≤ ``yaw_max_rad``.
    The planner and the sync FSM both clip to these."""

    x_min_m: float = -0.04
    x_max_m: float = 0.08
    y_max_m: float = 0.16
    yaw_max_rad: float = 0.5

    def __post_init__(self) -> None:
        o = "StepLimits"
        check_range(o, "x_min_m", self.x_min_m, -0.2, 0.0)
        check_range(o, "x_max_m", self.x_max_m, 0.0, 0.2, lo_open=True)
        check_range(o, "y_max_m", self.y_max_m, 0.05, 0.5)
        check_range(o, "yaw_max_rad", self.yaw_max_rad, 0.0, math.pi)


@dataclass(frozen=True)
class GaitParams:
    """Pace gait timing and geometry, NAO-realistic defaults (ALMotion: MaxStepX 0.04 m,
    double support ≈ 1/3 of a step)."""

    step_length_m: float = 0.04
    step_width_m: float = 0.10
    single_support_s: float = 0.40
    double_support_ratio: float = 1.0 / 3.0
    initial_hold_s: float = 0.6
    final_hold_s: float = 1.2
    zmp_style: str = "smooth"

    def __post_init__(self) -> None:
        check_range("GaitParams", "step_length_m", self.step_length_m, -0.08, 0.08)
        check_range("GaitParams", "step_width_m", self.step_width_m, 0.05, 0.30)
        check_range("GaitParams", "single_support_s", self.single_support_s, 0.05, 5.0)
        check_range("GaitParams", "double_support_ratio", self.double_support_ratio, 0.0, 0.9,
                    lo_open=True)
        check_range("GaitParams", "initial_hold_s", self.initial_hold_s, 0.0, 60.0)
        check_range("GaitParams", "final_hold_s", self.final_hold_s, 0.0, 60.0)
        if self.zmp_style not in ("smooth", "staircase"):
            raise ValueError(f"GaitParams.zmp_style must be 'smooth' or 'staircase'; "
                             f"got {self.zmp_style!r}")

    @property
    def double_support_s(self) -> float:
        return self.single_support_s * self.double_support_ratio / (1.0 - self.double_support_ratio)

    @property
    def step_period_s(self) -> float:
        return self.single_support_s + self.double_support_s


@dataclass(frozen=True)
class Footstep:
    """A foot placement: ankle pose in the world (m, rad) and its swing interval (s)."""

    robot: int          # 0 or 1
    side: str           # the robot's own 'left' / 'right'
    x_m: float
    y_m: float
    yaw_rad: float
    lift_s: float
    land_s: float


def sole_corners(x_m: float, y_m: float, yaw_rad: float, side: str) -> np.ndarray:
    """World corners (4, 2) of a sole whose ankle is at (x, y, yaw)."""
    ylo, yhi = SOLE_Y_LEFT_M if side == "left" else (-SOLE_Y_LEFT_M[1], -SOLE_Y_LEFT_M[0])
    local = np.array([[SOLE_X_M[0], ylo], [SOLE_X_M[1], ylo], [SOLE_X_M[1], yhi],
                      [SOLE_X_M[0], yhi]])
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return local @ np.array([[c, s], [-s, c]]) + np.array([x_m, y_m])


def sole_center(x_m: float, y_m: float, yaw_rad: float, side: str) -> np.ndarray:
    """World centre (2,) of a sole whose ankle is at (x, y, yaw): where the ZMP reference
    sits in single support."""
    return _sole_center(float(x_m), float(y_m), float(yaw_rad), side).copy()


@functools.lru_cache(maxsize=8192)
def _sole_center(x_m: float, y_m: float, yaw_rad: float, side: str) -> np.ndarray:
    return sole_corners(x_m, y_m, yaw_rad, side).mean(axis=0)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (n, 2) points (the chain on
    Python floats: numpy's scalars cost more than the arithmetic)."""
    pts = sorted(map(tuple, np.round(points, 12).tolist()))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_edges(polygon: np.ndarray) -> tuple[np.ndarray, ...]:
    """(ex, ey, px, py) of a convex CCW polygon (m, 2), or of polygons (..., m, 2): each edge's
    vector and start vertex."""
    p = np.asarray(polygon, dtype=float)
    q = np.roll(p, -1, axis=-2)
    return q[..., 0] - p[..., 0], q[..., 1] - p[..., 1], p[..., 0], p[..., 1]


def chord(polygon: np.ndarray, points: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Extent of a convex CCW polygon along ``axis`` (0: x, 1: y) on the lines through each of
    ``points`` (n, 2) parallel to that axis: the interval the per-axis ZMP bound uses.
    A line missing the polygon gives (nan, nan). ``polygon`` may also be one polygon per
    point, (n, m, 2) (pad shorter ones by repeating a vertex: a zero edge constrains nothing)."""
    return chord_from_edges(polygon_edges(polygon), points, axis)


def chord_from_edges(edges: tuple[np.ndarray, ...], points: np.ndarray,
                     axis: int) -> tuple[np.ndarray, np.ndarray]:
    """``chord`` for a polygon given by its ``polygon_edges`` (shared by several calls)."""
    pts = np.atleast_2d(points)
    ex, ey, px, py = edges
    m = ex.shape[-1]
    # Inside: cross(q − p, z − p) ≥ 0, i.e. coef · t + const ≥ 0 with t = z[axis].
    if axis == 0:
        coef = np.broadcast_to(-ey, (len(pts), m))
        const = ex * (pts[:, 1:2] - py) + ey * px
    else:
        coef = np.broadcast_to(ex, (len(pts), m))
        const = -ey * (pts[:, 0:1] - px) - ex * py
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -const / coef
    lo = np.max(np.where(coef > 1e-15, bound, -np.inf), axis=1)
    hi = np.min(np.where(coef < -1e-15, bound, np.inf), axis=1)
    parallel_out = np.any((np.abs(coef) <= 1e-15) & (const < -1e-12), axis=1)
    bad = parallel_out | (lo > hi)
    lo = np.where(bad, np.nan, lo)
    hi = np.where(bad, np.nan, hi)
    return lo, hi


@functools.lru_cache(maxsize=4096)
def soles_hull(*soles: tuple[float, float, float, str]) -> np.ndarray:
    """Convex hull (CCW) of the soles given as (ankle x, y, yaw, side); cached, since a
    receding planner asks for the same feet every tick. Do not modify the returned array."""
    pts = np.vstack([sole_corners(x, y, yaw, side) for x, y, yaw, side in soles])
    hull = convex_hull(pts)
    hull.setflags(write=False)
    return hull


@dataclass(frozen=True)
class SupportPhase:
    """An interval of one robot's walk: which soles touch and where its ZMP reference goes."""

    t_start_s: float
    t_end_s: float
    double_support: bool
    polygon: np.ndarray      # (k, 2) CCW support polygon in the world
    zmp_start: np.ndarray    # (2,) reference at t_start
    zmp_end: np.ndarray      # (2,) reference at t_end


@dataclass(frozen=True)
class WalkPlan:
    """Both robots' footsteps and support phases for one walk."""

    footsteps: tuple[Footstep, ...]
    phases: tuple[tuple[SupportPhase, ...], tuple[SupportPhase, ...]]
    duration_s: float


def plan_pace_walk(gait: GaitParams, zmp_start: tuple[tuple[float, float], tuple[float, float]],
                   step_lengths: tuple[list[float], list[float]]) -> WalkPlan:
    """Plan a straight pace walk along +x for both robots.

    ``zmp_start[i]`` is robot i's initial (x, y) ZMP, midway between its sole centres: the feet
    are placed around it. ``step_lengths[i]`` are its forward step lengths (the same count for
    both robots: they step together). A closing step brings the feet side by side at the end.
    """
    n = len(step_lengths[0])
    if len(step_lengths[1]) != n:
        raise ValueError("both robots need the same number of steps (pace gait)")
    for i in (0, 1):
        for j, l in enumerate(step_lengths[i]):
            check_range("plan_pace_walk", f"step_lengths[{i}][{j}]", float(l), -0.08, 0.08)
    t_ds, t_ss = gait.double_support_s, gait.single_support_s
    half_w = gait.step_width_m / 2.0
    footsteps: list[Footstep] = []
    phases_all = []
    for i in (0, 1):
        yaw = 0.0 if i == 0 else math.pi
        # Ankle midpoint such that the sole centres' midpoint is zmp_start[i].
        mid = 0.5 * (sole_center(0.0, half_w, yaw, "left" if i == 0 else "right")
                     + sole_center(0.0, -half_w, yaw, "right" if i == 0 else "left"))
        cx, cy = zmp_start[i][0] - mid[0], zmp_start[i][1] - mid[1]
        # Robot's own sides in the world: robot 1's left is +y, robot 2's left is −y.
        side_y = {"left": cy + half_w, "right": cy - half_w} if i == 0 else \
                 {"left": cy - half_w, "right": cy + half_w}
        feet = {s: [cx, side_y[s]] for s in ("left", "right")}
        # Pace gait: the +y feet (robot 1 left, robot 2 right) swing first.
        order = ["left", "right"] if i == 0 else ["right", "left"]
        lengths = list(step_lengths[i]) + [0.0]   # closing step
        phases: list[SupportPhase] = []
        t = 0.0

        def poly(*sides: str) -> np.ndarray:
            pts = np.vstack([sole_corners(feet[s][0], feet[s][1], yaw, s) for s in sides])
            return convex_hull(pts)

        def centre(s: str) -> np.ndarray:
            return sole_center(feet[s][0], feet[s][1], yaw, s)

        zmp = 0.5 * (centre("left") + centre("right"))
        phases.append(SupportPhase(t, gait.initial_hold_s, True, poly("left", "right"),
                                   zmp, zmp))
        t = gait.initial_hold_s
        lead_x = cx
        for j, length in enumerate(lengths):
            swing = order[j % 2]
            stance = order[(j + 1) % 2]
            target = centre(stance)
            phases.append(SupportPhase(t, t + t_ds, True, poly("left", "right"), zmp, target))
            t += t_ds
            new_x = (lead_x + length) if j < n else lead_x
            footsteps.append(Footstep(i, swing, new_x, side_y[swing], yaw, t, t + t_ss))
            phases.append(SupportPhase(t, t + t_ss, False, poly(stance), target, target))
            t += t_ss
            feet[swing] = [new_x, side_y[swing]]
            lead_x = new_x
            zmp = target
        final = 0.5 * (centre("left") + centre("right"))
        phases.append(SupportPhase(t, t + t_ds, True, poly("left", "right"), zmp, final))
        t += t_ds
        phases.append(SupportPhase(t, t + gait.final_hold_s, True, poly("left", "right"),
                                   final, final))
        t += gait.final_hold_s
        phases_all.append(tuple(phases))
    duration = max(p[-1].t_end_s for p in phases_all)
    return WalkPlan(tuple(footsteps), (phases_all[0], phases_all[1]), duration)


@dataclass(frozen=True)
class ReferenceTrack:
    """A walk sampled on the controller grid t_k = k T (k = 0 … K−1).

    zmp_ref_m[k, i, a]: robot i's ZMP reference on axis a (0: x, 1: y);
    zmp_min_m / zmp_max_m: the support polygon's chord through that reference, per axis;
    double_support[k, i]: robot i's phase.
    """

    period_s: float
    zmp_ref_m: np.ndarray
    zmp_min_m: np.ndarray
    zmp_max_m: np.ndarray
    double_support: np.ndarray

    @property
    def n_samples(self) -> int:
        return self.zmp_ref_m.shape[0]

    def window(self, k: int, horizon: int, bounds: bool = True
               ) -> dict[str, tuple[np.ndarray, np.ndarray | None, np.ndarray | None]]:
        """Reference, min and max at steps k+1 … k+horizon per axis, holding the last sample
        (views of the track when the window lies inside it); min and max are None without
        ``bounds`` (an unconstrained ZMP)."""
        if 0 <= k and k + 1 + horizon <= self.zmp_ref_m.shape[0]:
            idx = slice(k + 1, k + 1 + horizon)
        else:
            idx = np.minimum(np.arange(k + 1, k + 1 + horizon), self.n_samples - 1)
        ref = self.zmp_ref_m
        if not bounds:
            return {"x": (ref[idx, :, 0], None, None), "y": (ref[idx, :, 1], None, None)}
        return {ax: (ref[idx, :, a], self.zmp_min_m[idx, :, a],
                     self.zmp_max_m[idx, :, a]) for a, ax in enumerate(("x", "y"))}

    def shifted(self, robot: int, dx_m: float, from_k: int) -> "ReferenceTrack":
        """The same track with robot ``robot``'s x reference and bounds moved by ``dx_m`` from
        sample ``from_k`` on (a re-planned foot position)."""
        arrs = [a.copy() for a in (self.zmp_ref_m, self.zmp_min_m, self.zmp_max_m)]
        for a in arrs:
            a[from_k:, robot, 0] += dx_m
        return ReferenceTrack(self.period_s, arrs[0], arrs[1], arrs[2], self.double_support)


def interpolate_zmp(starts: np.ndarray, ends: np.ndarray, z0: np.ndarray, z1: np.ndarray,
                    t: np.ndarray, style: str = "smooth") -> tuple[np.ndarray, np.ndarray]:
    """One robot's ZMP reference (len(t), 2) at times ``t`` from its consecutive phases
    [starts, ends) moving it from z0 to z1 (linearly, or in one jump at mid-phase for the
    staircase style; held after the last phase), and each sample's phase index."""
    idx = np.searchsorted(ends, t, side="right")
    np.minimum(idx, len(ends) - 1, out=idx)
    begin = starts[idx]
    span = ends[idx] - begin
    s = np.divide(t - begin, span, out=np.ones(len(t)), where=span > 0)   # 1 in a zero phase
    np.clip(s, 0.0, 1.0, out=s)
    if style == "staircase":
        s = (s >= 0.5).astype(float)
    s = s[:, None]
    return (1.0 - s) * z0[idx] + s * z1[idx], idx


def sample_plan(plan: WalkPlan, period_s: float, style: str = "smooth",
                extra_s: float = 0.0, bounds: bool = True, t0_s: float = 0.0) -> ReferenceTrack:
    """Sample both robots' ZMP references and support bounds at t0_s + k·period_s over the
    plan's duration (phase times are absolute; ``bounds=False`` leaves the bounds at ∓inf,
    for a controller without ZMP constraints). Vectorised over the samples of both robots."""
    k_total = int(math.ceil((plan.duration_s + extra_s) / period_s)) + 1
    t = t0_s + np.arange(k_total) * period_s
    ref = np.empty((k_total, 2, 2))
    lo = np.full((k_total, 2, 2), -np.inf)
    hi = np.full((k_total, 2, 2), np.inf)
    ds = np.empty((k_total, 2), dtype=bool)
    phase_of = []                                  # per robot: each sample's phase, both robots
    offset = 0
    for i in (0, 1):
        phases = plan.phases[i]
        ref[:, i], idx = interpolate_zmp(
            np.array([p.t_start_s for p in phases]), np.array([p.t_end_s for p in phases]),
            np.array([p.zmp_start for p in phases]), np.array([p.zmp_end for p in phases]),
            t, style)
        ds[:, i] = np.array([p.double_support for p in phases])[idx]
        phase_of.append(idx + offset)
        offset += len(phases)
    if bounds:    # every phase's polygon edges once, gathered per sample; one chord per axis
        polys = [p.polygon for robot in plan.phases for p in robot]
        m = max(len(p) for p in polys)
        padded = np.empty((len(polys), m, 2))
        for j, p in enumerate(polys):              # a repeated vertex: a zero edge, no bound
            padded[j, :len(p)], padded[j, len(p):] = p, p[-1]
        rows = np.concatenate(phase_of)
        edges = tuple(e[rows] for e in polygon_edges(padded))
        z = np.concatenate([ref[:, 0], ref[:, 1]])
        for a in (0, 1):
            lo_a, hi_a = chord_from_edges(edges, z, a)
            lo[:, :, a], hi[:, :, a] = lo_a.reshape(2, k_total).T, hi_a.reshape(2, k_total).T
    return ReferenceTrack(period_s, ref, lo, hi, ds)
