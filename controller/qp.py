"""The constrained MPC of one axis as an OSQP problem (eq. 18), built once, updated per tick.

OSQP gets the sparse (multiple-shooting) form of eq. 17/19: decision z = [X_1 … X_N, ũ_0 … ũ_{N−1}]
with the dynamics X_{j+1} = A X_j + B u_j as equality rows. Its KKT system is banded, so one
ADMM iteration costs O(N) instead of the O(N²) of the dense condensed Hessian, and the
constraints are plain rows on single states: every predicted ZMP inside its support-polygon
bounds, and e⁻ ≤ Δx_c ≤ e⁺ (eq. 20, x axis only). It is the same QP as the condensed one, so
unconstrained it returns the closed form.

Scaling. With R/Q_e = 1e-6 and jerks of hundreds of m/s³ the raw problem spans many decades,
and OSQP reports false infeasibility or needs thousands of iterations once a bound is active.
The jerk is solved for as ũ = T u (m/s², the acceleration change per step) and the state
components as position / velocity·T / acceleration·T² (all metres), and the cost is normalised
to a unit largest Hessian diagonal; OSQP's own equilibration then refines that. Measured on the
planned-offset walk with a ±3 cm eq. 20 bound, this takes a warm-started tick from ~40 to ~15
iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.model import NU, NX, AxisModel
from controller.params import MpcParams
from controller.prediction import NY, augmented_output, output_weights, stage_state_cost

_OK = {"solved", "solved inaccurate"}
_ACTIVE_TOL = 1e-9
_BIG = 1e20


@dataclass(frozen=True)
class QpSolution:
    u: np.ndarray | None      # stacked jerks (2N), None when the solver failed
    states: np.ndarray | None  # (N, 6) predicted states
    status: str
    iterations: int
    solver_time_s: float
    active_zmp: int
    active_rel_disp: int


def bound_violation_m(zmp_m: np.ndarray | None, rel_disp_m: np.ndarray | None, ref,
                      params: MpcParams) -> float:
    """Largest violation (m, 0 when feasible) of the support-polygon bounds by predicted
    physical ZMPs ``zmp_m`` (N, 2) and of eq. 20 by predicted Δx_c ``rel_disp_m`` (N,); a None
    trajectory is not checked."""
    worst = 0.0
    if zmp_m is not None:
        margin = params.zmp_margin_m
        if ref.zmp_min_m is not None:
            worst = max(worst, float(np.max(ref.zmp_min_m + margin - zmp_m)))
        if ref.zmp_max_m is not None:
            worst = max(worst, float(np.max(zmp_m - ref.zmp_max_m + margin)))
    if rel_disp_m is not None:
        worst = max(worst, float(np.max(params.rel_disp_min_m - rel_disp_m)),
                    float(np.max(rel_disp_m - params.rel_disp_max_m)))
    return worst


class BoundedAxisQp:
    """What every QP solver of one axis shares: which bounds are on, and the check of a
    predicted trajectory against them (the closed form needs no solver when it passes)."""

    def __init__(self, model: AxisModel, params: MpcParams, constrain_rel_disp: bool):
        self.model = model
        self.params = params
        self.n = params.horizon_steps
        self._zmp = params.constrain_zmp
        self._rel = constrain_rel_disp

    def feasible(self, xs: np.ndarray, ref, offset, dist, tol: float = 1e-9) -> bool:
        """Whether predicted states (N, 6) satisfy every enabled bound."""
        return self.feasible_outputs(xs @ self.model.c.T + offset, xs[:, 3] - xs[:, 0] - dist,
                                     ref, tol)

    def feasible_outputs(self, zmp_m: np.ndarray, rel_disp_m: np.ndarray, ref,
                         tol: float = 1e-9) -> bool:
        """Whether predicted physical ZMPs (N, 2) and Δx_c (N,) satisfy every enabled bound."""
        return bound_violation_m(zmp_m if self._zmp else None, rel_disp_m if self._rel else None,
                                 ref, self.params) <= tol


class AxisQp(BoundedAxisQp):
    """OSQP on the sparse multiple-shooting form (``MpcParams.solver = "osqp"``)."""

    def __init__(self, model: AxisModel, params: MpcParams, terminal: np.ndarray,
                 constrain_rel_disp: bool):
        # imported here, not at the top: DAQP (the default solver) needs neither
        import osqp
        import scipy.sparse as sp
        super().__init__(model, params, constrain_rel_disp)
        n = self.n
        t = model.a[0, 1]
        # Variable scaling: z_phys = s ⊙ z_solver.
        s_state = np.tile([1.0, 1.0 / t, 1.0 / t ** 2, 1.0, 1.0 / t, 1.0 / t ** 2], n)
        s_input = np.full(NU * n, 1.0 / t)
        self.s = np.concatenate([s_state, s_input])
        self.nxs = NX * n
        q_stage = stage_state_cost(model, params)
        blocks = [q_stage] * (n - 1) + [q_stage + terminal]
        p_phys = sp.block_diag(blocks + [params.r * sp.eye(NU * n)], format="csc")
        sdiag = sp.diags(self.s)
        p = (sdiag @ p_phys @ sdiag)
        self.p_scale = 1.0 / float(np.max(np.abs(p.diagonal())))
        p = sp.triu(p * self.p_scale, format="csc")
        # Equality rows: X_1 − B u_0 = A X_k ; X_{j+1} − A X_j − B u_j = 0.
        eye_x = sp.eye(self.nxs)
        shift = sp.kron(sp.eye(n, k=-1), model.a)
        a_dyn = sp.hstack([eye_x - shift, -sp.kron(sp.eye(n), model.b)])
        rows = [a_dyn]
        kinds = [np.full(self.nxs, -1)]
        if self._zmp:
            rows.append(sp.hstack([sp.kron(sp.eye(n), model.c), sp.csc_matrix((2 * n, NU * n))]))
            kinds.append(np.zeros(2 * n, dtype=int))
        if self._rel:
            d = np.zeros((1, NX))
            d[0, 0], d[0, 3] = -1.0, 1.0
            rows.append(sp.hstack([sp.kron(sp.eye(n), d), sp.csc_matrix((n, NU * n))]))
            kinds.append(np.ones(n, dtype=int))
        # Rows stay in metres: OSQP's tolerance is then a tolerance on the ZMP and Δx_c
        # themselves (normalising the rows made it ~1 mm on the ZMP).
        a = sp.vstack(rows, format="csc") @ sdiag
        self.kinds = np.concatenate(kinds)
        self.m = a.shape[0]
        self._lo = np.zeros(self.m)
        self._hi = np.zeros(self.m)
        self._ctw = augmented_output(model).T @ output_weights(params)   # (6, 3)
        self._terminal = terminal
        self.solver = osqp.OSQP()
        self.solver.setup(
            p, np.zeros(p.shape[0]), sp.csc_matrix(a), -_BIG * np.ones(self.m),
            _BIG * np.ones(self.m),
            verbose=False, warm_starting=True, polishing=params.polish, adaptive_rho=True,
            eps_abs=params.eps_abs, eps_rel=params.eps_rel, max_iter=params.max_iter,
            time_limit=params.time_limit_s, check_termination=5, scaling=10,
            adaptive_rho_interval=0)    # 0: OSQP times its rho updates from the setup cost
        self._prev: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self._prev = None

    @property
    def was_active(self) -> bool:
        """Whether the last solution had a binding bound (its duals are kept only for those)."""
        return self._prev is not None and bool(np.any(self._prev[1][self.nxs:]))

    def _vectors(self, state, yref, x_ss, ref, offset, dist):
        n = self.n
        q_x = -(yref.reshape(n, NY) @ self._ctw.T)          # (N, 6): −C_augᵀ W y^ref_j
        q_x[-1] -= self._terminal @ x_ss
        q = np.concatenate([q_x.reshape(-1), np.zeros(NU * n)]) * self.s * self.p_scale
        lo, hi = self._lo, self._hi
        lo[:NX] = hi[:NX] = self.model.a @ state
        lo[NX:self.nxs] = hi[NX:self.nxs] = 0.0
        i = self.nxs
        if self._zmp:
            margin = self.params.zmp_margin_m
            zmin = -np.inf if ref.zmp_min_m is None else ref.zmp_min_m + margin
            zmax = np.inf if ref.zmp_max_m is None else ref.zmp_max_m - margin
            lo[i:i + 2 * n] = (zmin - offset + np.zeros((n, 2))).reshape(-1)
            hi[i:i + 2 * n] = (zmax - offset + np.zeros((n, 2))).reshape(-1)
            i += 2 * n
        if self._rel:
            lo[i:i + n] = self.params.rel_disp_min_m + dist
            hi[i:i + n] = self.params.rel_disp_max_m + dist
        return q, np.clip(lo, -_BIG, _BIG), np.clip(hi, -_BIG, _BIG)

    def solve(self, state, yref, x_ss, ref, offset, dist, warm_u, warm_x) -> QpSolution:
        q, lo, hi = self._vectors(state, yref, x_ss, ref, offset, dist)
        self.solver.update(q=q, l=lo, u=hi)
        if self._prev is None or not self.was_active:
            # The unconstrained optimum: exact when no bound binds.
            z0 = np.concatenate([warm_x.reshape(-1), warm_u]) / self.s
            self.solver.warm_start(x=z0, y=np.zeros(self.m))
        else:
            z_prev, y_prev = self._prev
            self.solver.warm_start(x=self._shift(z_prev), y=self._shift_duals(y_prev))
        res = self.solver.solve(raise_error=False)
        info = res.info
        z = res.x
        if info.status not in _OK or z is None or not np.all(np.isfinite(z)):
            self.reset()
            return QpSolution(None, None, info.status, int(info.iter), float(info.run_time), 0, 0)
        y = res.y[self.nxs:]
        kinds = self.kinds[self.nxs:]
        active = np.abs(y) > _ACTIVE_TOL
        y_keep = res.y.copy()
        y_keep[self.nxs:][~active] = 0.0
        self._prev = (z.copy(), y_keep)
        zp = z * self.s
        return QpSolution(zp[self.nxs:], zp[:self.nxs].reshape(self.n, NX), info.status,
                          int(info.iter), float(info.run_time),
                          int(np.sum(active & (kinds == 0))), int(np.sum(active & (kinds == 1))))

    def _shift(self, z: np.ndarray) -> np.ndarray:
        xs, us = z[:self.nxs].reshape(self.n, NX), z[self.nxs:].reshape(self.n, NU)
        return np.concatenate([np.vstack([xs[1:], xs[-1:]]).reshape(-1),
                               np.vstack([us[1:], us[-1:]]).reshape(-1)])

    def _shift_duals(self, y: np.ndarray) -> np.ndarray:
        out = y.copy()
        start = 0
        for kind, width in ((-1, NX), (0, 2), (1, 1)):
            cnt = int(np.sum(self.kinds == kind))
            if cnt:
                seg = y[start:start + cnt]
                out[start:start + cnt - width] = seg[width:]
                start += cnt
        return out
