"""One tick's Diag message, built off the tick on the outbox thread from what the tick
captured (:class:`DiagInputs`) and its :class:`~server.pair.outputs.TickOutput`."""

from __future__ import annotations

from dataclasses import dataclass

from controller.stability import StabilityReport
from robots.wire import schemas
from server.pair.outputs import TickOutput
from server.pair.setup import Setup


@dataclass(frozen=True)
class DiagInputs:
    """What a Diag says besides the tick's output: its sequence number, stamp (s since the
    epoch), controller time and compute time (s), the set-up and stability in use, the tunables'
    values, the operator's goal and last command, and what the planner plans (vx m/s, vy m/s,
    wz rad/s; whether it clipped the command; whether the goal pose is reached)."""

    seq: int
    stamp_s: float
    t_s: float
    tick_s: float
    setup: Setup
    stability: StabilityReport
    values: dict[str, float]
    goal: schemas.Goal | None = None
    last_operator: str = ""
    last_command: str = ""
    planned_velocity: tuple[float, float, float] | None = None
    command_clipped: bool = False
    goal_reached: bool = False
    goal_missed_by: tuple[float, float] | None = None


def build_diag(out: TickOutput | None, d: DiagInputs) -> schemas.Diag:
    """The Diag of one tick; ``out`` None (the controller is not running: HALTED, ESTOP,
    STARTING): the parameters, the stability and the last command only, with no robots."""
    mpc = d.setup.mpc
    goal = d.goal
    common = {
        "seq": d.seq, "stamp_s": d.stamp_s, "t_s": d.t_s, "tick_s": d.tick_s,
        "controller": mpc.controller, "k_eq_n_per_m": d.setup.pair.k_eq_n_per_m("x"),
        "dominant_pole_abs": min(d.stability.magnitude, 10.0), "stable": d.stability.stable,
        "params": {k: float(v) for k, v in d.values.items()},
        "goal_pose": goal.pose if goal else None,
        "goal_velocity": goal.velocity if goal else None,
        "last_operator": d.last_operator[:256], "last_command": d.last_command[:256],
        "planned_velocity": None if d.planned_velocity is None else
        tuple(float(v) for v in d.planned_velocity),
        "command_clipped": bool(d.command_clipped),
        "goal_reached": bool(d.goal_reached) and goal is not None and goal.pose is not None,
        "goal_missed_by": None if d.goal_missed_by is None or goal is None or goal.pose is None
        else tuple(float(v) for v in d.goal_missed_by)}
    if out is None:
        return schemas.Diag(**common)
    res = out.result
    return schemas.Diag(
        **common, solver_status=[res.axes[a].status[:256] for a in ("x", "y")],
        iterations=res.iterations, solver_time_s=res.solver_time_s,
        fallbacks=[p.fallback[:256] for p in res.axes.values() if p.fallback],
        rel_disp_m=out.rel_disp_m, rel_disp_measured_m=out.rel_disp_measured_m,
        rel_disp_bounds_m=(mpc.rel_disp_min_m, mpc.rel_disp_max_m)
        if mpc.constrain_rel_disp else None,
        fsm_state=out.fsm_state, walking=out.planner_status in ("walking", "stopping"),
        robots=out.diag_robots, mass_est_kg=out.mass_est_kg,
        load_share_est_robot1=out.load_share_est_robot1, slips_detected=out.slips_detected,
        stage_s={k: min(max(v, 0.0), 10.0) for k, v in out.stage_s.items()})
