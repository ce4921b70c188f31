"""The velocity walks of ``tandem scenario walk``: a velocity command from standing through
the server's own pair loop (:func:`server.runs.pair_loop.drive_pair`) over a plant, with the goal
suite's safety figures and targets (:data:`server.runs.goal_suite.WALK_TARGETS`) and what was
commanded, planned and achieved."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from controller import planner as lp
from controller.obstacles import wrap_angle
from server.pair.controller import PairController
from server.pair.setup import Setup
from server.runs.goal_suite import STAND_S
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import Plant, Truth, make_plant
from server.runs.run_trace import RunTrace, ends_on_fall, run_metrics


@dataclass(frozen=True)
class Walk:
    """A velocity walk: standing ``STAND_S``, the command (pair frame: m/s, m/s, rad/s) for
    ``duration_s``, then a stop and ``tail_s`` standing; the achieved speed is measured from
    ``skip_s`` into the walk to its end."""

    vx_m_s: float = 0.05
    vy_m_s: float = 0.0
    wz_rad_s: float = 0.0
    duration_s: float = 60.0
    tail_s: float = 3.0
    skip_s: float = 2.0

    @classmethod
    def from_sets(cls, sets: dict[str, str]) -> "Walk":
        """From ``--set`` values: ``vx``, ``vy``, ``wz``, ``duration_s``, ``tail_s``."""
        names = {"vx": "vx_m_s", "vy": "vy_m_s", "wz": "wz_rad_s", "duration_s": "duration_s",
                 "tail_s": "tail_s"}
        unknown = [k for k in sets if k not in names]
        if unknown:
            raise ValueError(f"walk: unknown --set key(s) {', '.join(unknown)}; choose from "
                             f"{', '.join(names)}")
        w = cls(**{names[k]: float(v) for k, v in sets.items()})
        if not (w.duration_s > w.skip_s and w.tail_s >= 0.0):
            raise ValueError(f"walk: duration_s must exceed {w.skip_s} s and tail_s be ≥ 0")
        return w

    @property
    def name(self) -> str:
        return f"walk vx={self.vx_m_s:g} vy={self.vy_m_s:g} wz={self.wz_rad_s:g}"


def mean_speed(path: np.ndarray, t_from_s: float, t_to_s: float) -> tuple[float, float, float]:
    """The mean velocity (m/s, m/s, rad/s) of a pose path ``(t, x, y, yaw)`` rows between two
    times, in the pair frame of each interval (x along robot 1 → robot 2): nan if fewer than
    two samples lie between them."""
    sel = path[(path[:, 0] >= t_from_s) & (path[:, 0] <= t_to_s)]
    if len(sel) < 2:
        return math.nan, math.nan, math.nan
    d = np.diff(sel, axis=0)
    yaw = sel[:-1, 3] + 0.5 * np.array([wrap_angle(a) for a in d[:, 3]])
    c, s = np.cos(yaw), np.sin(yaw)
    along = np.sum(c * d[:, 1] + s * d[:, 2])
    across = np.sum(-s * d[:, 1] + c * d[:, 2])
    turn = float(sum(wrap_angle(a) for a in d[:, 3]))
    span = float(sel[-1, 0] - sel[0, 0])
    return float(along / span), float(across / span), turn / span


def run_walk(walk: Walk, plant: "str | Plant" = "sim", setup: Setup | None = None,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """A velocity walk through ``plant`` with the server's pair loop.

    Args:
        walk: the command and its timing.
        plant: a plant's name or a plant.
        setup: the central modules' setup (default: the live server's for the plant).
        progress: ``progress(done, total)`` ticks.

    Returns:
        The safety figures of :func:`run_goal` (but the goal's), the command
        (``commanded``), the mean speed of the true object centre (``achieved``) and of the
        planner's object pose (``planned``), each ``[vx m/s, vy m/s, wz rad/s]`` in the pair
        frame; what the planner itself reports 1 s before the walk ends
        (``planner_velocity``, ``planner_clipped``; None if it reports none); the run's
        ``trace``.
    """
    name = plant if isinstance(plant, str) else getattr(plant, "name", "plant")
    setup = setup or scenario_setup(name)
    p = make_plant(plant, setup, (0.0, 0.0)) if isinstance(plant, str) else plant
    ctrl = PairController(setup)
    period = p.period_s
    walk_end_s = STAND_S + walk.duration_s
    k_total = int(math.ceil((walk_end_s + walk.tail_s) / period))
    go = lp.VelocityCommand(walk.vx_m_s, walk.vy_m_s, walk.wz_rad_s)
    stop = lp.StopCommand()
    trace = RunTrace()
    clock = {"t": 0.0}
    stop_on_fall = ends_on_fall(p)

    def schedule(t_s: float, c: PairController):
        clock["t"] = t_s
        return go if STAND_S <= t_s < walk_end_s else (stop if t_s >= walk_end_s else None)

    said: dict = {}                  # what the planner says it plans, late in the walk

    def observe(pl: Plant, truth: Truth) -> bool:
        trace.record(truth, ctrl, clock["t"] + period)
        if clock["t"] < walk_end_s - 1.0:
            said["velocity"] = getattr(ctrl.plan, "planned_velocity", None)
            said["clipped"] = getattr(ctrl.plan, "command_clipped", None)
        return stop_on_fall and trace.fell

    run = drive_pair(p, ctrl, k_total, schedule, observe, progress)
    m = run_metrics(p, run, trace)
    t_from = STAND_S + walk.skip_s
    velocity = said.get("velocity")
    path = np.array(trace.path).reshape(-1, 4)
    planned = np.array(trace.planned).reshape(-1, 4)
    return {
        "walk": walk.name, "plant": name, **m,
        "commanded": [walk.vx_m_s, walk.vy_m_s, walk.wz_rad_s],
        "achieved": list(mean_speed(path, t_from, walk_end_s)),
        "planned": list(mean_speed(planned, t_from, walk_end_s)),
        "speed_window_s": [t_from, walk_end_s],
        "planner_velocity": None if velocity is None else [float(v) for v in velocity],
        "planner_clipped": said.get("clipped"),
        "ended_by": "fell" if run.ended_by == "observe" else run.ended_by,
        "fell_at_s": trace.fell_at_s,
        "error": run.error,
        "duration_s": float(run.t_s[-1]) if len(run.t_s) else 0.0,
        "sim_wall_s": run.wall_s,
        "trace": trace.as_dict(),
    }
