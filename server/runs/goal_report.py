"""Reports of the goal suite and the velocity walks (``server.runs.goal_suite``): the JSON
document (per-run metrics, their traces and the targets' summary) and the compact text table
``tandem scenario goals|walk`` prints."""

from __future__ import annotations

import datetime
import json
import math
from pathlib import Path

from server.runs import goal_suite

COLUMNS = (            # (JSON key, header, format): the table's columns
    ("reached", "reached", "b"), ("centre_err_m", "centre mm", "mm"),
    ("yaw_err_rad", "yaw mrad", "mm"), ("time_s", "time s", ".1f"), ("fell", "fell", "b"),
    ("min_zmp_margin_m", "ZMP min mm", "mm"), ("zmp_inside_support_ratio", "ZMP in", ".3f"),
    ("max_abs_rel_disp_true_m", "max Δ mm", "mm"), ("arm_limit_ticks", "arm lim", "d"),
    ("ik_failures", "IK fail", "d"), ("max_feet_err_m", "feet mm", "mm"),
    ("ended_by", "ended", "s"))


def _cell(v: object, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if fmt == "b":
        return "yes" if v else "no"
    if fmt == "mm":
        return f"{float(v) * 1000:.1f}"
    if fmt == "s":
        return str(v)
    return format(v, fmt)


def _failed(r: dict, plant: str, targets: tuple[goal_suite.Target, ...]) -> set[str]:
    return {t.metric for t in targets if t.applies(plant) and not t.met(r.get(t.metric))}


def goal_line(r: dict) -> str:
    """One goal's result on one line (printed as the suite runs)."""
    cells = [f"{h} {_cell(r.get(k), f)}" for k, h, f in COLUMNS]
    return f"{r['goal']}: " + ", ".join(cells)


def goal_table(results: list[dict], key: str = "goal") -> str:
    """The per-run table (Markdown); a cell missing its target is marked with ✗."""
    heads = ["goal" if key == "goal" else key] + [h for _, h, _ in COLUMNS]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in results:
        bad = _failed(r, r["plant"], goal_suite.TARGETS)
        cells = [r[key]] + [_cell(r.get(k), f) + (" ✗" if k in bad else "")
                            for k, _, f in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _meta(plant: str, wall_s: float) -> dict:
    return {"plant": plant, "wall_s": wall_s,
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime(
                "%Y-%m-%d %H:%M UTC")}


def suite_report(results: list[dict], plant: str, wall_s: float) -> dict:
    """The goals JSON: ``goals`` (per goal, with its trace), ``summary`` (the targets, which
    goals pass and fail each), the plant, the wall time and the date."""
    return {**_meta(plant, wall_s), "goals": results,
            "summary": goal_suite.check(results, plant)}


def walk_report(r: dict, plant: str, wall_s: float) -> dict:
    """The walk JSON: the run's metrics and trace, and the safety targets' ``summary``."""
    return {**_meta(plant, wall_s), **r,
            "summary": goal_suite.check([r], plant, goal_suite.WALK_TARGETS, key="walk")}


def summary_text(summary: dict) -> str:
    """The targets, one a line: how many runs pass, and which fail."""
    lines = []
    for label, t in summary["targets"].items():
        n = len(t["pass"]) + len(t["fail"])
        fails = f"; fail: {', '.join(t['fail'])}" if t["fail"] else ""
        lines.append(f"  {label}: {len(t['pass'])}/{n} pass{fails}")
    lines.append("all targets met" if summary["all_met"] else "targets missed")
    return "\n".join(lines)


def walk_text(r: dict, summary: dict) -> str:
    """A walk's result: safety figures, commanded, planned and achieved speeds, targets."""
    def speed(v: list) -> str:
        return "(" + ", ".join("–" if not math.isfinite(x) else f"{x:.3f}" for x in v) + ")"
    cells = [f"{h} {_cell(r.get(k), f)}" for k, h, f in COLUMNS
             if k not in ("reached", "centre_err_m", "yaw_err_rad", "time_s")]
    return (f"{r['walk']} ({r['plant']}): " + ", ".join(cells) + "\n"
            f"  speed (vx m/s, vy m/s, wz rad/s): commanded {speed(r['commanded'])}, planned "
            f"{speed(r['planned'])}, achieved {speed(r['achieved'])}"
            + ("" if r.get("planner_velocity") is None else
               f", the planner says {speed(r['planner_velocity'])}"
               f"{' (clipped)' if r.get('planner_clipped') else ''}")
            + "\n" + summary_text(summary))


def figure_runs(report: dict, compare: Path | None) -> dict | None:
    """The other plant's goals report to draw beside this one (``--compare``), or None."""
    if compare is None:
        return None
    other = json.loads(Path(compare).read_text())
    if "goals" not in other:
        raise ValueError(f"{compare} is not a goals report (no 'goals' key)")
    return other
