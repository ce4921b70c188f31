"""Compiled (numba) kernel of the DAQP tick (:mod:`controller.qp_daqp`): the bounds centred on
the closed form, in one pass instead of a dozen small numpy calls (~20 → ~6 µs at N = 72).

Nothing here checks its inputs: :class:`controller.qp_daqp.DaqpAxisQp` builds and owns them.
Compiled once at import for its one signature (cached on disk).
"""

from __future__ import annotations

import numba as nb

_SIG = nb.float64(nb.float64[:, ::1], nb.float64[::1], nb.float64[::1], nb.float64[::1],
                  nb.float64[:, :], nb.float64[:, :], nb.float64[::1], nb.float64[::1],
                  nb.float64[::1])


@nb.njit(_SIG, cache=True, nogil=True)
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
