"""Centralized controller of the pair (eq. 15–20): receding-horizon MPC solved by DAQP (or
OSQP), its unconstrained closed form, and the preview LQR of §6.2.1, on both horizontal axes.

Build once per parameter set (:class:`CentralizedController`), then call :meth:`step` each tick
with the pair's state and the horizon reference. A tick only updates the solver's vectors and
warm starts it. When the solver fails or exhausts its iteration/time budget the tick falls back
to the precomputed unconstrained gain and says so in the result; a non-finite state or reference
gives an error result with no command at all.
"""

from __future__ import annotations

import functools

import numpy as np

from controller.frozen import frozen_from
from controller.model import AXES, NU, NX, AxisModel, coupled_zmp_model
from controller.mpc_inputs import finite_sum, first_error, inputs_error, plain_inputs
from controller.mpc_kernels import INPUTS_NON_FINITE, X_NON_FINITE, closed_form_pair
from controller.mpc_types import AxisPlan, AxisReference, ControlResult
from controller.params import MpcParams, PairParams
from controller.prediction import NY, augmented_output, condense, output_weights, stage_state_cost
from controller.qp import AxisQp
from controller.qp_daqp import DaqpAxisQp
from controller.riccati import dare, lqr_gain

__all__ = ["AxisController", "AxisPlan", "AxisReference", "CentralizedController", "ControlResult"]


class AxisController:
    """Controller of one axis: a fixed parameter set, matrices built once."""

    def __init__(self, model: AxisModel, params: MpcParams):
        self.model = model
        self.params = params
        self.n = params.horizon_steps
        self._ca = augmented_output(model)
        self._dist = model.distance_m
        w = np.sqrt(np.diag(output_weights(params)))
        self._ss_map = np.linalg.pinv(w[:, None] * self._ca[:, [0, 3]]) * w[None, :]
        if params.controller == "lqr":
            self._init_lqr()
        else:
            self._init_mpc()

    # --- construction -------------------------------------------------------------------
    def _init_mpc(self) -> None:
        self.cond = condense(self.model, self.params)
        h_inv = np.linalg.inv(self.cond.h)
        # Unconstrained optimum U* = −H⁻¹ g = −K_x X − K_r Y^ref − K_s X_ss (the closed form).
        self.k_x = h_inv @ self.cond.f_x
        self.k_r = h_inv @ self.cond.f_r
        self.k_s = h_inv @ self.cond.f_s
        self._init_free_response()
        rel = self.params.constrain_rel_disp and self.model.axis == "x"
        if not self._constrained:
            self.qp = None
        elif self.params.solver == "daqp":
            self.qp = DaqpAxisQp(self.model, self.params, self.cond, rel, self._u_star)
        else:
            self.qp = AxisQp(self.model, self.params, self.cond.terminal, rel)

    def _init_free_response(self) -> None:
        """The closed form's outputs as affine maps of z = [X_k, zmp_ref (N, 2)]: u_0 and X_{k+1}
        (``_next``, 8 rows: all a tick applies) and the predicted CoMs and physical ZMPs (N, 2)
        each (``_pred``). Y^ref, X_ss, U* and the rollout are all affine in the state and the
        ZMP reference (eq. 10, 16), so a tick is one small matrix-vector product instead of a
        dozen array operations, and the 4N prediction rows are read only when a bound is
        checked or the diagnostics want them."""
        n, m = self.n, self.model
        nr = NY * n
        place = np.zeros((nr, 2 * n))                      # zmp_ref.ravel() → Y^ref's ZMP rows
        rows = (NY * np.arange(n)[:, None] + np.arange(2)).reshape(-1)
        place[rows, np.arange(2 * n)] = 1.0
        y_c = np.tile(np.concatenate([-m.offset, [self._dist]]), n)
        steady = np.zeros((NX, nr))                         # X_ss = steady · Y^ref
        steady[[0, 3], nr - NY:] = self._ss_map
        k_y = self.k_r + self.k_s @ steady                  # U* = −K_x X − k_y Y^ref
        u_z = np.hstack([-self.k_x, -(k_y @ place)])
        u_c = -(k_y @ y_c)
        cond = self.cond
        xs_z = cond.su @ u_z
        xs_z[:, :NX] += cond.sx
        xs_c = cond.su @ u_c
        com = (NX * np.arange(n)[:, None] + np.array([0, 3])).reshape(-1)
        big_c = np.kron(np.eye(n), m.c)
        self._u_star = (np.ascontiguousarray(u_z), u_c)     # U* = u_z z + u_c
        self._next = np.ascontiguousarray(np.vstack([u_z[:NU], xs_z[:NX]]))
        self._next0 = np.concatenate([u_c[:NU], xs_c[:NX]])
        self._pred = np.ascontiguousarray(np.vstack([xs_z[com], big_c @ xs_z]))
        self._pred0 = np.concatenate([xs_c[com], big_c @ xs_c + np.tile(m.offset, n)])

    def _init_lqr(self) -> None:
        a, b = self.model.a, self.model.b
        r = self.params.r * np.eye(NU)
        q = stage_state_cost(self.model, self.params)
        p = dare(a, b, q, r)
        self.k_fb = lqr_gain(a, b, p, r)
        a_cl = a - b @ self.k_fb
        s = np.linalg.inv(r + b.T @ p @ b) @ b.T
        ctw = self._ca.T @ output_weights(self.params)
        # Preview gains G_j = (R + BᵀPB)⁻¹ Bᵀ (A_clᵀ)^{j−1} C_augᵀ W, j = 1 … N.
        gains, m = [], np.eye(NX)
        for _ in range(self.n):
            gains.append(s @ m @ ctw)
            m = m @ a_cl.T
        # References beyond the horizon are held at the last one: Σ_{j>N} G_j = the tail.
        tail = s @ m @ np.linalg.inv(np.eye(NX) - a_cl.T) @ ctw
        gains[-1] = gains[-1] + tail
        self.k_preview = np.hstack(gains)    # (2, 3N) acting on stacked Y^ref
        # Predicted closed-loop states X_{k+1…k+N} = Φ_x X_k + Φ_r Y^ref, the reference beyond
        # the window held at its last value (Y_ext = E Y^ref).
        n, ny = self.n, NY
        ext = np.zeros((2 * n * ny, n * ny))
        ext[:n * ny] = np.eye(n * ny)
        ext[n * ny:] = np.tile(np.eye(ny), (n, 1)) @ np.eye(ny, n * ny, (n - 1) * ny)
        phi_x, phi_r = np.empty((n * NX, NX)), np.empty((n * NX, n * ny))
        sx, sr = np.eye(NX), np.zeros((NX, n * ny))
        for j in range(n):
            sr = a_cl @ sr + b @ (self.k_preview @ ext[j * ny:(j + n) * ny])
            sx = a_cl @ sx
            phi_x[j * NX:(j + 1) * NX], phi_r[j * NX:(j + 1) * NX] = sx, sr
        self._phi_x, self._phi_r = phi_x, phi_r
        self.qp = None

    @property
    def _constrained(self) -> bool:
        return self.params.constrain_zmp or (self.params.constrain_rel_disp and self.model.axis == "x")

    def feedback_gain(self) -> np.ndarray:
        """K (2×6) of the first input: u_k = −K X_k + (reference terms)."""
        if self.params.controller == "lqr":
            return self.k_fb
        return self.k_x[:NU].copy()  # X_ss and Y^ref enter as reference terms only

    # --- per tick -----------------------------------------------------------------------
    def _stacked_ref(self, zmp_ref: np.ndarray) -> np.ndarray:
        """Y^ref (3N,): shifted ZMP references (eq. 10, 16) and L, per step."""
        yref = np.empty((self.n, NY))
        yref[:, :2] = zmp_ref - self.model.offset
        yref[:, 2] = self._dist
        return yref.reshape(-1)

    def _steady_state(self, yref_last: np.ndarray) -> np.ndarray:
        """Standing state whose weighted outputs best match the last reference (X_ss)."""
        x_ss = np.zeros(NX)
        x_ss[[0, 3]] = self._ss_map @ yref_last
        return x_ss

    def step(self, state: np.ndarray, ref: AxisReference) -> AxisPlan:
        if self.params.controller == "lqr":
            yref = self._stacked_ref(ref.zmp_ref_m)
            u = -self.k_fb @ state + self.k_preview @ yref
            return self._plan_from_lqr(state, u, yref)
        qp = self.qp
        if isinstance(qp, DaqpAxisQp):
            return self._step_daqp(state, ref, qp)
        # The closed form is the QP's exact optimum whenever it violates no bound (all KKT
        # multipliers zero), so the solver only runs when a bound would bind. While a bound
        # binds (the last solve had active constraints) it runs directly from its warm start.
        if qp is not None and (qp.was_active or self.params.osqp_every_tick):
            return self._solve(state, ref, free=self.params.osqp_every_tick)
        z = np.concatenate((state, ref.zmp_ref_m.reshape(-1)))
        if qp is None:
            trajectories = functools.partial(self._free_trajectories, z)
        else:
            com, zmp = trajectories = self._free_trajectories(z)
            if not qp.feasible_outputs(zmp, com[:, 1] - com[:, 0] - self._dist, ref):
                return self._solve(state, ref, free=True)
            qp.reset()               # next warm start from the closed form, not a stale plan
            trajectories = _given(trajectories)
        out = self._next @ z
        out += self._next0
        return AxisPlan(jerk_m_s3=out[:NU], next_state=out[NU:], status="closed-form",
                        iterations=0, solver_time_s=0.0, fallback=None, active_zmp_bounds=0,
                        active_rel_disp_bounds=0, trajectories=trajectories)

    def _free_trajectories(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The closed form's predicted CoMs and physical ZMPs (N, 2) for z = [X_k, zmp_ref]."""
        pred = self._pred @ z
        pred += self._pred0
        n = self.n
        return pred[:2 * n].reshape(n, 2), pred[2 * n:].reshape(n, 2)

    def _step_daqp(self, state: np.ndarray, ref: AxisReference, qp: DaqpAxisQp) -> AxisPlan:
        """A tick with DAQP: its bounds centred on the closed form, which is the QP's exact
        optimum when it meets them all (no solve); otherwise DAQP finds the correction, from its
        last working set while a bound binds."""
        z = np.concatenate((state, ref.zmp_ref_m.reshape(-1)))
        if qp.centre(z, ref) and not self.params.osqp_every_tick:
            qp.reset()               # next warm start from the closed form, not a stale plan
            return self._closed_form_plan(z)
        sol = qp.solve(z)
        if sol.u is not None:
            return self._plan(state, sol.u, None, sol.status, sol.iterations, sol.solver_time_s,
                              None, sol.active_zmp, sol.active_rel_disp)
        yref = self._stacked_ref(ref.zmp_ref_m)
        u_free = self._closed_form(state, yref, self._steady_state(yref[-NY:]))
        return self._plan(state, u_free, None, sol.status, sol.iterations, sol.solver_time_s,
                          f"daqp {sol.status}: unconstrained closed form applied", 0, 0)

    def _closed_form_plan(self, z: np.ndarray, out: np.ndarray | None = None) -> AxisPlan:
        """The closed form's plan for z = [X_k, zmp_ref] (``out``: its u_0 and X_{k+1}, when
        the compiled tick made them already), its trajectories made on first use."""
        if out is None:
            out = self._next @ z
            out += self._next0
        return frozen_from(AxisPlan, {
            "jerk_m_s3": out[:NU], "next_state": out[NU:], "status": "closed-form",
            "iterations": 0, "solver_time_s": 0.0, "fallback": None, "active_zmp_bounds": 0,
            "active_rel_disp_bounds": 0,
            "trajectories": functools.partial(self._free_trajectories, z)})

    def _solve(self, state: np.ndarray, ref: AxisReference, free: bool) -> AxisPlan:
        """A tick the QP solves (``free``: the closed form, passed as the warm start, violates
        a bound), or the closed form with the reason when the solver gives no answer."""
        yref = self._stacked_ref(ref.zmp_ref_m)
        x_ss = self._steady_state(yref[-NY:])
        u_free = xs = None
        if free:
            u_free = self._closed_form(state, yref, x_ss)
            xs = self.cond.rollout(state, u_free)
        sol = self.qp.solve(state, yref, x_ss, ref, self.model.offset, self._dist, u_free, xs)
        if sol.u is not None:
            return self._plan(state, sol.u, sol.states, sol.status, sol.iterations,
                              sol.solver_time_s, None, sol.active_zmp, sol.active_rel_disp)
        if u_free is None:
            u_free = self._closed_form(state, yref, x_ss)
        fallback = f"{self.params.solver} {sol.status}: unconstrained closed form applied"
        return self._plan(state, u_free, None, sol.status, sol.iterations, sol.solver_time_s,
                          fallback, 0, 0)

    def _closed_form(self, state: np.ndarray, yref: np.ndarray, x_ss: np.ndarray) -> np.ndarray:
        """U* = −H⁻¹ g, the unconstrained optimum (precomputed gains)."""
        return -(self.k_x @ state + self.k_r @ yref + self.k_s @ x_ss)

    def _plan(self, state, u_all, xs, status, iters, t_s, fallback, act_zmp, act_rel) -> AxisPlan:
        """A tick's plan from the stacked jerks and, if the solver gave them, the predicted
        states (N, 6); without them X_{k+1} = A X_k + B u_0 and the horizon is rolled out on
        first use."""
        if xs is None:
            next_state = self.model.a @ state
            next_state += self.model.b @ u_all[:NU]
            trajectories = functools.partial(self._rollout_trajectories, state.copy(), u_all)
        else:
            next_state = xs[0].copy()
            trajectories = _given(self._trajectories(xs))
        return AxisPlan(
            jerk_m_s3=u_all[:NU].copy(), next_state=next_state,
            status=status, iterations=iters, solver_time_s=t_s, fallback=fallback,
            active_zmp_bounds=act_zmp, active_rel_disp_bounds=act_rel, trajectories=trajectories)

    def _rollout_trajectories(self, state, u_all) -> tuple[np.ndarray, np.ndarray]:
        return self._trajectories(self.cond.rollout(state, u_all))

    def _trajectories(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted CoMs and physical ZMPs (N, 2) of predicted states xs (N, 6)."""
        return xs[:, [0, 3]].copy(), xs @ self.model.c.T + self.model.offset

    def _plan_from_lqr(self, state, u, yref) -> AxisPlan:
        xs = (self._phi_x @ state + self._phi_r @ yref).reshape(self.n, NX)
        return AxisPlan(
            jerk_m_s3=u, next_state=xs[0].copy(), status="lqr", iterations=0,
            solver_time_s=0.0, fallback=None, active_zmp_bounds=0, active_rel_disp_bounds=0,
            trajectories=_given((xs[:, [0, 3]].copy(), xs @ self.model.c.T + self.model.offset)))


def _given(value):
    """A zero-argument callable returning ``value``."""
    return lambda: value


class CentralizedController:
    """Both axes of the centralized controller for one (pair, weights) parameter set.

    Stateful only in what a receding-horizon controller must remember: the solver's warm start,
    the last predicted state (to detect a position error) and the ZMP-reference offset of
    Fig. 14 when ``zmp_ref_offset_on_error`` is set.
    """

    def __init__(self, pair: PairParams, params: MpcParams):
        self.pair = pair
        self.params = params
        self.models = {ax: coupled_zmp_model(pair, ax) for ax in AXES}
        self.axes = {ax: AxisController(self.models[ax], params) for ax in AXES}
        self._expected: dict[str, np.ndarray] | None = None
        self._offset = {ax: np.zeros(2) for ax in AXES}
        # both axes apply the closed form and no Fig. 14 offset ever moves the reference
        self._closed_form_only = (params.controller != "lqr" and not params.zmp_ref_offset_on_error
                                  and all(c.qp is None for c in self.axes.values()))

    @property
    def horizon_steps(self) -> int:
        return self.params.horizon_steps

    @functools.cached_property
    def zmp_acc_gain_s2(self) -> np.ndarray:
        """(2 axes, 2 robots) robot 2's acceleration's coefficient in each robot's ZMP, the
        models' C[:, 5] per axis (s²; read-only)."""
        gain = np.array([self.models[ax].c[:, 5] for ax in AXES])
        gain.flags.writeable = False
        return gain

    def reset(self) -> None:
        self._expected = None
        self._offset = {ax: np.zeros(2) for ax in AXES}
        for c in self.axes.values():
            if c.qp is not None:
                c.qp.reset()

    def step(self, state: dict[str, np.ndarray], ref: dict[str, AxisReference]) -> ControlResult:
        """One tick: ``state[axis]`` (6,) and ``ref[axis]`` for axis in 'x', 'y'."""
        if self._closed_form_only and plain_inputs(state, ref, self.params.horizon_steps):
            result = self._closed_form_step(state, ref)
            if result is not None:
                return result
        err = inputs_error(state, ref, self.params.horizon_steps)
        if err is not None:
            return ControlResult(ok=False, error=err)
        states = {ax: np.asarray(state[ax], dtype=float) for ax in AXES}
        if self.params.zmp_ref_offset_on_error and self._expected is not None:
            for ax in AXES:
                err = (states[ax] - self._expected[ax])[[0, 3]]
                self._offset[ax] = self._offset[ax] + np.where(
                    np.abs(err) > self.params.error_detect_threshold_m, err, 0.0)
        plans = {}
        for ax in AXES:
            r = ref[ax]
            off = self._offset[ax]
            if off.any():
                r = AxisReference(r.zmp_ref_m + off,
                                  None if r.zmp_min_m is None else r.zmp_min_m + off,
                                  None if r.zmp_max_m is None else r.zmp_max_m + off)
            plans[ax] = self.axes[ax].step(states[ax], r)
        for ax, plan in plans.items():
            if not (finite_sum(plan.jerk_m_s3) and finite_sum(plan.next_state)):
                return ControlResult(ok=False, error=f"axis {ax}: solver produced non-finite values")
        self._expected = {ax: p.next_state for ax, p in plans.items()}
        # the offsets are replaced, never changed in place: the result can share them
        return ControlResult(ok=True, axes=plans, zmp_ref_offset_m=dict(self._offset))


    def _closed_form_step(self, state: dict, ref: dict) -> ControlResult | None:
        """The tick of :meth:`step` when both axes apply the closed form, in one compiled
        call that also checks that every input and output is finite (None: the inputs' sum
        overflows although each array is finite; the general path decides)."""
        cx, cy = self.axes["x"], self.axes["y"]
        out, z, status = closed_form_pair(cx._next, cx._next0, cy._next, cy._next0,
                                          state["x"], ref["x"].zmp_ref_m,
                                          state["y"], ref["y"].zmp_ref_m)
        if status == INPUTS_NON_FINITE:
            err = first_error(state, ref, self.params.horizon_steps)
            return None if err is None else ControlResult(ok=False, error=err)
        if status:
            ax = "x" if status == X_NON_FINITE else "y"
            return ControlResult(ok=False, error=f"axis {ax}: solver produced non-finite values")
        plans = {"x": cx._closed_form_plan(z[0], out[0]), "y": cy._closed_form_plan(z[1], out[1])}
        # no _expected: without zmp_ref_offset_on_error nothing reads it
        return frozen_from(ControlResult, {"ok": True, "error": None, "axes": plans,
                                           "zmp_ref_offset_m": dict(self._offset)})
