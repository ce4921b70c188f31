"""Paper-style figures (matplotlib, headless): scenario time series (Fig. 9–14), the
closed-loop pole map (Fig. 5), and the goal suite's paths, footsteps and ZMP margins."""

from __future__ import annotations

import math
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


def _draw_soles(ax, steps: list, filled: bool) -> None:
    """Each distinct sole of ``steps`` (``[step][robot][left, right] = (x, y, yaw)``)."""
    from controller.footsteps import sole_corners
    seen = set()
    for step in steps:
        for i, robot in enumerate(step):
            for side, pose in zip(("left", "right"), robot):
                key = (i, side, *(round(v, 3) for v in pose))
                if key in seen:
                    continue
                seen.add(key)
                c = sole_corners(*pose, side)
                colour = ROBOT_COLOURS[i]
                ax.fill(c[:, 0], c[:, 1], fc=colour if filled else "none", ec=colour,
                        alpha=0.12 if filled else 0.5, lw=0.4)


def _draw_goal_path(ax, run: dict) -> None:
    """One goal's object-centre path (true, planned), its feet (planned: filled; true, once
    down: outlined) and its goal poses, top view."""
    tr = run["trace"]
    _draw_soles(ax, tr["footsteps"], True)
    _draw_soles(ax, tr.get("footsteps_true", []), False)
    path = np.asarray(tr["path"]).reshape(-1, 4)
    planned = np.asarray(tr["planned_path"]).reshape(-1, 4)
    ax.plot(planned[:, 1], planned[:, 2], "--", color="0.5", lw=1.0, label="planned centre")
    ax.plot(path[:, 1], path[:, 2], color="k", lw=1.4, label="true centre")
    for leg in run["legs"]:
        x, y, yaw = leg[1:]
        ax.annotate("", (x + 0.12 * math.cos(yaw), y + 0.12 * math.sin(yaw)), (x, y),
                    arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": 1.4})
    if len(path):
        x, y, yaw = path[-1, 1:]
        ax.annotate("", (x + 0.1 * math.cos(yaw), y + 0.1 * math.sin(yaw)), (x, y),
                    arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.0})
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    verdict = "reached" if run["reached"] else f"NOT reached ({run['ended_by']})"
    ax.set_title(f"{run['goal']} ({run['plant']}): {verdict}, "
                 f"err {run['centre_err_m'] * 1000:.0f} mm / {run['yaw_err_rad'] * 1000:.0f} mrad"
                 + (", FELL" if run["fell"] else ""), fontsize=8)


def _draw_margins(ax, run: dict, target_m: float | None) -> None:
    """One goal's ZMP margin to the support polygon against time (mm; > 0 inside)."""
    m = np.asarray(run["trace"]["zmp_margin"], dtype=float).reshape(-1, 2)
    ax.plot(m[:, 0], m[:, 1] * 1000.0, color="tab:purple", lw=0.8)
    ax.axhline(0.0, color="tab:red", lw=0.8)
    if target_m is not None:
        ax.axhline(target_m * 1000.0, color="tab:red", ls=":", lw=0.8)
    lo = np.nanmin(m[:, 1]) * 1000.0 if len(m) and np.isfinite(m[:, 1]).any() else -10.0
    ax.set_ylim(max(min(lo * 1.1, -5.0), -60.0), 40.0)
    ax.set_ylabel("ZMP margin (mm)", fontsize=7)
    ax.set_xlabel("t (s)", fontsize=7)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)


def plot_goal_suite(report: dict, path: Path, compare: dict | None = None) -> None:
    """Per goal, the object-centre path with the footsteps (top view) and the ZMP margins
    against time; with ``compare`` (another plant's report), its goals beside these.

    Args:
        report: a goals report (``server.runs.goal_report.suite_report``).
        path: the PNG to write.
        compare: another goals report, or None.
    """
    reports = [report] + ([compare] if compare is not None else [])
    names = [g["goal"] for g in report["goals"]]
    by_name = [{g["goal"]: g for g in r["goals"]} for r in reports]
    cols = 2 * len(reports)
    fig, axes = plt.subplots(len(names), cols, figsize=(4.2 * cols, 2.9 * len(names)),
                             squeeze=False,
                             gridspec_kw={"width_ratios": [1.3, 1.0] * len(reports)})
    for row, name in enumerate(names):
        for j, (r, runs) in enumerate(zip(reports, by_name)):
            a_path, a_margin = axes[row, 2 * j], axes[row, 2 * j + 1]
            run = runs.get(name)
            if run is None:
                a_path.set_visible(False)
                a_margin.set_visible(False)
                continue
            _draw_goal_path(a_path, run)
            _draw_margins(a_margin, run, 0.005 if r["plant"] == "sim" else None)
    top_in = 0.45 / fig.get_figheight()            # the suptitle's strip, in figure heights
    fig.suptitle(" | ".join(f"{r['plant']}: {r['date_utc']}" for r in reports), fontsize=9,
                 y=1.0 - 0.4 * top_in, va="top")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - top_in))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_walk(report: dict, path: Path) -> None:
    """A velocity walk: the object-centre path with the footsteps, the ZMP margins.

    Args:
        report: a walk report (``server.runs.goal_report.walk_report``).
        path: the PNG to write.
    """
    run = dict(report, goal=report["walk"], legs=[], reached=True,
               centre_err_m=0.0, yaw_err_rad=0.0)
    fig, (a_path, a_margin) = plt.subplots(1, 2, figsize=(11, 4.2),
                                           gridspec_kw={"width_ratios": [1.3, 1.0]})
    _draw_goal_path(a_path, run)
    v = report["achieved"]
    a_path.set_title(f"{report['walk']} ({report['plant']}): achieved "
                     f"({v[0]:.3f}, {v[1]:.3f}, {v[2]:.3f})" + (", FELL" if report["fell"] else ""),
                     fontsize=8)
    _draw_margins(a_margin, run, 0.005 if report["plant"] == "sim" else None)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
