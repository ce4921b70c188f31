"""The §8.1 scenarios closed loop through the kinematic simulator:
MPC → commands → simulated robots (IK, springs, eq. 2) → sensors → estimation → MPC state.

Frames. The controller's world is robot 1's odometry; its robot-2 coordinate is the
simulator's minus ``frame_offset_m`` = (span + h_1 − h_2) − L, because the model's L is a
spring rest length while the simulated robots stand a table apart. Robot 2 tracks
commands in its own odometry, which slips and landing errors move in the world. The server
estimates that offset: robot 2's world CoM is robot 1's odometry plus the CoM offset from both
robots' 12-bit encoders (eq. 21–22), minus robot 2's odometry. The estimate jumps when it
disagrees by more than ``jump_m``, else it is low-passed. The controller's state is its own
prediction (as with the model plant, §6.4) moved by every change of that offset (so a slip
reaches it as the instantaneous error of §8.1.2), and robot 2 gets its references in its own
odometry. The robots' tracking lag is thus not fed back (the walking engine's business).
Before the walk the pair weighs the load (eq. 29, §8.2.2); the controller uses the estimate.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from controller.footsteps import plan_pace_walk, sample_plan
from controller.model import AXES, coupled_zmp_model
from controller.mpc import CentralizedController
from controller.scenarios import ControlLog, ScenarioResult, ScenarioSpec, initial_state, metrics
from robots.sim import SimPair, SimParams, SimSnapshot
from robots.sim_body import RobotCommand
from robots.sim_estimation import RelativePoseEstimator, weigh_load


def _plan(spec: ScenarioSpec):
    """The walk of ``controller.scenarios.reference_track`` with its footsteps kept."""
    state = initial_state(spec.pair)
    z0 = [coupled_zmp_model(spec.pair, ax).zmp(state[ax]) for ax in AXES]
    lengths1 = [spec.gait.step_length_m] * spec.n_steps
    lengths2 = [spec.gait.step_length_m + (spec.robot2_extra_step_m if j in spec.robot2_extra_steps
                                           else 0.0) for j in range(spec.n_steps)]
    plan = plan_pace_walk(spec.gait, ((z0[0][0], z0[1][0]), (z0[0][1], z0[1][1])),
                          (lengths1, lengths2))
    track = sample_plan(plan, spec.pair.sample_period_s, spec.gait.zmp_style, extra_s=spec.tail_s)
    return plan, track, np.array([[z0[0][0], z0[1][0]], [z0[0][1], z0[1][1]]])


def _rel_pose_error(t_r1_r2: np.ndarray, sim: SimPair) -> float:
    """Distance (m) between the estimated and the true position of robot 2's torso in robot
    1's torso frame (eq. 22's translation)."""
    t1, t2 = sim.true_torso(0), sim.true_torso(1)
    truth = t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3])
    return float(np.linalg.norm(t_r1_r2[:3, 3] - truth))


def default_sim_params(spec: ScenarioSpec) -> SimParams:
    return SimParams(pair=spec.pair, step_width_m=spec.gait.step_width_m)


def run_closed_loop(spec: ScenarioSpec, sim_params: SimParams | None = None,
                    clock: Callable[[], float] | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    jump_m: float = 0.005, offset_time_constant_s: float = 0.5,
                    nominal: bool = True,
                    on_tick: Callable[[int, SimSnapshot], None] | None = None) -> ScenarioResult:
    """Run ``spec`` through the simulator; metrics as ``controller.scenarios.run`` plus the
    estimation errors and the monitors. ``on_tick(k, snapshot)`` sees the simulator after each
    tick k ≥ 1 (its world frame: robot 2 a table length further than the controller's)."""
    sp = sim_params or default_sim_params(spec)
    true_pair = sp.pair
    m0_true = true_pair.load_mass_kg if sp.load_mass_kg is None else sp.load_mass_kg
    weighed = weigh_load(lambda: SimPair(sp.replace(ik_every_ticks=1)), m0_true,
                         sp.load_x_on_table_m)
    est_pair = spec.pair.replace(load_mass_kg=min(max(weighed.total_kg, 0.0), 100.0),
                                 load_share_robot1=weighed.share_robot1)
    spec_est = dataclasses.replace(spec, pair=est_pair)
    plan, planned, zmp0 = _plan(spec_est)
    n = spec.mpc.horizon_steps
    period = spec.pair.sample_period_s
    k_total = planned.n_samples
    k_slip = int(round(spec.slip_time_s / period)) if spec.slip_m else -1
    track = planned
    if spec.slip_m and not spec.mpc.zmp_ref_offset_on_error:
        track = planned.shifted(1, spec.slip_m, k_slip + n)   # Fig. 13, as the model plant
    off = np.array([sp.rest_distance_m - spec.pair.distance_m, 0.0])
    sim = SimPair(sp.replace(period_s=period), initial_zmp_m=zmp0 + np.vstack([0 * off, off]))
    estimator = RelativePoseEstimator(true_pair.object_length_m, true_pair.object_width_m,
                                      sp.grip_span_m)
    steps = [[dataclasses.replace(f, x_m=f.x_m + (off[0] if f.robot == 1 else 0.0))
              for f in plan.footsteps if f.robot == r] for r in (0, 1)]
    for r in (0, 1):
        sim.apply_command(r, RobotCommand(footsteps=tuple(steps[r])))
    ctrl = CentralizedController(est_pair, spec.mpc)
    state = initial_state(est_pair)
    offset2 = np.zeros(2)                  # server's estimate of robot 2's odometry offset
    alpha = 1.0 - math.exp(-period / offset_time_constant_s)
    com = np.empty((k_total, 2, 2))
    zmp = np.empty((k_total, 2, 2))
    zref = np.empty((k_total, 2, 2))
    rel_err = np.zeros(k_total)
    log = ControlLog(ctrl, track, clock)
    offset = {ax: np.zeros(2) for ax in AXES}

    def record(k: int) -> None:
        for i in (0, 1):
            cw = sim.bodies[i].com_world[0]
            com[k, i] = cw - (off if i == 1 else 0.0)
            zmp[k, i] = sim.zmp_true[i] - (off if i == 1 else 0.0)
        for a, ax in enumerate(AXES):
            zref[k, :, a] = track.zmp_ref_m[k, :, a] + offset[ax]

    record(0)
    wall0 = clock() if clock else 0.0
    for k in range(k_total - 1):
        if k == k_slip:
            sim.slip(1, spec.slip_m)
        # --- estimation: robot 2's position from the encoders (eq. 21–22)
        est = estimator.estimate(sim.measured_joints(0), sim.measured_joints(1))
        rel_err[k] = _rel_pose_error(est.t_r1_r2, sim)
        # robot 2's odometry offset: its measured world CoM minus what it believes
        raw = sim.odometry_com(0)[0] + est.com_offset_m[:2] - sim.odometry_com(1)[0]
        jump = np.abs(raw - offset2) > jump_m
        new_offset2 = np.where(jump, raw, offset2 + alpha * (raw - offset2))
        state = {ax: state[ax].copy() for ax in AXES}
        for a, ax in enumerate(AXES):       # the prediction, moved by what the robot lost
            state[ax][3] += new_offset2[a] - offset2[a]
        offset2 = new_offset2
        result = log.step(k, state)
        offset = result.zmp_ref_offset_m
        state = {ax: result.axes[ax].next_state for ax in AXES}
        for r in (0, 1):
            s = np.stack([state[ax] for ax in AXES], axis=1)           # (6, 2)
            cols = [0, 1, 2] if r == 0 else [3, 4, 5]
            pos = s[cols[0]] + (off - offset2 if r == 1 else 0.0)
            sim.apply_command(r, RobotCommand(com_pos_m=pos, com_vel_m_per_s=s[cols[1]],
                                              com_acc_m_per_s2=s[cols[2]]))
        sim.step(period)
        record(k + 1)
        if on_tick is not None:
            on_tick(k + 1, sim.state())
        if progress and (k % 30 == 0 or k == k_total - 2):
            progress(k + 1, k_total - 1)
    sim_wall_s = (clock() - wall0) if clock else float("nan")
    est = estimator.estimate(sim.measured_joints(0), sim.measured_joints(1))
    rel_err[-1] = _rel_pose_error(est.t_r1_r2, sim)
    t = np.arange(k_total) * period
    rel = com[:, 1, 0] - com[:, 0, 0] - spec.pair.distance_m
    res = ScenarioResult(spec, t, com, zmp, zref, planned.zmp_ref_m, rel, log.solve_s,
                         log.iterations, log.fallbacks, {})
    nominal_x2 = None
    if spec.slip_m and nominal:
        nominal_x2 = run_closed_loop(dataclasses.replace(spec, slip_m=0.0), sp,
                                     nominal=False).com_m[:, 1, 0]
    m = metrics(res, k_slip, nominal_x2)
    m["sim_wall_s"] = sim_wall_s
    m["realtime_factor"] = m["duration_s"] / sim_wall_s if sim_wall_s > 0 else float("nan")
    snap = sim.state()
    m.update({
        "rel_pose_err_max_m": float(rel_err.max()),
        "rel_pose_err_median_m": float(np.median(rel_err)),
        "mass_est_kg": weighed.total_kg,
        "mass_err_kg": abs(weighed.total_kg - m0_true),
        "share_est_robot1": weighed.share_robot1,
        "min_zmp_margin_m": min(r.monitor.min_zmp_margin_m for r in snap.robots),
        "would_have_fallen": bool(snap.would_have_fallen),
        "arm_limit_ticks": int(sum(r.monitor.arm_limit_ticks for r in snap.robots)),
        "ik_failures": int(sum(r.ik_failures for r in snap.robots)),
        "commands_dropped": int(sum(r.commands_dropped for r in snap.robots)),
        "ik_every_ticks": sp.ik_every_ticks,
    })
    for i in (0, 1):
        m[f"robot{i + 1}"]["min_zmp_margin_m"] = snap.robots[i].monitor.min_zmp_margin_m
        m[f"robot{i + 1}"]["would_have_fallen"] = snap.robots[i].monitor.would_have_fallen
    return dataclasses.replace(res, metrics=m)
