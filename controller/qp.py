"""The constrained MPC of one axis as an OSQP problem (eq. 18), built once, updated per tick.

Decision: the stacked jerks U (2N). Constraints (each optional): every predicted ZMP inside its
support-polygon bounds, and e⁻ ≤ Δx_c ≤ e⁺ (eq. 20, x axis only).

Scaling. With R/Q_e = 1e-6 the Hessian's diagonal spans many decades and OSQP, unscaled,
reports false infeasibility or needs thousands of iterations once a bound is active. We solve in
Ũ = D⁻¹U with D = diag(H)^{-1/2} (unit Hessian diagonal) and every constraint row normalised to
unit norm, then let OSQP's own equilibration refine that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from controller.model import NU
from controller.params import MpcParams
from controller.prediction import NY, Condensed

_OK = {"solved", "solved inaccurate"}
_ACTIVE_TOL = 1e-7


@dataclass(frozen=True)
class QpSolution:
    u: np.ndarray | None      # stacked jerks (2N), None when OSQP failed
    status: str
    iterations: int
    solver_time_s: float
    active_zmp: int
    active_rel_disp: int


class AxisQp:
    def __init__(self, cond: Condensed, params: MpcParams, constrain_rel_disp: bool):
        self.params = params
        n = params.horizon_steps
        self.n = n
        self.d = 1.0 / np.sqrt(np.diag(cond.h))
        p_s = cond.h * self.d[:, None] * self.d[None, :]
        rows, kinds = [], []
        self._y_zmp = self._y_rel = None
        if params.constrain_zmp:
            idx = np.concatenate([np.arange(j * NY, j * NY + 2) for j in range(n)])
            rows.append(cond.yu[idx])
            kinds.append(np.zeros(len(idx), dtype=int))
            self._y_zmp = idx
        if constrain_rel_disp:
            idx = np.arange(2, n * NY, NY)
            rows.append(cond.yu[idx])
            kinds.append(np.ones(len(idx), dtype=int))
            self._y_rel = idx
        a_c = np.vstack(rows) * self.d[None, :]
        self.e = 1.0 / np.linalg.norm(a_c, axis=1)
        a_s = a_c * self.e[:, None]
        self.kinds = np.concatenate(kinds)
        self.cond = cond
        self.m = a_s.shape[0]
        self.solver = osqp.OSQP()
        big = 1e20
        self.solver.setup(
            sp.triu(sp.csc_matrix(p_s), format="csc"), np.zeros(2 * n),
            sp.csc_matrix(a_s), -big * np.ones(self.m), big * np.ones(self.m),
            verbose=False, warm_starting=True, polishing=False, adaptive_rho=True,
            eps_abs=params.eps_abs, eps_rel=params.eps_rel, max_iter=params.max_iter,
            time_limit=params.time_limit_s, check_termination=5, scaling=10)
        self._prev_x: np.ndarray | None = None
        self._prev_y: np.ndarray | None = None

    def reset(self) -> None:
        self._prev_x = self._prev_y = None

    def _bounds(self, state, ref, offset, dist) -> tuple[np.ndarray, np.ndarray]:
        free = self.cond.yx @ state            # outputs with U = 0
        lo, hi = [], []
        if self._y_zmp is not None:
            base = free[self._y_zmp].reshape(self.n, 2)
            margin = self.params.zmp_margin_m
            zmin = np.full((self.n, 2), -np.inf) if ref.zmp_min_m is None else ref.zmp_min_m + margin
            zmax = np.full((self.n, 2), np.inf) if ref.zmp_max_m is None else ref.zmp_max_m - margin
            lo.append((zmin - offset - base).reshape(-1))
            hi.append((zmax - offset - base).reshape(-1))
        if self._y_rel is not None:
            base = free[self._y_rel]
            lo.append(self.params.rel_disp_min_m + dist - base)
            hi.append(self.params.rel_disp_max_m + dist - base)
        lo_a, hi_a = np.concatenate(lo) * self.e, np.concatenate(hi) * self.e
        return np.nan_to_num(lo_a, neginf=-1e20), np.nan_to_num(hi_a, posinf=1e20)

    def solve(self, state, g, ref, offset, dist, u_free) -> QpSolution:
        lo, hi = self._bounds(state, ref, offset, dist)
        self.solver.update(q=g * self.d, l=lo, u=hi)
        # Warm start: the unconstrained optimum is exact when no bound binds; otherwise the
        # previous solution shifted by one step carries the active set over.
        if self._prev_x is None:
            x0, y0 = u_free / self.d, np.zeros(self.m)
        else:
            x0 = np.concatenate([self._prev_x[NU:], self._prev_x[-NU:]])
            y0 = self._shift_duals(self._prev_y)
            if not np.any(y0):
                x0 = u_free / self.d
        self.solver.warm_start(x=x0, y=y0)
        res = self.solver.solve(raise_error=False)
        info = res.info
        if info.status not in _OK or res.x is None or not np.all(np.isfinite(res.x)):
            self.reset()
            return QpSolution(None, info.status, int(info.iter), float(info.run_time), 0, 0)
        self._prev_x, self._prev_y = res.x.copy(), res.y.copy()
        active = np.abs(res.y) > _ACTIVE_TOL * max(1.0, np.max(np.abs(res.y)))
        return QpSolution(res.x * self.d, info.status, int(info.iter), float(info.run_time),
                          int(np.sum(active & (self.kinds == 0))),
                          int(np.sum(active & (self.kinds == 1))))

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        start = 0
        for kind, per_step in ((0, 2), (1, 1)):
            cnt = int(np.sum(self.kinds == kind))
            if cnt == 0:
                continue
            seg = y[start:start + cnt]
            out[start:start + cnt - per_step] = seg[per_step:]
            out[start + cnt - per_step:start + cnt] = 0.0
            start += cnt
        return out
