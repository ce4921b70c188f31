"""The constrained MPC of one axis as a DAQP problem: the condensed QP of eq. 18, built once,
its bounds updated per tick, its working set warm-started (``MpcParams.solver = "daqp"``, the
default).

DAQP (Arnström, Bemporad & Axehill 2022) is a dual active-set method for dense QPs: it solves
½ Uᵀ H U + gᵀ U subject to lo ≤ A U ≤ hi exactly on its working set, so its answer is the
optimum to round-off once the working set is right, and a tick that keeps the last working set
costs a factorisation update, not a new solve.

Condensed form. The decision is the stacked jerks U (2N) of eq. 17; H and g = F_x X_k +
F_r Y^ref + F_s X_ss are :func:`controller.prediction.condense`'s. The constraint rows are the
condensed output map: the predicted shifted ZMPs p̃_{k+j} = Y_x X_k + Y_u U inside the support
polygon minus the offset (eq. 10), and Δx_c + L = c2 − c1 inside [L + e⁻, L + e⁺] (eq. 20,
x axis only, softened: below). A (≤ (3N + 2) × (2N + 2)) and H are fixed per parameter set.

Centred on the closed form. The unconstrained optimum U* = −H⁻¹ g (the closed form the
controller has anyway) is affine in z = [X_k, zmp_ref] (eq. 10, 16), and so are its bounded
outputs y* = Y_x X_k + Y_u U*. The solver's variable is the correction δ = U − U*: the cost is
½ δᵀ H δ (+ a constant) and the bounds are the bounds minus y*. So a tick changes only the
bounds, one product on z makes them, and DAQP, set up with no linear term, updates them without
its O(N²) transform of g (3 instead of ~45 µs at N = 72). The same lo ≤ 0 ≤ hi test says
whether the closed form is feasible, i.e. the QP's exact optimum (all multipliers zero).

Diagonal scaling, as in the OSQP form (:mod:`controller.qp`): the solver's variable is δ̃ = T δ
(m/s², the acceleration change per step) and the cost is normalised to a unit largest Hessian
diagonal, so H̃ has entries of order one instead of 1e-6 … 1e-3 and DAQP's dual tolerances mean
the same thing for every weight set. Rows stay in metres: ``daqp_primal_tol_m`` is then a
tolerance on the ZMP and Δx_c themselves.

Eq. 20 as an exact-penalty soft constraint. A hard eq. 20 can leave the QP infeasible: after
ticks that applied the closed form (an over-budget solve), Δx_c may be where no jerk keeps it
inside the bound at k+1 while the ZMPs stay in their polygons, and every later tick falls back.
So the eq. 20 rows carry two slacks σ⁺, σ⁻ ≥ 0 (m), one per side for the whole horizon:
e⁻ − σ⁻ ≤ Δx_c ≤ e⁺ + σ⁺, priced ``REL_DISP_PENALTY`` (ρ) per metre in the cost, plus ½ρσ²
(which keeps the Hessian positive definite, and changes nothing at σ = 0). ρ is far above any
multiplier of the hard bound (≤ 0.013 on the bench walk, in the normalised cost), so whenever
the bound can be kept the slacks are zero and the answer is the hard QP's (the exact-penalty
property); when it cannot, the plan brings Δx_c back as fast as the ZMP bounds allow instead of
giving up. Centred like U, the slacks' variables are σ + 1 m (their unconstrained optimum is
−ρ/ρ = −1 m), bounded below by 1 m: of order one, so the eq. 20 rows, which add σ⁻ − σ⁺, lose
nothing to round-off (with a unit quadratic weight the centre would be −ρ, and Δx_c would be
kept only to ~ρ·1e-16 m).

The relaxation first. With both kinds of bound on (x axis), a tick first solves the QP without
the ZMP rows (a third of the rows DAQP checks each iteration: 18 iterations took ~95 instead of
~200 µs) and keeps that answer when it meets the ZMP bounds too, to ``daqp_primal_tol_m``: a
relaxation's optimum that is feasible is the full QP's optimum. Otherwise, and on the ticks
after one where a ZMP row bound, the full QP is solved (within what is left of the budget).
Having no linear term, the relaxation is solved in the span of its rows (N + 2 variables
instead of 2N + 2), since DAQP's work per solve grows with the number of variables (measured
on the bench walk: a 1-iteration solve ~39 → ~27 µs, an 11–16-iteration one ~65 → ~43 µs).

Warm start. DAQP keeps its working set when only the bounds are updated. On the bench walk
(N = 72, ±3 cm eq. 20 bound, x axis) that takes a median of 1 iteration per constrained tick,
against 18 with the working set shifted by one step and 29 from an empty one: the binding rows
sit at fixed horizon positions (the steps where Δx_c rests on its bound, and the last step),
not at fixed times. After a tick the closed form solved (no bound binds), or a failed solve, the
next solve starts from a working set of only the slacks' bounds.
"""

from __future__ import annotations

import time

import daqp
import numpy as np

from controller.model import NU, AxisModel
from controller.params import MpcParams
from controller.prediction import NY, Condensed
from controller.qp import BoundedAxisQp, QpSolution
from controller.qp_kernels import centre_bounds, corrected_jerks, rows_within

_INF = 1e30            # DAQP's infinity (DAQP_INF): such a bound is never activated
REL_DISP_PENALTY = 1e4  # ρ of the eq. 20 slacks, per metre of the normalised cost
_SLACK_CENTRE_M = 1.0   # −(the slacks' unconstrained optimum): ρ / ρ
_ACTIVE_LOWER = 3       # DAQP sense bits ACTIVE | LOWER: start with the row on its lower bound
_FEASIBLE_TOL_M = 1e-9  # the closed form is the optimum when it violates no bound by more
_STATUS = {1: "solved", 2: "solved", -1: "infeasible", -2: "cycling", -3: "unbounded",
           -4: "iteration limit", -5: "nonconvex", -6: "overdetermined initial working set",
           -7: "time limit"}


class DaqpAxisQp(BoundedAxisQp):
    """The condensed QP of one axis in a DAQP workspace (built once per parameter set), centred
    on the closed form ``u_star`` = (U_z, U_c): U* = U_z z + U_c for z = [X_k, zmp_ref (2N)]."""

    def __init__(self, model: AxisModel, params: MpcParams, cond: Condensed,
                 constrain_rel_disp: bool, u_star: tuple[np.ndarray, np.ndarray]):
        super().__init__(model, params, constrain_rel_disp)
        n = self.n
        self.cond = cond
        self.u_scale = s = 1.0 / model.a[0, 1]          # u = u_scale · ũ (1/T)
        zmp_rows = [j * NY + i for j in range(n) for i in range(2)] if self._zmp else []
        rel_rows = [j * NY + 2 for j in range(n)] if self._rel else []
        rows = np.array(zmp_rows + rel_rows, dtype=int)
        self._nz = nz = len(zmp_rows)
        self._nb = nb = nz + len(rel_rows)                     # rows with a bound of their own
        ns = 2 if rel_rows else 0                              # σ⁺, σ⁻ (m)
        self.m = m = nb + ns
        nu = NU * n
        h = cond.h * s ** 2
        self.h = np.eye(nu + ns) * REL_DISP_PENALTY                # the slacks' ½ρσ²
        self.h[:nu, :nu] = h / float(np.max(np.diag(h)))
        # rows on [δ̃, σ⁺ + 1, σ⁻ + 1] (m): the ZMPs, Δx_c + L − σ⁺ + σ⁻ (eq. 20), σ⁺ ≥ 0, σ⁻ ≥ 0
        self.a = np.zeros((m, nu + ns))
        self.a[:nb, :nu] = cond.yu[rows] * s
        if ns:
            self.a[nz:nb, nu] = -1.0
            self.a[nz:nb, nu + 1] = 1.0
            self.a[nb:, nu:] = np.eye(ns)
        # The closed form's bounded outputs y* = Y_x X_k + Y_u U* = y_z z + y_c.
        u_z, u_c = u_star
        self._u_zt, self._u_c = np.ascontiguousarray(u_z.T), np.ascontiguousarray(u_c)
        y_z = cond.yu[rows] @ u_z
        y_z[:, :cond.yx.shape[1]] += cond.yx[rows]
        self._y_zt = np.ascontiguousarray(y_z.T)                # (len z, rows): see the kernel
        y_c = cond.yu[rows] @ u_c
        # The bounds minus y*, less the ZMP limits a tick adds: margin and offset (eq. 10) on
        # the ZMP rows, eq. 20 on c2 − c1 (Δx_c + L).
        margin = params.zmp_margin_m
        offset = np.tile(model.offset, n)[:nz]
        self._lo_c = np.concatenate([margin - offset, np.full(nb - nz, params.rel_disp_min_m
                                                               + model.distance_m)]) - y_c
        self._hi_c = np.concatenate([-(margin + offset), np.full(nb - nz, params.rel_disp_max_m
                                                                  + model.distance_m)]) - y_c
        self._lo = np.full(m, _SLACK_CENTRE_M)       # the slacks' rows keep theirs: σ + 1 ≥ 1
        self._hi = np.full(m, _INF)
        self._y = np.empty(nb)
        self._lo_rows, self._hi_rows = self._lo[:nb], self._hi[:nb]   # views the kernel fills
        # no ZMP bound this tick (or none enabled): rows the kernel leaves at ∓1e30 (none)
        self._no_min = np.full((nz // 2, 2), -_INF)
        self._no_max = np.full((nz // 2, 2), _INF)
        sense = np.zeros(m, dtype=np.intc)
        sense[nb:] = _ACTIVE_LOWER                    # σ = 0 unless eq. 20 cannot be kept
        self._full = _Workspace(self.h, self.a, self._lo, self._hi, sense, params)
        # The relaxation without the ZMP rows (x axis, both kinds of bound on): solved first;
        # when its answer keeps the ZMP bounds too it is the full QP's optimum (a relaxation's
        # optimum that is feasible), at a third of the rows for DAQP to check per iteration.
        # It has no linear term, so in w with x = R⁻¹ Q w (H = RᵀR, (A_r R⁻¹)ᵀ = Q L, Q
        # orthonormal) it is ½‖w‖² subject to lo ≤ Lᵀ w ≤ hi: the same rows and multipliers
        # on N + 2 variables instead of 2N + 2 (the optimum's R x lies in the rows' span).
        self._relaxed = None
        if nz and nb > nz:
            import scipy.linalg  # here, not at import: scipy.linalg costs a start-up 0.25 s
            r = np.linalg.cholesky(self.h).T
            q, l_up = np.linalg.qr(scipy.linalg.solve_triangular(r, self.a[nz:].T, trans="T"))
            self._lift = np.ascontiguousarray(scipy.linalg.solve_triangular(r, q))  # x = lift w
            self._relaxed = _Workspace(np.eye(q.shape[1]), l_up.T, self._lo[nz:],
                                       self._hi[nz:], sense[nz:], params)
            self._a_zmp_t = np.ascontiguousarray((self.a[:nz] @ self._lift).T)  # rows_within
        self._primal_tol_m = params.daqp_primal_tol_m
        self._time_limit_s = params.time_limit_s
        self._active = self._zmp_binding = False

    def reset(self) -> None:
        """Start the next solve from the cold working set (the slacks' bounds only)."""
        self._full.cold = True
        if self._relaxed is not None:
            self._relaxed.cold = True
        self._active = self._zmp_binding = False

    @property
    def was_active(self) -> bool:
        """Whether the last solution had a binding bound (its working set is kept)."""
        return self._active

    def centre(self, z: np.ndarray, ref) -> bool:
        """Set this tick's bounds minus the closed form's outputs (z = [X_k, zmp_ref]); return
        whether the closed form meets them all (then it is the QP's exact optimum)."""
        zmin = self._no_min if ref.zmp_min_m is None or not self._nz else ref.zmp_min_m
        zmax = self._no_max if ref.zmp_max_m is None or not self._nz else ref.zmp_max_m
        worst = centre_bounds(self._y_zt, z, self._lo_c, self._hi_c, zmin, zmax, self._y,
                              self._lo_rows, self._hi_rows)
        return worst <= _FEASIBLE_TOL_M

    def solve(self, z: np.ndarray) -> QpSolution:
        """One tick on the bounds :meth:`centre` set for z; the stacked jerks U* + δ."""
        t0 = time.perf_counter()
        nz, iters, budget = self._nz, 0, self._time_limit_s
        if self._relaxed is not None and not self._zmp_binding:
            w, flag, lam, iters = self._relaxed.solve()
            if flag in (1, 2) and self._zmp_rows_hold(w):
                return self._solution(z, self._lift @ w, flag, lam, 0, self._nb - nz, iters, t0)
            budget = max(budget - (time.perf_counter() - t0), 1e-6)   # what is left of it
        self._full.time_limit(budget)
        x, flag, lam, more = self._full.solve()
        return self._solution(z, x, flag, lam, nz, self._nb, iters + more, t0)

    def _zmp_rows_hold(self, w: np.ndarray) -> bool:
        """Whether the relaxation's answer w keeps the ZMP bounds (to DAQP's tolerance)."""
        nz = self._nz
        return rows_within(self._a_zmp_t, w, self._lo[:nz], self._hi[:nz], self._primal_tol_m,
                           self._y[:nz])

    def _solution(self, z, x, flag, lam, nz, nb, iters, t0) -> QpSolution:
        """U* + δ from DAQP's answer, or no jerks (and a cold start next) when it failed."""
        elapsed = time.perf_counter() - t0
        status = _STATUS.get(flag) or f"exit flag {flag}"
        u = np.empty(self._u_c.shape[0])
        n_zmp = n_rel = 0
        finite = flag in (1, 2)
        if finite:
            n_zmp, n_rel, finite = corrected_jerks(self._u_zt, z, self._u_c, x, self.u_scale,
                                                   lam, nz, nb, u)
        if not finite:
            self.reset()
            return QpSolution(None, None, status, iters, elapsed, 0, 0)
        self._active = n_zmp + n_rel > 0
        self._zmp_binding = n_zmp > 0         # then the next tick goes to the full QP directly
        return QpSolution(u, None, status, iters, elapsed, n_zmp, n_rel)


class _Workspace:
    """One DAQP model of the centred QP (rows ``a`` with bounds ``lo``, ``hi``: views that
    :meth:`DaqpAxisQp.centre` fills), and whether its next solve starts cold (``sense``)."""

    def __init__(self, h, a, lo, hi, sense, params: MpcParams):
        self.lo, self.hi, self.sense = lo, hi, sense
        self.solver = daqp.Model()
        flag, _ = self.solver.setup(h, None, np.ascontiguousarray(a), hi, lo, sense.copy())
        if flag < 0:
            raise ValueError(f"DAQP setup failed (exit flag {flag}): the condensed Hessian is "
                             f"not positive definite for these weights")
        self.solver.settings = {"iter_limit": params.max_iter, "time_limit": params.time_limit_s,
                                "primal_tol": params.daqp_primal_tol_m}
        self._limit_s = params.time_limit_s
        self.cold = True

    def time_limit(self, seconds: float) -> None:
        """The next solves' time budget (s)."""
        if seconds != self._limit_s:
            self.solver.settings = {"time_limit": seconds}
            self._limit_s = seconds

    def solve(self) -> tuple[np.ndarray, int, np.ndarray, int]:
        """(x, exit flag, multipliers, iterations) on the current bounds."""
        if self.cold:
            self.solver.update(bupper=self.hi, blower=self.lo, sense=self.sense.copy())
            self.cold = False
        else:
            self.solver.update(bupper=self.hi, blower=self.lo)
        x, _, flag, info = self.solver.solve()
        return x, flag, info["lam"], int(info["iterations"])
