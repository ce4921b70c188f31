"""A high-accuracy reference solve of one tick's constrained MPC QP (eq. 18), to measure the
solvers' accuracy against (``tandem bench mpc``, tests). Not on the control path.

The QP is rebuilt from the stacked state prediction X = S_x X_k + S_u U of
:func:`controller.prediction.condense` and the model's C (not from the solvers' own rows), the
variables scaled as ũ = T u. Its optimum is *certified*: a cold DAQP solve only proposes the
active set W; the equality-constrained problem on W is solved directly (Cholesky of H, QR of
the active rows), rows found violated join W and wrong-signed multipliers leave it, and the
result is accepted only if it satisfies every optimality condition (feasible to 1e-10 m,
multipliers of the right sign, stationarity to 1e-9 of ‖g‖). Otherwise
quadprog (Goldfarb–Idnani, direct linear algebra, no tolerances, but ~30 ms at N = 72) solves
it. The QP is strictly convex, so a point that passes the KKT check is the unique optimum,
whichever solver proposed it. A QP DAQP finds infeasible is reported infeasible.

H and the rows are fixed per parameter set, so the proposing DAQP workspace is set up once per
:class:`ReferenceSolver` and each solve only updates g and the bounds and starts from an empty
working set, as a fresh ``daqp.solve`` does (same working sets; ``daqp.solve`` redid the setup
every call: 12.5 against 1.4 ms a solve at N = 144, 128 against 12 ms at N = 288).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
import quadprog
import scipy.linalg

from controller.model import NU, NX
from controller.mpc import AxisController, AxisReference

_CERT_PRIMAL_TOL_M = 1e-10
_CERT_STATIONARITY = 1e-9
_DAQP_INFEASIBLE = -1
_DAQP_PRIMAL_TOL = 1e-9


class InfeasibleQp(ValueError):
    """The tick's QP has no feasible point (e.g. the state already violates eq. 20 at k+1)."""


@dataclass(frozen=True)
class ReferenceQp:
    """½ ũᵀ H ũ + gᵀ ũ subject to lo ≤ A ũ ≤ hi (±inf: no bound), with u = u_scale · ũ."""

    h: np.ndarray
    g: np.ndarray
    a: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    u_scale: float


class ReferenceSolver:
    """The reference QP of one axis controller's parameters (the bounds it enables: ZMP, and
    eq. 20 on x), its fixed parts built once."""

    def __init__(self, ctrl: AxisController):
        if ctrl.params.controller == "lqr":
            raise ValueError("the reference QP is the MPC's: build it from an MPC controller")
        self.ctrl = ctrl
        p, model, cond, n = ctrl.params, ctrl.model, ctrl.cond, ctrl.n
        self.u_scale = s = 1.0 / model.a[0, 1]
        h = cond.h * s * s
        self._c = c = 1.0 / np.max(np.diag(h))
        self.h = h * c
        self.r = np.linalg.cholesky(self.h).T                           # H = RᵀR
        su = cond.su.reshape(n, NX, NU * n) * s
        rows = []
        if p.constrain_zmp:
            rows += [np.einsum("k,jkm->jm", model.c[i], su) for i in range(2)]
        if p.constrain_rel_disp and model.axis == "x":
            rows.append(su[:, 3] - su[:, 0])
        self.a = np.vstack(rows) if rows else np.zeros((0, NU * n))
        self.m = scipy.linalg.solve_triangular(self.r, self.a.T, trans="T").T  # A R⁻¹
        self._daqp: daqp.Model | None = None        # set up on the first solve (H, A fixed)

    def qp(self, state: np.ndarray, ref: AxisReference) -> ReferenceQp:
        """The tick's QP from ``state`` (6,) and ``ref``."""
        ctrl = self.ctrl
        p, model, cond, n = ctrl.params, ctrl.model, ctrl.cond, ctrl.n
        yref = ctrl._stacked_ref(ref.zmp_ref_m)
        x_ss = ctrl._steady_state(yref[-3:])
        g = (cond.f_x @ state + cond.f_r @ yref + cond.f_s @ x_ss) * (self.u_scale * self._c)
        free = (cond.sx @ state).reshape(n, NX)
        lo, hi = [], []
        if p.constrain_zmp:
            for i in range(2):                  # robot i's physical ZMP, every step
                z_free = free @ model.c[i] + model.offset[i]
                lo.append((-np.inf if ref.zmp_min_m is None
                           else ref.zmp_min_m[:, i] + p.zmp_margin_m) - z_free)
                hi.append((np.inf if ref.zmp_max_m is None
                           else ref.zmp_max_m[:, i] - p.zmp_margin_m) - z_free)
        if p.constrain_rel_disp and model.axis == "x":
            d_free = free[:, 3] - free[:, 0] - model.distance_m
            lo.append(p.rel_disp_min_m - d_free)
            hi.append(p.rel_disp_max_m - d_free)
        lo_v = np.concatenate(lo) if lo else np.zeros(0)
        hi_v = np.concatenate(hi) if hi else np.zeros(0)
        return ReferenceQp(self.h, g, self.a, lo_v, hi_v, self.u_scale)

    def solve(self, qp: ReferenceQp) -> tuple[np.ndarray, np.ndarray]:
        """The optimal stacked jerks U* (2N, m/s³) and multipliers (per row, > 0 at an upper
        bound, < 0 at a lower one), certified by the KKT conditions; raises
        :class:`InfeasibleQp` when the QP has no solution."""
        if len(qp.a):
            lo = np.where(np.isfinite(qp.lo), qp.lo, -1e30)
            hi = np.where(np.isfinite(qp.hi), qp.hi, 1e30)
            _, _, flag, info = self._propose(qp, lo, hi)
            if flag == _DAQP_INFEASIBLE:
                # DAQP's dual ray; at N = 72 quadprog agreed on every such tick of the bench
                # (264 of 264), and at N = 288 it takes seconds to say so
                raise InfeasibleQp("DAQP: the constraints are inconsistent")
            lam = info["lam"]
        else:
            lam = np.zeros(0)
        sol = self._on_working_set(qp, lam)
        return sol if sol is not None else quadprog_solve(qp)

    def _propose(self, qp: ReferenceQp, lo: np.ndarray, hi: np.ndarray):
        """A cold DAQP solve of ``qp`` (bounds with ±1e30 for none): in this solver's workspace
        when ``qp`` has its H and rows (only g and the bounds change), else a fresh one."""
        if qp.h is not self.h or qp.a is not self.a:
            return daqp.solve(qp.h, qp.g, qp.a, hi, lo, primal_tol=_DAQP_PRIMAL_TOL)
        cold = np.zeros(len(lo), dtype=np.intc)          # empty working set, every solve
        if self._daqp is None:
            self._daqp = daqp.Model()
            flag, _ = self._daqp.setup(self.h, qp.g, self.a, hi, lo, cold)
            if flag < 0:
                raise ValueError(f"DAQP setup failed (exit flag {flag})")
            self._daqp.settings = {"primal_tol": _DAQP_PRIMAL_TOL}
        else:
            self._daqp.update(f=qp.g, bupper=hi, blower=lo, sense=cold)
        return self._daqp.solve()

    def u0(self, state: np.ndarray, ref: AxisReference) -> np.ndarray | None:
        """u0* (2,) of the tick, or None when its QP has no solution."""
        try:
            u, _ = self.solve(self.qp(state, ref))
        except InfeasibleQp:
            return None
        return u[:NU]

    def _on_working_set(self, qp: ReferenceQp, lam: np.ndarray, rounds: int = 8):
        """The exact optimum on the proposed working set W (signs from ``lam``), refined: rows
        violated by more than the certificate's tolerance join W, wrong-signed multipliers
        leave it. None unless the result satisfies every KKT condition."""
        upper = lam > 0
        w = np.flatnonzero(lam)
        for _ in range(rounds):
            if len(w) > len(qp.g):              # more active rows than unknowns: dependent
                return None
            u, mult = self._equality_solve(qp, w, upper)
            r = kkt_residuals(qp, u, mult)
            wrong = np.flatnonzero(np.where(upper[w], mult[w] < 0, mult[w] > 0))
            if r["primal_violation_m"] <= _CERT_PRIMAL_TOL_M and not len(wrong):
                return (u, mult) if r["stationarity"] <= _CERT_STATIONARITY else None
            ax = qp.a @ (u / qp.u_scale)
            over, under = ax - qp.hi > _CERT_PRIMAL_TOL_M, qp.lo - ax > _CERT_PRIMAL_TOL_M
            upper = np.where(over, True, np.where(under, False, upper))
            keep = np.setdiff1d(w, w[wrong])
            w = np.union1d(keep, np.flatnonzero(over | under))
        return None

    def _equality_solve(self, qp: ReferenceQp, w: np.ndarray, upper: np.ndarray):
        """min ½ ũᵀHũ + gᵀũ s.t. the rows W at their bounds, via H = RᵀR (y = Rũ, M = A R⁻¹) and
        a QR factorisation of M_Wᵀ (no normal equations: cond(R) = √cond(H))."""
        v = scipy.linalg.solve_triangular(self.r, qp.g, trans="T")        # R⁻ᵀ g
        y = -v
        mult = np.zeros(len(qp.a))
        if len(w):
            m_w = self.m[w]
            b_w = np.where(upper[w], qp.hi[w], qp.lo[w])
            q, rr = np.linalg.qr(m_w.T)
            # y = −v + M_Wᵀ μ with M_W y = b_W: (M_W M_Wᵀ) μ = b_W + M_W v; λ_W = −μ
            z = scipy.linalg.solve_triangular(rr, b_w + m_w @ v, trans="T")
            y = y + q @ z
            mult[w] = -scipy.linalg.solve_triangular(rr, z)
        return scipy.linalg.solve_triangular(self.r, y) * qp.u_scale, mult


def quadprog_solve(qp: ReferenceQp) -> tuple[np.ndarray, np.ndarray]:
    """``qp`` solved by quadprog: (U*, multipliers) as :meth:`ReferenceSolver.solve`; raises
    :class:`InfeasibleQp` when it has no solution."""
    lo_ok, hi_ok = np.isfinite(qp.lo), np.isfinite(qp.hi)
    # quadprog: min ½ xᵀGx − aᵀx s.t. Cᵀx ≥ b; rows lo ≤ A x as A x ≥ lo, A x ≤ hi as −A x ≥ −hi.
    c_t = np.vstack([qp.a[lo_ok], -qp.a[hi_ok]]).T
    b = np.concatenate([qp.lo[lo_ok], -qp.hi[hi_ok]])
    try:
        x, _, _, _, lam, _ = quadprog.solve_qp(qp.h, -qp.g, c_t, b)
    except ValueError as exc:        # quadprog: "constraints are inconsistent, no solution"
        raise InfeasibleQp(str(exc)) from None
    mult = np.zeros(len(qp.a))
    nl = int(lo_ok.sum())
    mult[np.flatnonzero(lo_ok)] -= lam[:nl]
    mult[np.flatnonzero(hi_ok)] += lam[nl:]
    return x * qp.u_scale, mult


def kkt_residuals(qp: ReferenceQp, u: np.ndarray, mult: np.ndarray) -> dict[str, float]:
    """Optimality of (U, multipliers) with λ > 0 at an upper bound and < 0 at a lower one:
    stationarity ‖H ũ + g + Aᵀλ‖∞ relative to ‖g‖∞, primal violation (m), and
    complementarity max |λ_i| · (distance of row i from the bound λ_i says is active)."""
    x = u / qp.u_scale
    ax = qp.a @ x
    stat = qp.h @ x + qp.g + qp.a.T @ mult
    viol = max(0.0, float(np.max(qp.lo - ax, initial=0.0)), float(np.max(ax - qp.hi, initial=0.0)))
    gap = np.where(mult > 0, qp.hi - ax, np.where(mult < 0, ax - qp.lo, 0.0))
    return {"stationarity": float(np.max(np.abs(stat)) / max(np.max(np.abs(qp.g)), 1e-300)),
            "primal_violation_m": viol,
            "complementarity": float(np.max(np.abs(gap * mult), initial=0.0))}
