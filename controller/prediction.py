"""Condensed prediction over the horizon and the quadratic cost of eq. 17/19 (one axis).

Outputs are augmented with the relative displacement so every weighted term of eq. 19 has the
same form: y = [p̃_1, p̃_2, c_2 − c_1] = C_aug X, with reference [p̃_1^ref, p̃_2^ref, L] and weights
W = diag(Q_e, Q_e, Q_d). Then, with X_{k+j} = A^j X_k + Σ A^{j−1−i} B u_{k+i} (j = 1…N),

    J = Σ_j ‖y_{k+j} − y^ref_{k+j}‖²_W + Q_x ‖X_{k+j}‖² + R ‖u_{k+j−1}‖²  (+ terminal cost)

is a quadratic ½ Uᵀ H U + gᵀ U in the stacked inputs U = [u_k … u_{k+N−1}] (2N), with
g = F_x X_k + F_r Y^ref + F_s X_ss linear in the state and the references.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.model import NU, NX, AxisModel
from controller.params import MpcParams
from controller.riccati import dare

NY = 3  # augmented outputs: two shifted ZMPs and c2 − c1


def augmented_output(model: AxisModel) -> np.ndarray:
    """C_aug (3×6): the shifted ZMPs of eq. 10 and c2 − c1."""
    d = np.zeros((1, NX))
    d[0, 0], d[0, 3] = -1.0, 1.0
    return np.vstack([model.c, d])


def output_weights(params: MpcParams) -> np.ndarray:
    return np.diag([params.q_e, params.q_e, params.q_d])


def stage_state_cost(model: AxisModel, params: MpcParams) -> np.ndarray:
    """Q = C_augᵀ W C_aug + Q_x I: the state cost of each stage (eq. 19)."""
    ca = augmented_output(model)
    return ca.T @ output_weights(params) @ ca + params.q_x * np.eye(NX)


@dataclass(frozen=True)
class Condensed:
    """Stacked prediction matrices and the QP cost of one axis."""

    sx: np.ndarray       # (N·6, 6): stacked states from X_k
    su: np.ndarray       # (N·6, 2N): stacked states from U
    yx: np.ndarray       # (N·3, 6): stacked outputs from X_k
    yu: np.ndarray       # (N·3, 2N)
    h: np.ndarray        # (2N, 2N) Hessian
    f_x: np.ndarray      # (2N, 6):   g = f_x X + f_r Yref + f_s X_ss
    f_r: np.ndarray      # (2N, 3N)
    f_s: np.ndarray      # (2N, 6)
    terminal: np.ndarray  # (6, 6) terminal weight P̄ (zeros for eq. 17 as printed)
    su_robot: np.ndarray  # (N·3, N): one robot's stacked (c, ċ, c̈) from its own jerks

    def rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The predicted states X_{k+1} … X_{k+N} (N, 6) from X_k and the stacked jerks U,
        i.e. sx X_k + su U. The robots' CoM dynamics (eq. 13) are independent and identical,
        so su is ``su_robot`` once per robot: a quarter of its memory, which dominates a tick
        that starts with cold caches."""
        n = self.su_robot.shape[1]
        per_robot = (self.su_robot @ u.reshape(n, NU)).reshape(n, 3, NU)   # [k, state, robot]
        xs = (self.sx @ x0).reshape(n, NX)
        xs[:, :3] += per_robot[:, :, 0]
        xs[:, 3:] += per_robot[:, :, 1]
        return xs


def _robot_blocks(su: np.ndarray, n: int) -> np.ndarray:
    """su's robot-1 block (N·3, N), checked to be su's only content: the same block for robot
    2, nothing across robots (eq. 13's block-diagonal A and B)."""
    blocks = su.reshape(n, NX, n, NU)
    robot = blocks[:, :3, :, 0].reshape(3 * n, n)
    if not (np.array_equal(blocks[:, 3:, :, 1].reshape(3 * n, n), robot)
            and not blocks[:, 3:, :, 0].any() and not blocks[:, :3, :, 1].any()):
        raise ValueError("condense: the robots' dynamics are not identical independent blocks")
    return np.ascontiguousarray(robot)


def condense(model: AxisModel, params: MpcParams) -> Condensed:
    n = params.horizon_steps
    a, b = model.a, model.b
    ca = augmented_output(model)
    powers = [np.eye(NX)]
    for _ in range(n):
        powers.append(a @ powers[-1])
    sx = np.vstack([powers[j] for j in range(1, n + 1)])
    impulse = np.stack([p @ b for p in powers[:n]])     # A^m B, m = 0 … N−1
    rows, cols = np.tril_indices(n)                        # block (j, i) = A^{j−i} B, j ≥ i
    blocks = np.zeros((n, n, NX, NU))
    blocks[rows, cols] = impulse[rows - cols]
    su = blocks.transpose(0, 2, 1, 3).reshape(n * NX, n * NU)
    big_c = np.kron(np.eye(n), ca)
    yx, yu = big_c @ sx, big_c @ su
    w_big = np.kron(np.eye(n), output_weights(params))
    terminal = np.zeros((NX, NX))
    if params.controller == "mpc-terminal":
        q = stage_state_cost(model, params)
        p = dare(a, b, q, params.r * np.eye(NU))
        terminal = p - q    # cost-to-go beyond the horizon (the stage at N is already in J)
    su_n = su[-NX:, :]
    sx_n = sx[-NX:, :]
    h = yu.T @ w_big @ yu + params.r * np.eye(n * NU) + params.q_x * su.T @ su \
        + su_n.T @ terminal @ su_n
    h = 0.5 * (h + h.T)
    f_x = yu.T @ w_big @ yx + params.q_x * su.T @ sx + su_n.T @ terminal @ sx_n
    f_r = -yu.T @ w_big
    f_s = -su_n.T @ terminal
    return Condensed(sx=sx, su=su, yx=yx, yu=yu, h=h, f_x=f_x, f_r=f_r, f_s=f_s,
                     terminal=terminal, su_robot=_robot_blocks(su, n))
