r"""Truth of the kinematic simulator: the arms' springs, the load shares, each robot's ZMP (eq. 2).

The object is rigid and held at its two grip lines, ``span_m`` apart along x. Robot i's hands
sit at x_ci + h_i + d_i, where h_i is the hand reference w.r.t. the CoM (x_i^{h,ref}, world
axes) and d_i the compliant displacement of its arms. Rigidity gives
d_1 − d_2 = x_c2 − x_c1 − (span + h_1 − h_2) ≜ Δ, and the springs in series carry one force
F = K_1 d_1 = −K_2 d_2 = K_eq Δ (eq. 6) while |d_i| stays inside the operational space. Beyond
it (§6.3) the arm is rigid: its extra displacement costs ``rigid_stiffness_n_per_m``.

Eq. 2 is then applied term by term with the simulated CoM states: f_n = −(M_ci + m_i) g (eq. 3–4,
z̈_c = 0), F_xi = −m_i ẍ_0 ± F, τ = m_i g x_i^h with x_i^h the true hand position w.r.t. the CoM
(eq. 5, 7); on y the same with the lateral springs (see ``controller.model``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.compiled import kernel


@dataclass(frozen=True)
class SpringState:
    """Series arm springs on one axis: force F (N, pulls robot 1 towards robot 2 when > 0),
    each robot's hand displacement d_i (m, world axis) and the object's share w = ∂d_1/∂Δ."""

    force_n: float
    disp_m: tuple[float, float]
    weight1: float


def _compliance(force_n: float, k: float, lim_m: float, k_rigid: float) -> tuple[float, float]:
    """Arm displacement (m) under ``force_n`` and its derivative (m/N): linear, then rigid."""
    f_lim = k * lim_m
    if abs(force_n) <= f_lim:
        return force_n / k, 1.0 / k
    return float(np.sign(force_n)) * (lim_m + (abs(force_n) - f_lim) / k_rigid), 1.0 / k_rigid


def series_springs(delta_m: float, k1: float, k2: float, lim_m: float,
                   k_rigid: float) -> SpringState:
    """Solve c_1(F) + c_2(F) = Δ for the piecewise-linear arm compliances c_i (eq. 6 inside
    the operational space ± ``lim_m``). Exact: the total compliance is piecewise linear."""
    s = 1.0 if delta_m >= 0.0 else -1.0
    target = abs(delta_m)
    breaks = sorted({0.0, k1 * lim_m, k2 * lim_m})
    force = None
    for lo, hi in zip(breaks, breaks[1:] + [np.inf]):
        c_lo = _compliance(lo, k1, lim_m, k_rigid)[0] + _compliance(lo, k2, lim_m, k_rigid)[0]
        slope = (1.0 / k1 if lo < k1 * lim_m else 1.0 / k_rigid) + \
                (1.0 / k2 if lo < k2 * lim_m else 1.0 / k_rigid)
        f = lo + (target - c_lo) / slope
        if f <= hi:
            force = f
            break
    force = s * float(force)
    d1, c1 = _compliance(force, k1, lim_m, k_rigid)
    d2, c2 = _compliance(force, k2, lim_m, k_rigid)
    return SpringState(force, (d1, -d2), c1 / (c1 + c2))


def load_share_robot1(load_x_on_table_m: float, span_m: float) -> float:
    """Robot 1's share of m0 by the lever rule; ``load_x_on_table_m`` is the load's position
    from the table centre towards robot 2 (m). Clamped to [0, 1] (load beyond a grip)."""
    return min(max(0.5 - float(load_x_on_table_m) / float(span_m), 0.0), 1.0)


def true_zmp(com: np.ndarray, acc: np.ndarray, hand_rel_com: np.ndarray, spring_force_n: float,
             acc_object: float, robot_mass_kg: np.ndarray, carried_kg: np.ndarray,
             com_height_m: np.ndarray, gravity: float) -> np.ndarray:
    """Eq. 2 for both robots on one axis (m). ``com``, ``acc``: CoM positions/accelerations;
    ``hand_rel_com``: true hand position w.r.t. each CoM; ``spring_force_n``: F on robot 1
    (−F on robot 2); ``acc_object``: ẍ_0; masses in kg, heights in m."""
    f_n = -(robot_mass_kg + carried_kg) * gravity                       # eq. 3–4
    f_ext = -carried_kg * acc_object + np.array([spring_force_n, -spring_force_n])  # eq. 6
    tau = carried_kg * gravity * hand_rel_com                           # eq. 5, 7
    return com + robot_mass_kg * com_height_m / f_n * acc - com_height_m / f_n * f_ext - tau / f_n


# ---------------------------------------------------------------- support polygon


@kernel("UniTuple(f8, 3)(Array(f8, 2, 'C', readonly=True), f8, f8)")   # a plan's polygons are read-only
def polygon_distance(poly: np.ndarray, px: float, py: float
                     ) -> tuple[float, float, float]:
    """Signed distance of (px, py) to a convex CCW polygon (k, 2) — positive inside: to the
    nearest edge line; negative outside: to the polygon — and the polygon's nearest point
    (the point itself when inside)."""
    k = poly.shape[0]
    inside, d_in = True, np.inf
    d_out, nx, ny = np.inf, px, py
    for j in range(k):
        ax, ay = poly[j, 0], poly[j, 1]
        bx, by = poly[(j + 1) % k, 0], poly[(j + 1) % k, 1]
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        length2 = ex * ex + ey * ey
        if length2 <= 0.0:
            continue
        side = (ex * ry - ey * rx) / np.sqrt(length2)
        if side < 0.0:
            inside = False
        d_in = min(d_in, side)
        t = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0)
        cx, cy = ax + t * ex, ay + t * ey
        d = np.hypot(px - cx, py - cy)
        if d < d_out:
            d_out, nx, ny = d, cx, cy
    if inside:
        return d_in, px, py
    return -d_out, nx, ny


@kernel()
def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


@kernel("f8[:, ::1](f8[:, ::1])")
def _monotone_chain(points: np.ndarray) -> np.ndarray:
    """``controller.footsteps.convex_hull`` of (n ≥ 3, 2) points already rounded to 12
    decimals: the same sort (x, then y, stable) and the same chain, on the same floats."""
    n = points.shape[0]
    pts = points.copy()
    for i in range(1, n):                                      # insertion sort: stable
        x, y = pts[i, 0], pts[i, 1]
        j = i - 1
        while j >= 0 and (pts[j, 0] > x or (pts[j, 0] == x and pts[j, 1] > y)):
            pts[j + 1] = pts[j]
            j -= 1
        pts[j + 1, 0], pts[j + 1, 1] = x, y
    hull = np.empty((2 * n, 2))
    k = 0
    for i in range(n):                                         # lower chain
        while k >= 2 and _cross(hull[k - 2], hull[k - 1], pts[i]) <= 0:
            k -= 1
        hull[k] = pts[i]
        k += 1
    lower = k                                                  # the upper chain after it
    for i in range(n - 1, -1, -1):
        while k - lower >= 2 and _cross(hull[k - 2], hull[k - 1], pts[i]) <= 0:
            k -= 1
        hull[k] = pts[i]
        k += 1
    out = np.empty((k - 2, 2))
    out[:lower - 1] = hull[:lower - 1]
    out[lower - 1:] = hull[lower:k - 1]
    return out


@kernel()
def hull_margin(points: np.ndarray, px: float, py: float) -> tuple[np.ndarray, float]:
    """:func:`convex_hull` of (n ≥ 3, 2) points and :func:`signed_distance` of (``px``, ``py``)
    to it (m; −inf when the hull has fewer than three vertices or the point is not finite),
    compiled in one."""
    poly = _monotone_chain(np.round(points, 12))
    if poly.shape[0] < 3 or not (np.isfinite(px) and np.isfinite(py)):
        return poly, -np.inf
    return poly, polygon_distance(poly, px, py)[0]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of (n, 2) points, as ``controller.footsteps.convex_hull``
    (the same vertices, to the bit), compiled."""
    pts = np.round(np.asarray(points, dtype=float), 12)
    if len(pts) <= 2:
        return np.array(sorted(map(tuple, pts.tolist())))
    return _monotone_chain(pts)


def signed_distance(polygon: np.ndarray, point: np.ndarray) -> float:
    """Signed distance (m) from ``point`` (2,) to a convex CCW ``polygon`` (k, 2): positive
    inside (distance to the nearest edge), negative outside (distance to the polygon)."""
    return float(polygon_distance(np.ascontiguousarray(polygon, dtype=float),
                                  float(point[0]), float(point[1]))[0])


def contains(polygon: np.ndarray, point: np.ndarray) -> bool:
    return signed_distance(polygon, point) >= 0.0
