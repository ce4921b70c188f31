"""The §8.1 scenarios (Fig. 9–14) through the server's own pair loop
(:func:`server.runs.pair_loop.drive_pair`), FSM off, the walk planned in advance as the paper ran
it, over the ideal model or the kinematic simulator (:func:`run_paper_scenario`)."""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from controller import scenarios
from controller.model import AXES, coupled_zmp_model
from server.pair.controller import PairController
from server.pair.setup import FixedWalk, Setup
from server.runs.pair_loop import arm_pair, drive_pair
from server.runs.plants import ModelPlant, Plant, SimPlant, Truth


def run_paper_scenario(spec: scenarios.ScenarioSpec, plant: str = "model",
                       clock: Callable[[], float] | None = None,
                       progress: Callable[[int, int], None] | None = None,
                       on_tick: Callable[[int, object], None] | None = None,
                       nominal: bool = True, ik_every_ticks: int = 1
                       ) -> scenarios.ScenarioResult:
    """A §8.1 scenario (Fig. 9–14) through the server's pair loop, FSM off (the walk planned in
    advance, :class:`~server.pair.controller.FixedWalk`), as the paper ran it.

    ``model``: the ideal coupled model (the same numbers as ``controller.scenarios.run``, its
    pure reference). ``sim``: the kinematic simulator behind two bridges; the simulated robots
    stand a table apart, so the model's L becomes the springs' rest spacing (the model's
    dynamics depend on x_c2 − x_c1 − L only) and the results are reported in the paper's frame
    (robot 2 moved back by the difference). ``on_tick(k, snapshot)``: the simulator after each
    tick k ≥ 1. Metrics as ``controller.scenarios.metrics`` plus, for ``sim``, the monitors and
    the estimates."""
    if plant not in ("sim", "model"):
        raise ValueError(f"plant must be 'sim' or 'model'; got {plant!r}")
    period = spec.pair.sample_period_s
    shift = 0.0
    run_spec = spec
    if plant == "sim":
        from robots.sim import SimParams
        rest = SimParams(pair=spec.pair).rest_distance_m
        shift = rest - spec.pair.distance_m
        run_spec = dataclasses.replace(spec, pair=spec.pair.replace(distance_m=rest))
    plan, planned = scenarios.walk_plan(run_spec)
    track = scenarios.disturbed_track(run_spec, planned)
    start = scenarios.initial_state(run_spec.pair)
    setup = Setup(pair=run_spec.pair, mpc=spec.mpc,
                  rel_source="com" if plant == "model" else "arms")
    walk = FixedWalk(plan, track, start)
    ctrl = PairController(setup, walk=walk)
    rate = 1.0 / period
    if plant == "model":
        p = ModelPlant(setup, rate_hz=rate, start_state=start)
    else:
        zmp0 = np.stack([coupled_zmp_model(run_spec.pair, ax).zmp(start[ax]) for ax in AXES],
                        axis=1)
        p = SimPlant(setup.pair, period_s=1.0 / rate, initial_zmp_m=zmp0,
                     step_width_m=spec.gait.step_width_m, ik_every_ticks=ik_every_ticks)
    k_total = planned.n_samples
    k_slip = int(round(spec.slip_time_s / period)) if spec.slip_m else -1
    com = np.empty((k_total, 2, 2))
    zmp = np.empty((k_total, 2, 2))
    zref = np.empty((k_total, 2, 2))
    solve_s = np.full(k_total - 1, np.nan)
    iterations = np.zeros(k_total - 1, dtype=int)
    rel_err = np.zeros(k_total)
    back = np.array([[0.0, 0.0], [shift, 0.0]])      # simulator frame → the paper's
    fallbacks = 0
    offset = {ax: np.zeros(2) for ax in AXES}

    def record(k: int, truth: Truth) -> None:
        com[k] = truth.com_m - back
        zmp[k] = truth.zmp_m - back
        rel_err[k] = truth.rel_pose_err_m
        for a, ax in enumerate(AXES):
            zref[k, :, a] = track.zmp_ref_m[k, :, a] + offset[ax] - back[:, a]

    def on_output(k: int, out) -> None:
        nonlocal fallbacks, offset, ticked
        fallbacks += int(out.result.fallback)
        iterations[k] = out.result.iterations
        offset = out.result.zmp_ref_offset_m
        ticked = k + 1

    def observe(pl: Plant, truth: Truth) -> bool:
        record(ticked, truth)
        if on_tick is not None and plant == "sim":
            on_tick(ticked, p.clock.snapshot)
        return False

    ticked = 0
    seq = arm_pair(p, step=plant == "sim")     # the model plant is exact from its start state
    record(0, p.truth())
    slip = (k_slip, 2, spec.slip_m) if spec.slip_m else None
    run = drive_pair(p, ctrl, k_total - 1, lambda t_s, c: None, observe, progress,
                     clock, slip, on_output, seq)
    if run.error is not None:
        raise RuntimeError(run.error)
    last_out = run.last_out
    if clock:
        solve_s[:len(run.tick_wall_s)] = run.tick_wall_s
    wall = run.wall_s if clock else float("nan")
    t_arr = np.arange(k_total) * period
    rel = com[:, 1, 0] - com[:, 0, 0] - spec.pair.distance_m
    res = scenarios.ScenarioResult(spec, t_arr, com, zmp, zref, planned.zmp_ref_m - back[None],
                                   rel, solve_s, iterations, fallbacks, {})
    nominal_x2 = None
    if spec.slip_m and nominal:
        nominal_x2 = run_paper_scenario(dataclasses.replace(spec, slip_m=0.0), plant,
                                        nominal=False, ik_every_ticks=ik_every_ticks
                                        ).com_m[:, 1, 0]
    m = scenarios.metrics(res, k_slip, nominal_x2)
    m["sim_wall_s"] = wall
    m["realtime_factor"] = m["duration_s"] / wall if wall > 0 else float("nan")
    if plant == "sim":
        truth = p.truth()
        m0 = spec.pair.load_mass_kg
        est = last_out.mass_est_kg if last_out is not None else None
        m.update({
            "rel_pose_err_max_m": float(rel_err.max()),
            "rel_pose_err_median_m": float(np.median(rel_err)),
            "mass_est_kg": est, "mass_err_kg": None if est is None else abs(est - m0),
            "share_est_robot1": None if last_out is None else last_out.load_share_est_robot1,
            "min_zmp_margin_m": truth.min_zmp_margin_m,
            "would_have_fallen": truth.fell,
            "arm_limit_ticks": int(truth.arm_limit_ticks),
            "ik_failures": int(truth.ik_failures),
            "commands_dropped": int(truth.commands_dropped),
            "ik_every_ticks": ik_every_ticks,
            "slips_detected": 0 if last_out is None else last_out.slips_detected})
        for i, (margin, fell) in enumerate(zip(truth.min_zmp_margins_m, truth.robots_fell)):
            m[f"robot{i + 1}"]["min_zmp_margin_m"] = margin
            m[f"robot{i + 1}"]["would_have_fallen"] = fell
    return dataclasses.replace(res, metrics=m)
