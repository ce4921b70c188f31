"""The recovery scenarios through the server's own pair loop, in-process and faster than real
time (:func:`run_pair_scenario`; the loop is :func:`server.runs.pair_loop.drive_pair`, the
§8.1 walks ``server.runs.paper_run``). Plants (``server.runs.plants``):

* ``sim``: the kinematic simulator of `tandem sim` (same :class:`~robots.sim.SimParams`)
  behind two ordinary :class:`~robots.bridge.Bridge` objects (same safety state machine,
  force observer and state messages as on a real NAO), stepped in lockstep;
* ``model``: the ideal coupled model: each robot tracks its commands exactly in its own frame,
  a slip or a landing error moves that frame in the world; Δ is measured from the reported
  CoMs (there are no arms), the hand forces are the exact carried weights;
* ``mujoco``: the rigid-body physics of the pair behind the same bridges
  (:class:`robots.physics.plant.MujocoPlant`); Δ from the arm encoders, as for ``sim`` (its
  arm compliance is in the arms' joints).

`tandem serve` runs the same tick over the live robots (server/live/loop.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from controller import planner as lp
from server.pair.controller import PairController
from server.pair.setup import Setup
from server.runs.pair_loop import (
    LoopRun,
    Schedule,
    drive_pair,
    safety_metrics,
    scenario_setup,
)
from server.runs.plants import Plant, make_plant

PAIR_SCENARIOS = ("slip-recover", "slip-recover-r1", "step-error", "turn", "slip-lateral",
                  "slip-while-turning")
SETTLE_BAND_M = 0.005


@dataclass(frozen=True)
class PairScenario:
    """Standing for ``stand_s``, a walk of ``n_steps`` pair steps at ``speed_m_s``, then
    standing for ``tail_s``; ``slip_time_s`` counts from the start of the walk (s).
    ``slip_robot`` (1/2) is displaced ``slip_m`` at ``slip_time_s`` in the pair's frame,
    ``slip_direction`` ``along`` its axis or ``across`` it, as the console's *Slip robot N*
    does (``SimControl`` slip); ``step_error_m`` is added to every
    landing of each robot along its step (negative: short); ``turn_rad_s`` turns the pair
    while it walks (the planner caps it per step, ``max_pair_turn_rad``)."""

    name: str
    n_steps: int = 10
    stand_s: float = 1.0
    speed_m_s: float = 0.03
    slip_robot: int = 0
    slip_m: float = 0.0
    slip_time_s: float = 2.0
    step_error_m: tuple[float, float] = (0.0, 0.0)
    tail_s: float = 5.0
    walk_s: float | None = None    # walking time (s); None: 1 s plus n_steps step periods
    turn_rad_s: float = 0.0
    slip_direction: str = "along"


def pair_scenario(name: str) -> PairScenario:
    if name == "slip-recover":
        return PairScenario(name, slip_robot=2, slip_m=0.02)
    if name == "slip-recover-r1":
        return PairScenario(name, slip_robot=1, slip_m=-0.02)
    if name == "step-error":
        return PairScenario(name, step_error_m=(0.0, -0.005))
    if name == "turn":            # a quarter turn while walking forward slowly
        return PairScenario(name, n_steps=28, speed_m_s=0.01, turn_rad_s=0.15)
    if name == "slip-lateral":    # robot 2 slips 2 cm to the axis's left while walking
        return PairScenario(name, slip_robot=2, slip_m=0.02, slip_direction="across")
    if name == "slip-while-turning":   # robot 1 slips 2 cm across the axis mid-turn
        return PairScenario(name, n_steps=16, speed_m_s=0.01, turn_rad_s=0.15, slip_robot=1,
                            slip_m=-0.02, slip_direction="across", slip_time_s=3.0)
    raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(PAIR_SCENARIOS)}")


@dataclass(frozen=True)
class PairRunResult:
    t_s: np.ndarray                 # (K,)
    rel_disp_true_m: np.ndarray     # (K,)
    rel_disp_measured_m: np.ndarray  # (K,) nan when not measured
    rel_disp_model_m: np.ndarray    # (K,)
    fsm_state: np.ndarray           # (K,)
    disturbance_s: float
    metrics: dict[str, object]


def scenario_schedule(spec: PairScenario, walk_s: float) -> Schedule:
    """``spec``'s commands: standing until ``spec.stand_s``, its velocity until ``walk_s``,
    then stop (one command object each, as the server keeps a Goal message's), each given
    once, when it is not the controller's command yet."""
    walk = lp.VelocityCommand(spec.speed_m_s, 0.0, spec.turn_rad_s)
    stop = lp.StopCommand()

    def schedule(t_s: float, ctrl: PairController) -> lp.Command | None:
        if t_s < spec.stand_s:
            return None
        command = walk if t_s < walk_s else stop
        return None if ctrl.command is command else command
    return schedule


def run_pair_scenario(spec: PairScenario, plant: "str | Plant" = "sim",
                      setup: Setup | None = None,
                      clock: Callable[[], float] | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      observe: Callable[[Plant, dict], bool] | None = None,
                      duration_s: float | None = None,
                      raise_on_error: bool = True) -> PairRunResult:
    """Walk ``spec`` through ``plant`` (a name of :data:`PLANTS`, or a plant) with the server's
    pair loop (:func:`drive_pair`). ``observe(plant, truth)`` sees the plant and its
    ``truth()`` after every tick; True ends the run (a fall).
    ``duration_s`` cuts the run short. RuntimeError if the controller fails or a robot side
    stops, unless ``raise_on_error`` is False: then the metrics so far, with ``ended_by`` and
    ``error`` (:class:`LoopRun`'s)."""
    name = plant if isinstance(plant, str) else getattr(plant, "name", "plant")
    setup = setup or scenario_setup(name)
    p = make_plant(plant, setup, spec.step_error_m) if isinstance(plant, str) else plant
    period = p.period_s
    ctrl = PairController(setup)
    step_s = setup.planner_params().gait.step_period_s
    walking_s = 1.0 + spec.n_steps * step_s if spec.walk_s is None else spec.walk_s
    walk_s = spec.stand_s + walking_s
    total_s = walk_s + spec.tail_s if duration_s is None else duration_s
    k_total = int(round(total_s / period))
    t_dist = spec.stand_s + spec.slip_time_s if spec.slip_m else spec.stand_s
    slip = (int(round(t_dist / period)), spec.slip_robot, spec.slip_m, spec.slip_direction) \
        if spec.slip_m else None
    run = drive_pair(p, ctrl, k_total, scenario_schedule(spec, walk_s), observe, progress,
                     clock, slip)
    if run.error is not None and (raise_on_error or not len(run.t_s)):
        raise RuntimeError(run.error)
    t_arr, rel, last_out, wall = run.t_s, run.rel_disp_true_m, run.last_out, run.wall_s
    lateral = _lateral_offset(spec, plant, setup, run) if spec.slip_direction == "across" \
        and spec.slip_m and isinstance(plant, str) else None
    truth = p.truth()
    safety = safety_metrics(p, run)
    m: dict[str, object] = {
        "scenario": spec.name, "plant": name,
        "settle_s": settle_time(t_arr, rel if lateral is None else np.hypot(rel, lateral),
                                t_dist, SETTLE_BAND_M),
        "max_abs_rel_disp_true_m": safety["max_abs_rel_disp_true_m"],
        "final_abs_rel_disp_true_m": float(abs(rel[-1])),
        "max_abs_lateral_offset_m": None if lateral is None else float(np.max(np.abs(lateral))),
        "final_abs_lateral_offset_m": None if lateral is None else float(abs(lateral[-1])),
        "arm_limit_ticks": safety["arm_limit_ticks"],
        "would_have_fallen": safety["would_have_fallen"],
        "fsm_transitions": run.fsm_transitions,
        "rel_pose_err_max_m": run.rel_pose_err_max_m,
        "mass_est_kg": None if last_out is None else last_out.mass_est_kg,
        "load_mass_true_kg": float(truth.load_mass_kg),
        "min_zmp_margin_m": safety["min_zmp_margin_m"],
        "slips_detected": 0 if last_out is None else last_out.slips_detected,
        "heading_rad": ctrl.yaw_rad,
        "duration_s": float(t_arr[-1]), "ticks": len(t_arr),
        "sim_wall_s": wall, "realtime_factor": float(t_arr[-1] / wall) if wall > 0 else None,
        "ended_by": run.ended_by, "error": run.error,
    }
    if p.physics:                              # the physics: fell, ZMP inside the polygon, …
        m.update({k: safety[k] for k in ("fell", "zmp_inside_support_ratio")})
        m["plant_realtime_factor"] = p.metrics()["realtime_factor"]
    return PairRunResult(t_arr, rel, run.rel_disp_measured_m, run.rel_disp_model_m,
                         run.fsm_state, t_dist, m)


def _lateral_offset(spec: PairScenario, plant: str, setup: Setup, run: LoopRun) -> np.ndarray:
    """The slip's lateral offset of robot 2 from the pair's axis (m, per tick): the run's less
    the same walk's without the slip (a turn sways the robots off the axis by itself)."""
    p = make_plant(plant, setup, spec.step_error_m)
    ctrl = PairController(setup)
    walk_s = spec.stand_s + (1.0 + spec.n_steps * setup.planner_params().gait.step_period_s
                             if spec.walk_s is None else spec.walk_s)
    nominal = drive_pair(p, ctrl, len(run.t_s), scenario_schedule(spec, walk_s))
    n = min(len(nominal.lateral_true_m), len(run.lateral_true_m))
    out = run.lateral_true_m.copy()
    out[:n] -= nominal.lateral_true_m[:n]
    return out


def settle_time(t_s: np.ndarray, rel_m: np.ndarray, t_from_s: float, band_m: float
                ) -> float | None:
    """Time (s) after ``t_from_s`` from which |rel| ≤ band for good; None if it never is."""
    outside = np.nonzero((np.abs(rel_m) > band_m) & (t_s >= t_from_s))[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(t_s) - 1:
        return None
    return float(t_s[last + 1] - t_from_s)


def plot_recovery(res: PairRunResult, path, title: str) -> None:
    """True and measured Δ and the FSM state against time (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1]})
    a1.plot(res.t_s, res.rel_disp_true_m * 100, label="true Δ (simulator)")
    a1.plot(res.t_s, res.rel_disp_measured_m * 100, "--", label="measured Δ (arms, eq. 21–24)")
    a1.plot(res.t_s, res.rel_disp_model_m * 100, ":", label="MPC state Δ")
    a1.axhspan(-SETTLE_BAND_M * 100, SETTLE_BAND_M * 100, color="g", alpha=0.1,
               label="±5 mm settle band")
    if res.disturbance_s:
        a1.axvline(res.disturbance_s, color="r", lw=0.8)
    a1.set_ylabel("Δ = x_c2 − x_c1 − L (cm)")
    a1.legend(loc="upper right", fontsize=8)
    a1.set_title(title)
    a2.step(res.t_s, res.fsm_state, where="post")
    a2.set_yticks([1, 2, 3, 4, 5])
    a2.set_ylabel("FSM state")
    a2.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)



# --- the §8.1 scenarios through the same loop ---------------------------------------------------
