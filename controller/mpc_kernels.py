"""Compiled (numba) closed-form tick of both axes of the centralized MPC (eq. 15–18
unconstrained): u_0 and X_{k+1} of each axis as one affine map of z = [X_k, ZMP reference
(N, 2)] (``AxisController._next``, ``_next0``), with the tick's finiteness checks of its inputs
and outputs done in the same pass. One call replaces a dozen numpy operations per tick, each
of which costs tens of microseconds on the cold caches a 60 Hz loop starts with.
"""

from __future__ import annotations

import math

import numpy as np

from controller.compiled import kernel

INPUTS_NON_FINITE, X_NON_FINITE, Y_NON_FINITE = 1, 2, 3


@kernel("Tuple((f8[:, ::1], f8[:, ::1], i8))(f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[:, :], "
        "f8[::1], f8[:, :])")
def closed_form_pair(next_x, next0_x, next_y, next0_y, state_x, ref_x, state_y, ref_y):
    """(out (2, 8): per axis (x, y) u_0 (2) then X_{k+1} (6); z (2, 6 + 2N): each axis's
    [X_k, zmp_ref.ravel()]; status: 0, or INPUTS_NON_FINITE when the sum of all inputs is not
    finite (a NaN, an infinity, an overflow), X/Y_NON_FINITE when that axis's output is not)."""
    n = ref_x.shape[0]
    nz = state_x.shape[0] + 2 * n
    z = np.empty((2, nz))
    total = 0.0
    for a in range(2):
        st = state_x if a == 0 else state_y
        rf = ref_x if a == 0 else ref_y
        for c in range(st.shape[0]):
            z[a, c] = st[c]
            total += st[c]
        m = st.shape[0]
        for k in range(n):
            z[a, m + 2 * k] = rf[k, 0]
            z[a, m + 2 * k + 1] = rf[k, 1]
            total += rf[k, 0] + rf[k, 1]
    out = np.empty((2, next_x.shape[0]))
    if not math.isfinite(total):
        return out, z, INPUTS_NON_FINITE
    for a in range(2):
        mat = next_x if a == 0 else next_y
        off = next0_x if a == 0 else next0_y
        check = 0.0
        for r in range(mat.shape[0]):
            acc = 0.0
            for c in range(nz):
                acc += mat[r, c] * z[a, c]
            out[a, r] = acc + off[r]
            check += out[a, r]
        if not math.isfinite(check):
            return out, z, X_NON_FINITE if a == 0 else Y_NON_FINITE
    return out, z, 0
