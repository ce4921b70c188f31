"""Compiled (numba) kernels of the DAQP tick (:mod:`controller.qp_daqp`): the bounds centred on
the closed form before the solve, the ZMP rows checked on the relaxation's answer, and the jerks
from DAQP's answer after it, each one pass instead of a handful to a dozen small numpy calls
(~21 → ~8 µs per axis for the bounds at N = 72).

Nothing here checks its inputs: :class:`controller.qp_daqp.DaqpAxisQp` builds and owns them.
Each is compiled once at import for its one signature (cached on disk).
"""

from __future__ import annotations

import math

from controller.compiled import kernel


@kernel("f8(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:, :], f8[:, :], f8[::1], f8[::1], f8[::1])")
def centre_bounds(y_zt, z, lo_c, hi_c, zmp_min, zmp_max, y, lo, hi):
    """The bounds of the centred QP, in place: y = y_ztᵀ z (the closed form's bounded outputs,
    ``y_zt`` (len z, rows) is the map transposed), lo = lo_c − y and hi = hi_c − y, plus
    ``zmp_min`` / ``zmp_max`` (N, 2, m) on the first 2N rows (robot 1 and 2 of each step).
    Returns the closed form's largest bound violation (m; ≤ 0 when it meets every bound)."""
    rows = lo_c.shape[0]
    for i in range(rows):
        y[i] = 0.0
    for j in range(z.shape[0]):        # column by column: contiguous, vectorised rows
        zj = z[j]
        for i in range(rows):
            y[i] += y_zt[j, i] * zj
    nz = 2 * zmp_min.shape[0]
    worst = -1e300
    for i in range(rows):
        lo_i = lo_c[i] - y[i]
        hi_i = hi_c[i] - y[i]
        if i < nz:
            lo_i += zmp_min[i // 2, i % 2]
            hi_i += zmp_max[i // 2, i % 2]
        lo[i] = lo_i
        hi[i] = hi_i
        worst = max(worst, lo_i, -hi_i)
    return worst


@kernel("Tuple((i8, i8, b1))(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8, f8[::1], i8, i8, f8[::1])")
def corrected_jerks(u_zt, z, u_c, x, u_scale, lam, nz, nb_rows, u):
    """DAQP's answer as the tick's stacked jerks, in place: u = U* + u_scale · δ̃ with
    U* = u_ztᵀ z + u_c (the closed form; ``u_zt`` is its map transposed) and δ̃ the first
    len(u) entries of ``x``. Returns (binding ZMP rows, binding eq. 20 rows — the rows in
    ``lam`` below ``nz``, then up to ``nb_rows`` — and whether every jerk is finite)."""
    nu = u.shape[0]
    for i in range(nu):
        u[i] = u_c[i] + u_scale * x[i]
    for j in range(z.shape[0]):
        zj = z[j]
        for i in range(nu):
            u[i] += u_zt[j, i] * zj
    finite = True
    for i in range(nu):
        if not math.isfinite(u[i]):
            finite = False
    n_zmp = 0
    n_rel = 0
    for i in range(nb_rows):
        if lam[i] != 0.0:
            if i < nz:
                n_zmp += 1
            else:
                n_rel += 1
    return n_zmp, n_rel, finite


@kernel("b1(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8, f8[::1])")
def rows_within(a_t, x, lo, hi, tol, r):
    """Whether lo − tol ≤ A x ≤ hi + tol for A = ``a_t``ᵀ (rows, len ≤ len x): the ZMP rows
    checked on a relaxation's answer. ``r`` (rows) is scratch."""
    rows = lo.shape[0]
    for i in range(rows):
        r[i] = 0.0
    for j in range(a_t.shape[0]):      # column by column, as centre_bounds
        xj = x[j]
        for i in range(rows):
            r[i] += a_t[j, i] * xj
    for i in range(rows):
        if r[i] < lo[i] - tol or r[i] > hi[i] + tol:
            return False
    return True
