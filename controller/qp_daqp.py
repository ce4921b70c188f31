"""The constrained MPC of one axis as a DAQP problem: the condensed QP of eq. 18, built once,
updated per tick, its working set warm-started (``MpcParams.solver = "daqp"``, the default).

DAQP (Arnström, Bemporad & Axehill 2022) is a dual active-set method for dense QPs: it solves
½ Uᵀ H U + gᵀ U subject to lo ≤ A U ≤ hi exactly on its working set, so its answer is the
optimum to round-off once the working set is right, and a tick that keeps the last working set
costs a factorisation update, not a new solve.

Condensed form. The decision is the stacked jerks U (2N) of eq. 17; H and g = F_x X_k +
F_r Y^ref + F_s X_ss are :func:`controller.prediction.condense`'s. The constraint rows are the
condensed output map: the predicted shifted ZMPs p̃_{k+j} = Y_x X_k + Y_u U inside the support
polygon minus the offset (eq. 10), and Δx_c + L = c2 − c1 inside [L + e⁻, L + e⁺] (eq. 20,
x axis only, softened: below). A (≤ (3N + 2) × (2N + 2)) and H are fixed per parameter set; a tick
changes g and the bounds.

Diagonal scaling, as in the OSQP form (:mod:`controller.qp`): the solver's variable is ũ = T u
(m/s², the acceleration change per step) and the cost is normalised to a unit largest Hessian
diagonal, so H̃ has entries of order one instead of 1e-6 … 1e-3 and DAQP's dual tolerances mean
the same thing for every weight set. Rows stay in metres: ``daqp_primal_tol_m`` is then a
tolerance on the ZMP and Δx_c themselves.

Eq. 20 as an exact-penalty soft constraint. A hard eq. 20 can leave the QP infeasible: after
ticks that applied the closed form (an over-budget solve), Δx_c may be where no jerk keeps it
inside the bound at k+1 while the ZMPs stay in their polygons, and every later tick falls back.
So the eq. 20 rows carry two slacks σ⁺, σ⁻ ≥ 0 (m), one per side for the whole horizon:
e⁻ − σ⁻ ≤ Δx_c ≤ e⁺ + σ⁺, priced ``REL_DISP_PENALTY`` (ρ) per metre in the cost (plus ½σ²,
which keeps the Hessian positive definite). ρ is far above any multiplier of the hard bound
(≤ 0.013 on the bench walk, in the normalised cost), so whenever the bound can be kept the
slacks are zero and the answer is the hard QP's (the exact-penalty property); when it cannot,
the plan brings Δx_c back as fast as the ZMP bounds allow instead of giving up.

Warm start. DAQP keeps its working set when only g and the bounds are updated. On the bench walk
(N = 72, ±3 cm eq. 20 bound, x axis) that takes a median of 1 iteration per constrained tick,
against 18 with the working set shifted by one step and 29 from an empty one: the binding rows
sit at fixed horizon positions (the steps where Δx_c rests on its bound, and the last step),
not at fixed times. After a tick the closed form solved (no bound binds), or a failed solve, the
next solve starts from the empty working set.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from controller.model import NU, AxisModel
from controller.params import MpcParams
from controller.prediction import NY, Condensed
from controller.qp import BoundedAxisQp, QpSolution

_INF = 1e30            # DAQP's infinity (DAQP_INF): such a bound is never activated
REL_DISP_PENALTY = 1e4  # ρ of the eq. 20 slacks, per metre of the normalised cost
_STATUS = {1: "solved", 2: "solved", -1: "infeasible", -2: "cycling", -3: "unbounded",
           -4: "iteration limit", -5: "nonconvex", -6: "overdetermined initial working set",
           -7: "time limit"}


class DaqpAxisQp(BoundedAxisQp):
    """The condensed QP of one axis in a DAQP workspace (built once per parameter set)."""

    def __init__(self, model: AxisModel, params: MpcParams, cond: Condensed,
                 constrain_rel_disp: bool):
        super().__init__(model, params, constrain_rel_disp)
        n = self.n
        self.cond = cond
        self.u_scale = 1.0 / model.a[0, 1]             # u = u_scale · ũ (1/T)
        zmp_rows = [j * NY + i for j in range(n) for i in range(2)] if self._zmp else []
        rel_rows = [j * NY + 2 for j in range(n)] if self._rel else []
        rows = np.array(zmp_rows + rel_rows, dtype=int)
        self._nz = nz = len(zmp_rows)
        self._nr = nr = len(rel_rows)
        self._ns = ns = 2 if nr else 0                              # σ⁺, σ⁻ (m)
        self.m = nz + nr + ns
        nu = NU * n
        h = cond.h * self.u_scale ** 2
        self.cost_scale = 1.0 / float(np.max(np.diag(h)))
        self.h = np.eye(nu + ns)
        self.h[:nu, :nu] = h * self.cost_scale
        # rows on [ũ, σ⁺, σ⁻]: the ZMPs, Δx_c + L − σ⁺ + σ⁻ (eq. 20), σ⁺ ≥ 0, σ⁻ ≥ 0
        self.a = np.zeros((self.m, nu + ns))
        self.a[:nz + nr, :nu] = cond.yu[rows] * self.u_scale
        if ns:
            self.a[nz:nz + nr, nu] = -1.0
            self.a[nz:nz + nr, nu + 1] = 1.0
            self.a[nz + nr:, nu:] = np.eye(ns)
        self._yx = np.zeros((self.m, cond.yx.shape[1]))           # free response rows
        self._yx[:nz + nr] = cond.yx[rows]
        # g̃ = c·T⁻¹·(F_x X + F_r Y^ref + F_s X_ss), one product on [X, Y^ref, X_ss].
        self._g = np.ascontiguousarray(
            np.hstack([cond.f_x, cond.f_r, cond.f_s]) * (self.u_scale * self.cost_scale))
        self._f = np.full(nu + ns, REL_DISP_PENALTY)
        # Constant parts of the bounds: eq. 20 on c2 − c1 (Δx_c + L) and the ZMP placeholders.
        self._lo0 = np.full(self.m, -_INF)
        self._hi0 = np.full(self.m, _INF)
        self._lo0[nz:nz + nr] = params.rel_disp_min_m + model.distance_m
        self._hi0[nz:nz + nr] = params.rel_disp_max_m + model.distance_m
        self._lo0[nz + nr:] = 0.0
        self.solver = daqp.Model()
        flag, _ = self.solver.setup(self.h, self._f.copy(), self.a, self._hi0.copy(),
                                    self._lo0.copy())
        if flag < 0:
            raise ValueError(f"DAQP setup failed (exit flag {flag}): the condensed Hessian is "
                             f"not positive definite for these weights")
        self.solver.settings = {"iter_limit": params.max_iter, "time_limit": params.time_limit_s,
                                "primal_tol": params.daqp_primal_tol_m}
        self._cold = True
        self._active = False

    def reset(self) -> None:
        """Start the next solve from the empty working set."""
        self._cold = True
        self._active = False

    @property
    def was_active(self) -> bool:
        """Whether the last solution had a binding bound (its working set is kept)."""
        return self._active

    def bounds(self, state: np.ndarray, ref, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lo, hi of A ũ this tick: the bounds minus the free response Y_x X_k."""
        lo, hi = self._lo0.copy(), self._hi0.copy()
        if self._nz:
            margin = self.params.zmp_margin_m
            if ref.zmp_min_m is not None:
                lo[:self._nz] = (ref.zmp_min_m + (margin - offset)).reshape(-1)
            if ref.zmp_max_m is not None:
                hi[:self._nz] = (ref.zmp_max_m - (margin + offset)).reshape(-1)
        free = self._yx @ state
        lo -= free
        hi -= free
        return lo, hi

    def linear_term(self, state: np.ndarray, yref: np.ndarray, x_ss: np.ndarray) -> np.ndarray:
        """g̃ of this tick in the solver's scaled variables (and ρ on the slacks)."""
        f = self._f.copy()
        f[:self._g.shape[0]] = self._g @ np.concatenate([state, yref, x_ss])
        return f

    def solve(self, state, yref, x_ss, ref, offset, dist, warm_u=None, warm_x=None) -> QpSolution:
        """One tick (``dist`` and the warm primal guesses are not needed: the eq. 20 rows are
        built in and DAQP warm-starts from its working set)."""
        t0 = time.perf_counter()
        lo, hi = self.bounds(state, ref, offset)
        f = self.linear_term(state, yref, x_ss)
        if self._cold:
            self.solver.update(f=f, bupper=hi, blower=lo, sense=np.zeros(self.m, dtype=np.intc))
            self._cold = False
        else:
            self.solver.update(f=f, bupper=hi, blower=lo)
        x, _, flag, info = self.solver.solve()
        elapsed = time.perf_counter() - t0
        iters = int(info["iterations"])
        status = _STATUS.get(flag, f"exit flag {flag}")
        if flag not in (1, 2) or not math.isfinite(float(x.sum())):
            self.reset()
            return QpSolution(None, None, status, iters, elapsed, 0, 0)
        active = np.flatnonzero(info["lam"][:self._nz + self._nr])   # the slacks' rows aside
        n_zmp = int(np.count_nonzero(active < self._nz))
        self._active = len(active) > 0
        u = x[:NU * self.n] * self.u_scale
        return QpSolution(u, self.cond.rollout(state, u), status, iters, elapsed,
                          n_zmp, len(active) - n_zmp)
