"""Paper-style figures (matplotlib, headless): scenario time series (Fig. 9–14) and the
closed-loop pole map (Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROBOT_COLOURS = ("#1f77b4", "#d62728")


def plot_scenario(t_s: np.ndarray, com_x_m: np.ndarray, zmp_x_m: np.ndarray,
                  zmp_ref_x_m: np.ndarray, rel_disp_m: np.ndarray, title: str, path: Path,
                  rel_bounds_m: tuple[float, float] | None = None,
                  zmp_ref_planned_x_m: np.ndarray | None = None) -> None:
    """(a) ZMP, ZMP reference and CoM of each robot on x vs time; (b) x_c2 − x_c1 − L.

    Arrays: com/zmp/zmp_ref (K, 2 robots) in m; rel_disp (K,) in m.
    """
    fig, (ax_a, ax_b) = plt.subplots(2, 1, figsize=(9, 7), sharex=True,
                                     gridspec_kw={"height_ratios": [2, 1]})
    for i in (0, 1):
        c = ROBOT_COLOURS[i]
        ax_a.plot(t_s, zmp_ref_x_m[:, i], "--", color=c, lw=1.0, label=f"robot {i + 1} ZMP ref")
        ax_a.plot(t_s, zmp_x_m[:, i], "-", color=c, lw=1.6, label=f"robot {i + 1} ZMP")
        ax_a.plot(t_s, com_x_m[:, i], ":", color=c, lw=2.0, label=f"robot {i + 1} CoM")
    if zmp_ref_planned_x_m is not None and \
            np.max(np.abs(zmp_ref_planned_x_m[:, 1] - zmp_ref_x_m[:, 1])) > 1e-9:
        ax_a.plot(t_s, zmp_ref_planned_x_m[:, 1], "--", color="tab:green", lw=1.0,
                  label="robot 2 ZMP ref if symmetric")
    ax_a.set_ylabel("x (m)")
    ax_a.set_title(f"{title}: (a) ZMP and CoM in the sagittal plane")
    ax_a.grid(alpha=0.3)
    ax_a.legend(fontsize=7, ncol=3, loc="upper left")
    ax_b.plot(t_s, rel_disp_m * 100.0, color="k", lw=1.5)
    if rel_bounds_m is not None:
        for b in rel_bounds_m:
            ax_b.axhline(b * 100.0, color="tab:red", ls="--", lw=1.0)
    ax_b.set_ylabel("x_c2 − x_c1 − L (cm)")
    ax_b.set_xlabel("time (s)")
    ax_b.set_title("(b) relative CoM displacement")
    ax_b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_poles(sweeps: dict[str, dict[float, tuple[np.ndarray, np.ndarray]]], path: Path,
               k_eq_critical: float | None = None) -> None:
    """``sweeps[controller][m0] = (k_eq values, dominant poles)``: z-plane map and |λ| vs K_eq."""
    names = list(sweeps)
    fig, axes = plt.subplots(2, len(names), figsize=(4.6 * len(names), 8), squeeze=False)
    for col, name in enumerate(names):
        ax_z, ax_m = axes[0, col], axes[1, col]
        theta = np.linspace(0, np.pi / 6, 100)
        ax_z.plot(np.cos(theta), np.sin(theta), color="0.5", lw=1.0)
        ax_z.plot(np.cos(theta), -np.sin(theta), color="0.5", lw=1.0)
        for m0, (ks, poles) in sweeps[name].items():
            sc = ax_z.scatter(poles.real, poles.imag, c=ks, s=10, cmap="viridis",
                              marker="o" if m0 == min(sweeps[name]) else "^",
                              label=f"m0 = {m0:g} kg")
            ax_m.plot(ks, np.abs(poles), lw=1.5, label=f"m0 = {m0:g} kg")
        fig.colorbar(sc, ax=ax_z, label="K_eq (N/m)")
        ax_z.set_title(f"{name}: dominant pole")
        ax_z.set_xlabel("Re z")
        ax_z.set_ylabel("Im z")
        ax_z.set_xlim(0.90, 1.05)
        ax_z.grid(alpha=0.3)
        ax_z.legend(fontsize=7)
        ax_m.axhline(1.0, color="tab:red", ls="--", lw=1.0)
        if k_eq_critical is not None:
            ax_m.axvline(k_eq_critical, color="0.4", ls=":", lw=1.0,
                         label=f"K_eq* = {k_eq_critical:.1f} N/m")
        ax_m.set_xlabel("K_eq (N/m)")
        ax_m.set_ylabel("|λ|")
        ax_m.grid(alpha=0.3)
        ax_m.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
