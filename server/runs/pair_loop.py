"""The server's pair loop over an in-process plant (:func:`drive_pair`): the one loop every
scenario runs through — the recovery scenarios (``server.runs.pair_run``), the §8.1 walks
(``server.runs.paper_run``), the goal suite and velocity walks (``server.runs.goal_suite``,
``server.runs.walk_run``), the door (``server.runs.door_run``) — with a pluggable command
schedule. Each tick is the :class:`~server.pair.controller.PairController` tick that `tandem
serve` runs, over the plant interface of ``server.runs.plants``: wire
:class:`~robots.wire.schemas.RobotState` in, wire :class:`~robots.wire.schemas.RobotCommand`
out, as over Zenoh.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from controller import planner as lp
from controller.sync_fsm import SyncState
from robots.nao_pair import nao_pair
from robots.wire.fields import ARMED_SAFETY
from server.pair import rel_pose
from server.pair.controller import PairController, make_command
from server.pair.setup import Setup
from server.runs.plants import OFFLINE_VALIDITY_S, Plant


def scenario_setup(plant: str) -> Setup:
    """The live server's setup. Δ from the arm encoders (eq. 21–24) for the kinematic
    simulator and the physics (whose compliance is in the arms' joints, Fig. 15); the model
    plant, which has no arms, from the reported CoMs."""
    return Setup(pair=nao_pair(), rel_source="com" if plant == "model" else "arms")


Schedule = Callable[[float, PairController], "lp.Command | None"]


@dataclass(frozen=True)
class LoopRun:
    """What :func:`drive_pair` saw: per-tick traces (K,) and how the run ended.

    Attributes:
        t_s: time after each tick (s).
        rel_disp_true_m: the plant's true Δ (m).
        rel_disp_measured_m: the server's Δ_meas (m; nan when not measured).
        rel_disp_model_m: the MPC state's Δ (m).
        lateral_true_m: the plant's true lateral offset of robot 2 from the pair's axis (m, +
            left; from the true CoMs across the planned heading).
        fsm_state: the synchronization FSM's state.
        fsm_transitions: how many ticks changed it.
        rel_pose_err_max_m: max error of the arm-kinematics relative pose (m).
        last_out: the last successful tick's output (None before one).
        tick_wall_s: wall time of each :meth:`PairController.tick` (s, ``clock``).
        wall_s: wall time of the loop (s, ``clock``).
        ended_by: ``"duration"``, ``"observe"`` (``observe`` returned True),
            ``"controller"`` (a tick failed) or ``"robot"`` (a robot side stopped).
        error: the controller's or the robot side's message (None otherwise).
    """

    t_s: np.ndarray
    rel_disp_true_m: np.ndarray
    rel_disp_measured_m: np.ndarray
    rel_disp_model_m: np.ndarray
    fsm_state: np.ndarray
    fsm_transitions: int
    rel_pose_err_max_m: float
    last_out: object
    tick_wall_s: np.ndarray
    wall_s: float
    ended_by: str
    error: str | None
    lateral_true_m: np.ndarray = field(default_factory=lambda: np.zeros(0))


def arm_pair(p: Plant, step: bool = True) -> int:
    """Arm both robot sides with a 'hold' command, as the server does.

    Args:
        p: the plant.
        step: then run one plant period (the robot sides take the command).

    Returns:
        The last command sequence number used.
    """
    for r in (1, 2):
        p.command(r, make_command(r, r, "hold", validity_s=OFFLINE_VALIDITY_S))
    if step:
        p.step()
    return 2


def drive_pair(p: Plant, ctrl: PairController, k_total: int, schedule: Schedule,
               observe: Callable[[Plant, dict], bool] | None = None,
               progress: Callable[[int, int], None] | None = None,
               clock: Callable[[], float] | None = None,
               slip: tuple[int, int, float] | None = None,
               on_output: Callable[[int, object], None] | None = None,
               armed_seq: int | None = None) -> LoopRun:
    """The server's pair loop over ``p``: arm both robot sides (:func:`arm_pair`), then
    ``k_total`` ticks of schedule → :meth:`PairController.tick` → commands → ``p.step()``.

    Args:
        p: the plant (wire states in, wire commands out).
        ctrl: the central modules, standing where the plant's pair stands.
        k_total: ticks to run at most (each ``p.period_s``).
        schedule: ``schedule(t_s, ctrl)`` before each tick: a command to set (as the server
            does on a Goal message) or None to keep the current one.
        observe: ``observe(p, truth)`` after each step; True ends the run.
        progress: ``progress(done, total)`` every 30 ticks.
        clock: the wall clock of ``wall_s`` (default ``time.perf_counter``).
        slip: ``(k, robot, d_m[, direction])``: robot 1|2 slips ``d_m`` before tick k in the
            pair's frame, ``along`` its axis (the default) or ``across`` it.
        on_output: ``on_output(k, out)`` after each successful tick k (its ``TickOutput``).
        armed_seq: the plant is armed already (:func:`arm_pair` returned this); None: arm it.

    Returns:
        The traces and how the run ended (:class:`LoopRun`); a controller error or a robot
        side no longer armed (IDLE, STANDING or WALKING) ends the run (``ended_by``), it does
        not raise.
    """
    period = p.period_s
    k_slip, slip_robot, slip_m, slip_dir = (*slip, "along")[:4] if slip is not None \
        else (-1, 0, 0.0, "along")
    rows = []
    tick_s = []
    transitions = 0
    last_fsm = int(SyncState.NOMINAL)
    rel_err_max = 0.0
    last_out = None
    ended_by, error = "duration", None
    clock = clock or time.perf_counter
    wall0 = clock()
    seq = arm_pair(p) if armed_seq is None else armed_seq
    states = p.states()
    for k in range(k_total):
        t = k * period
        if k == k_slip:
            ux, uy = ctrl.axis if slip_dir == "along" else (-ctrl.axis[1], ctrl.axis[0])
            p.slip(slip_robot, slip_m * float(ux), slip_m * float(uy))
            states = p.states()        # what the robots report once slipped
        command = schedule(t, ctrl)
        if command is not None:
            ctrl.set_command(command)
        t0 = clock()
        out = ctrl.tick(t, period, states)
        tick_s.append(clock() - t0)
        if not out.ok:
            ended_by, error = "controller", f"controller error at t = {t:.3f} s: {out.error}"
            break
        last_out = out
        if on_output is not None:
            on_output(k, out)
        for r in (1, 2):
            seq += 1
            p.command(r, make_command(r, seq, "com", out.robots[r - 1],
                                      validity_s=OFFLINE_VALIDITY_S))
        p.step()
        truth = p.truth()
        transitions += int(out.fsm_state != last_fsm)
        last_fsm = out.fsm_state
        rel_err_max = max(rel_err_max, float(truth.rel_pose_err_m))
        (x1, y1), (x2, y2) = truth.com_m[:2, :2].tolist()     # floats: no numpy scalars
        ux, uy = _pair_heading(p.states(), ctrl)
        rows.append((t + period, truth.rel_disp_m,
                     np.nan if out.rel_disp_measured_m is None else out.rel_disp_measured_m,
                     out.rel_disp_m, out.fsm_state, -(x2 - x1) * uy + (y2 - y1) * ux))
        if observe is not None and observe(p, truth):
            ended_by = "observe"
            break
        states = p.states()
        stopped = [st for st in states if st.safety not in ARMED_SAFETY]
        if stopped:
            ended_by, error = "robot", (f"robot {stopped[0].robot} side is {stopped[0].safety} "
                                        f"at t = {t:.3f} s: {stopped[0].stop_reason}")
            break
        if progress and (k % 30 == 0 or k == k_total - 1):
            progress(k + 1, k_total)
    wall = clock() - wall0
    arr = np.array(rows, dtype=float).reshape(-1, 6)
    return LoopRun(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4].astype(int),
                   transitions, rel_err_max, last_out, np.array(tick_s), wall, ended_by, error,
                   arr[:, 5])


def _pair_heading(states, ctrl: PairController) -> tuple[float, float]:
    """Where the pair faces (unit vector, ``rel_pose.pair_heading_rad``), else the planned
    heading."""
    yaw = rel_pose.pair_heading_rad(states)
    if yaw is None:
        return float(ctrl.axis[0]), float(ctrl.axis[1])
    return math.cos(yaw), math.sin(yaw)


def safety_metrics(p: Plant, run: LoopRun) -> dict[str, object]:
    """The safety figures every pair run reports, from the plant's truth after ``run``.

    Args:
        p: the plant the run drove.
        run: what :func:`drive_pair` returned.

    Returns:
        ``max_abs_rel_disp_true_m``, ``arm_limit_ticks``, ``would_have_fallen``,
        ``min_zmp_margin_m`` (None if not known), ``ik_failures`` and, for a plant with
        ``metrics()`` (the physics), ``fell`` and ``zmp_inside_support_ratio``.
    """
    truth = p.truth()
    rel = run.rel_disp_true_m
    m: dict[str, object] = {
        "max_abs_rel_disp_true_m": float(np.max(np.abs(rel))) if len(rel) else None,
        "arm_limit_ticks": int(truth.arm_limit_ticks),
        "would_have_fallen": bool(truth.fell),
        "min_zmp_margin_m": finite_or_none(truth.min_zmp_margin_m),
        "ik_failures": int(truth.ik_failures),
    }
    if p.physics:                              # the physics: fell, ZMP inside the polygon, …
        m.update({k: v for k, v in p.metrics().items()
                  if k in ("fell", "zmp_inside_support_ratio")})
    return m


def finite_or_none(v) -> float | None:
    """``v`` as a float when it is a finite number, else None (a figure not measured)."""
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None
