"""A sweep's summary: per point, the share of its runs that succeeded and what the others failed
(``server.runs.sweep_run.CRITERIA``); over the points, the map of the success region and its
boundary — each pair of neighbouring points (adjacent on the grid, or nearest in a sample) of
which one succeeded in every run and the other did not, with what the other failed."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from server.runs.sweep_run import CRITERIA

FIGURES = ("settle_s", "max_abs_rel_disp_true_m", "min_zmp_margin_m", "arm_limit_ticks",
           "zmp_inside_support_ratio", "mass_est_kg")


def _median(values: list) -> float | None:
    vals = [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    return float(np.median(vals)) if vals else None


def point_table(header: dict, runs: list[dict]) -> list[dict]:
    """One row per point (in the sweep's order): ``index``, ``point``, ``runs``,
    ``success_ratio``, ``failed_by`` (criterion → runs) and the medians of :data:`FIGURES`."""
    by_index: dict[int, list[dict]] = {}
    for r in runs:
        by_index.setdefault(r["index"], []).append(r)
    rows = []
    for i in sorted(by_index):
        rs = by_index[i]
        failed = Counter(c for r in rs for c in r["failed_by"])
        rows.append({"index": i, "point": rs[0]["point"], "runs": len(rs),
                     "success_ratio": sum(r["success"] for r in rs) / len(rs),
                     "failed_by": {c: failed[c] for c in CRITERIA if failed[c]},
                     "median": {f: _median([r["metrics"].get(f) for r in rs]) for f in FIGURES}})
    return rows


def _neighbours(header: dict, rows: list[dict]) -> list[tuple[int, int, str]]:
    """Pairs of neighbouring rows (positions in ``rows``) and the axis between them: adjacent
    grid values along one axis; for a sample, each point and its nearest other point (axes
    scaled to [0, 1])."""
    axes = header["axes"]
    names = [a["name"] for a in axes]
    coords = np.array([[r["point"][n] for n in names] for r in rows], dtype=float)
    if not len(rows) or not names:
        return []
    if any(not a["values"] for a in axes):               # a sample: nearest neighbours
        from scipy.spatial import cKDTree
        span = np.array([a["hi"] - a["lo"] if a["hi"] > a["lo"] else 1.0 for a in axes])
        unit = (coords - np.array([a["lo"] for a in axes])) / span
        if len(rows) < 2:
            return []
        _, nearest = cKDTree(unit).query(unit, k=2)
        return [(i, int(j), "") for i, j in enumerate(nearest[:, 1])]
    index = {tuple(c): k for k, c in enumerate(coords.tolist())}
    pairs = []
    for k, c in enumerate(coords.tolist()):
        for a, axis in enumerate(axes):
            vals = axis["values"]
            pos = vals.index(c[a])
            if pos + 1 < len(vals):
                other = list(c)
                other[a] = vals[pos + 1]
                j = index.get(tuple(other))
                if j is not None:
                    pairs.append((k, j, axis["name"]))
    return pairs


def boundary(header: dict, rows: list[dict]) -> list[dict]:
    """Where the success region ends: each pair of neighbours of which one point succeeded in
    every run (``inside``) and the other did not (``outside``, with its ``failed_by``)."""
    out, seen = [], set()
    for i, j, axis in _neighbours(header, rows):
        a, b = rows[i], rows[j]
        ok_a, ok_b = a["success_ratio"] == 1.0, b["success_ratio"] == 1.0
        if ok_a == ok_b:
            continue
        inside, outside = (a, b) if ok_a else (b, a)
        key = (inside["index"], outside["index"])
        if key in seen:
            continue
        seen.add(key)
        out.append({"inside": inside["point"], "outside": outside["point"], "axis": axis,
                    "failed_by": outside["failed_by"]})
    return out


def grid_map(header: dict, rows: list[dict]) -> dict | None:
    """The success ratio over the first two grid axes (the mean over any other axes):
    ``{"axes": [y, x], "values": [[y…], [x…]], "success_ratio": [[…]]}``; None if fewer than
    one grid axis."""
    grid = [a for a in header["axes"] if a["values"]]
    if not grid:
        return None
    ys = grid[0]
    xs = grid[1] if len(grid) > 1 else {"name": "", "values": [0.0]}
    acc = np.zeros((len(ys["values"]), len(xs["values"])))
    cnt = np.zeros_like(acc)
    for r in rows:
        iy = ys["values"].index(r["point"][ys["name"]])
        ix = xs["values"].index(r["point"][xs["name"]]) if xs["name"] else 0
        acc[iy, ix] += r["success_ratio"]
        cnt[iy, ix] += 1
    ratio = np.where(cnt > 0, acc / np.maximum(cnt, 1), np.nan)
    return {"axes": [ys["name"], xs["name"]], "values": [ys["values"], xs["values"]],
            "success_ratio": [[None if math.isnan(v) else float(v) for v in row] for row in ratio]}


def summarize(header: dict, runs: list[dict], expected_runs: int) -> dict:
    """The ``--json`` summary of a sweep's ``runs`` (``expected_runs``: how many it has)."""
    rows = point_table(header, runs)
    failed = Counter(c for r in runs for c in r["failed_by"])
    ok = [r for r in rows if r["success_ratio"] == 1.0]
    extent = {a["name"]: ([min(r["point"][a["name"]] for r in ok),
                           max(r["point"][a["name"]] for r in ok)] if ok else None)
              for a in header["axes"]}
    return {"sweep": header, "runs": len(runs), "runs_expected": expected_runs,
            "complete": len(runs) == expected_runs,
            "succeeded": sum(r["success"] for r in runs),
            "success_ratio": sum(r["success"] for r in runs) / len(runs) if runs else None,
            "failed_by": {c: failed[c] for c in CRITERIA},
            "success_extent": extent, "map": grid_map(header, rows),
            "boundary": boundary(header, rows), "points": rows,
            "wall_s_median": _median([r["wall_s"] for r in runs])}
