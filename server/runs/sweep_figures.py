"""A sweep's figure (matplotlib, headless): heat maps over the first two grid axes — (a) the
share of runs that succeeded, each failed cell marked with what failed, the success region's
edge drawn — and (b–d) the medians of the settle time, max |Δ| and the minimum ZMP margin;
for a Latin-hypercube sample, the same as scatter plots over its first two axes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from server.runs.sweep_space import PARAMETERS  # noqa: E402

MARKS = {"error": "E", "fell": "F", "arm_limit": "A", "settle": "S"}
PANELS = (("success_ratio", "(a) runs that succeeded", "RdYlGn", 1.0),
          ("settle_s", "(b) settle time (s)", "viridis", 1.0),
          ("max_abs_rel_disp_true_m", "(c) max |Δ| true (cm)", "magma", 100.0),
          ("min_zmp_margin_m", "(d) min ZMP margin (mm)", "cividis", 1000.0))


def _label(name: str) -> str:
    p = PARAMETERS.get(name)
    if p is None:
        return name
    return f"{name} ({p.unit})" if p.unit else name


def _value(row: dict, key: str, scale: float) -> float:
    v = row["success_ratio"] if key == "success_ratio" else row["median"].get(key)
    return np.nan if v is None else float(v) * scale


def _grid_panel(ax, rows: list[dict], ys: dict, xs: dict | None, key: str, cmap: str,
                scale: float) -> None:
    ny, nx = len(ys["values"]), len(xs["values"]) if xs else 1
    acc, cnt = np.zeros((ny, nx)), np.zeros((ny, nx))
    marks: dict[tuple[int, int], set] = {}
    for r in rows:
        iy = ys["values"].index(r["point"][ys["name"]])
        ix = xs["values"].index(r["point"][xs["name"]]) if xs else 0
        v = _value(r, key, scale)
        if np.isfinite(v):
            acc[iy, ix] += v
            cnt[iy, ix] += 1
        marks.setdefault((iy, ix), set()).update(r["failed_by"])
    z = np.where(cnt > 0, acc / np.maximum(cnt, 1), np.nan)
    xv = np.asarray(xs["values"] if xs else [0.0], dtype=float)
    yv = np.asarray(ys["values"], dtype=float)
    kw = {"vmin": 0.0, "vmax": 1.0} if key == "success_ratio" else {}
    mesh = ax.pcolormesh(_edges(xv), _edges(yv), np.ma.masked_invalid(z), cmap=cmap,
                         shading="flat", **kw)
    plt.colorbar(mesh, ax=ax)
    if key == "success_ratio":
        for (iy, ix), failed in marks.items():
            text = "".join(MARKS[c] for c in MARKS if c in failed)
            if text:
                ax.text(xv[ix], yv[iy], text, ha="center", va="center", fontsize=7)
        _edge(ax, z >= 1.0, _edges(xv), _edges(yv))
    ax.set_xlabel(_label(xs["name"]) if xs else "")
    ax.set_ylabel(_label(ys["name"]))
    if not xs:
        ax.set_xticks([])


def _edge(ax, inside: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> None:
    """Draw the cell sides between a cell where every run succeeded and one where not."""
    ny, nx = inside.shape
    for iy in range(ny):
        for ix in range(nx):
            if ix + 1 < nx and inside[iy, ix] != inside[iy, ix + 1]:
                ax.plot([xe[ix + 1]] * 2, ye[iy:iy + 2], "k-", lw=1.6)
            if iy + 1 < ny and inside[iy, ix] != inside[iy + 1, ix]:
                ax.plot(xe[ix:ix + 2], [ye[iy + 1]] * 2, "k-", lw=1.6)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around centres ``v`` (midpoints; a single value gets a unit cell)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _sample_panel(ax, rows: list[dict], ya: dict, xa: dict | None, key: str, cmap: str,
                  scale: float) -> None:
    y = [r["point"][ya["name"]] for r in rows]
    x = [r["point"][xa["name"]] for r in rows] if xa else list(range(len(rows)))
    c = [_value(r, key, scale) for r in rows]
    kw = {"vmin": 0.0, "vmax": 1.0} if key == "success_ratio" else {}
    sc = ax.scatter(x, y, c=c, cmap=cmap, s=28, edgecolors="k", linewidths=0.3, **kw)
    plt.colorbar(sc, ax=ax)
    ax.set_xlabel(_label(xa["name"]) if xa else "point")
    ax.set_ylabel(_label(ya["name"]))


def plot_sweep(summary: dict, path: Path, title: str | None = None) -> None:
    """The sweep's figure (PNG) from its summary (``server.runs.sweep_summary.summarize``)."""
    header, rows = summary["sweep"], summary["points"]
    grid = [a for a in header["axes"] if a["values"]]
    sampled = [a for a in header["axes"] if not a["values"]]
    use = sampled if sampled else grid
    panel = _sample_panel if sampled else _grid_panel
    ya = use[0] if use else {"name": "", "values": [0.0]}
    xa = use[1] if len(use) > 1 else None
    if xa is not None:                   # the first axis on x (K_eq: Fig. 5's abscissa)
        ya, xa = xa, ya
    fig, axes = plt.subplots(2, 2, figsize=(10.5, 8))
    k_crit = summary.get("k_eq_critical_n_per_m")
    for ax, (key, name, cmap, scale) in zip(axes.flat, PANELS):
        panel(ax, rows, ya, xa, key, cmap, scale)
        ax.set_title(name, fontsize=10)
        if k_crit is not None and xa is not None and xa["name"] == "k_eq":
            ax.axvline(k_crit, color="w", ls="--", lw=1.2)
    fixed = ", ".join(f"{k}={v:g}" for k, v in header["fixed"].items())
    fig.suptitle(title or (f"{header['scenario']} through the {header['plant']} plant: "
                           f"{summary['succeeded']}/{summary['runs']} runs succeeded"
                           + (f" ({fixed})" if fixed else "")), fontsize=11)
    fig.text(0.01, 0.005, "failed: F fell, A arm at its limit, S settle_s over "
             f"{header['settle_target_s']:g} s or never, E error; black line: the edge of "
             "the cells where every run succeeded"
             + (f"; dashed: the model's K_eq* = {k_crit:.1f} N/m (a1 + a2 = 1, Fig. 5)"
                if k_crit is not None else ""), fontsize=7)
    fig.tight_layout(rect=(0, 0.02, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)
