"""Discrete-time Riccati equations (§6.2.1), in numpy only.

``dare`` solves P = Q + Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A with the structure-preserving
doubling algorithm (quadratic convergence, no eigen-decomposition); ``riccati_recursion`` runs
the finite-horizon backward recursion whose first gain the receding-horizon MPC applies.
"""

from __future__ import annotations

import numpy as np


class RiccatiError(ArithmeticError):
    """The Riccati iteration did not converge (unstabilisable or undetectable pair)."""


def dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
         tol: float = 1e-12, max_iter: int = 200) -> np.ndarray:
    """Stabilising solution P of the discrete algebraic Riccati equation."""
    n = a.shape[0]
    eye = np.eye(n)
    ak = a.copy()
    gk = b @ np.linalg.solve(r, b.T)
    hk = q.copy()
    for _ in range(max_iter):
        w = np.linalg.solve(eye + gk @ hk, np.hstack([ak, gk]))
        w_a, w_g = w[:, :n], w[:, n:]
        h_next = hk + ak.T @ hk @ w_a
        g_next = gk + ak @ w_g @ ak.T
        ak = ak @ w_a
        done = np.linalg.norm(h_next - hk) <= tol * max(1.0, np.linalg.norm(h_next))
        hk, gk = 0.5 * (h_next + h_next.T), 0.5 * (g_next + g_next.T)
        if done:
            if not np.all(np.isfinite(hk)):
                break
            return hk
    raise RiccatiError("DARE doubling iteration did not converge")


def lqr_gain(a: np.ndarray, b: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """K = (R + Bᵀ P B)⁻¹ Bᵀ P A, so that u = −K X."""
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def riccati_recursion(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
                      horizon: int, terminal: np.ndarray | None = None) -> list[np.ndarray]:
    """Time-varying gains K_0 … K_{N−1} of the N-step problem with stage cost on X_1 … X_N.

    The cost is Σ_{j=1}^{N} X_jᵀ Q X_j + u_{j−1}ᵀ R u_{j−1} (+ X_Nᵀ P̄ X_N): the value matrix
    after the last stage is Q + P̄, and each step back is one Riccati update.
    """
    p = q + (terminal if terminal is not None else 0.0)
    gains: list[np.ndarray] = []
    for _ in range(horizon):
        k = lqr_gain(a, b, p, r)
        p_prev = a.T @ p @ a - a.T @ p @ b @ k      # value of X_{j−1} before its stage cost
        gains.append(k)
        p = q + 0.5 * (p_prev + p_prev.T)
    gains.reverse()
    return gains
