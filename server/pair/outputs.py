"""What one tick of the pair's central modules hands on (:mod:`server.pair.controller`): each
robot's command outputs (CoM references, footsteps in its own frame, the Fig. 15 hand
displacement), the tick's diagnostics, built lazily off the tick path, and the wire command
of one robot (:func:`make_command`)."""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import msgspec
import numpy as np

from controller.mpc import ControlResult
from robots.wire import schemas
from robots.wire.schemas import MAX_PREVIEW

RESEND_AFTER_LIFT_S = 0.1      # shorter than a swing (GaitParams.single_support_s)


@dataclass(frozen=True)
class RobotOutput:
    """One robot's command of one tick. CoM references and footsteps in the pair's world.

    ``hand_disp_m``: the Fig. 15 hand displacement x^h − x^h_nom (m) along the robot's *own*
    forward axis — positive moves the hands away from its chest, towards the partner. It is
    in the robot's own frame because its inputs are: the robot's shoulder pitch and the
    observer force ``RobotState.hand_force_n`` (own torso frame, +x pulls the hands forward).
    In the world it is +x for robot 1 and −x for robot 2, which faces robot 1.
    """

    com_pos_m: tuple[float, float]
    com_vel_m_s: tuple[float, float]
    com_acc_m_s2: tuple[float, float]
    footsteps: list[schemas.Footstep]
    hand_disp_m: float
    heading_rad: float | None = None     # the plan's heading of the robot (ComRef.heading_rad)

    @property
    def hand_offset_in_torso_m(self) -> tuple[float, float, float]:
        """``RobotCommand.hand_offset_m``: the displacement in the robot's torso frame (x
        forward, y left, z up), all along x. The level-hand arc's height change (Fig. 15's
        z^h) is not sent: the object stays at its height, the robot's arm IK picks the joints."""
        return (float(self.hand_disp_m), 0.0, 0.0)


@dataclass(frozen=True)
class TickOutput:
    """One tick's commands and what its diagnostics are built from. ``diag_robots`` is built
    on first use (by the publisher thread, off the tick path) from the tick's own data."""

    ok: bool
    error: str | None
    robots: tuple[RobotOutput, RobotOutput] | None
    result: ControlResult
    fsm_state: int
    rel_disp_m: float
    rel_disp_measured_m: float | None
    planner_status: str
    mass_est_kg: float | None = None
    load_share_est_robot1: float | None = None
    slips_detected: int = 0
    stage_s: dict[str, float] = field(default_factory=dict)   # compute time per stage (s)
    _diag_inputs: tuple | None = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def diag_robots(self) -> list[schemas.RobotDiag]:
        return [] if self._diag_inputs is None else _robot_diags(*self._diag_inputs)


def _robot_diags(t_s, states, outputs, frames, step_frames, result, phases, track, window,
                 delta, k_eq):
    """Per-robot diagnostics of one tick (pure: the tick's references, plans and states), in
    the pair's world: each robot's commands plus its frame offset (``frames``; footsteps only
    if they were sent in the robot's frame, ``step_frames``). ``phases`` returns the support
    phases when called: their polygons are made here, off the tick path."""
    diags = []
    plan_x, plan_y = result.axes["x"], result.axes["y"]
    for i in (0, 1):
        st = states[i]
        ox, oy = frames[i]
        com_ref = (outputs[i].com_pos_m[0] + ox, outputs[i].com_pos_m[1] + oy)
        steps = outputs[i].footsteps
        if step_frames and (ox or oy):
            steps = [msgspec.structs.replace(f, x_m=f.x_m + ox, y_m=f.y_m + oy) for f in steps]
        zmp_model = (float(plan_x.predicted_zmp_m[0, i]), float(plan_y.predicted_zmp_m[0, i]))
        robot_phases = phases()[i]
        poly = next((ph.polygon for ph in robot_phases if ph.t_start_s <= t_s < ph.t_end_s),
                    robot_phases[-1].polygon)
        diags.append(schemas.RobotDiag(
            robot=i + 1, com_ref_m=com_ref,
            zmp_ref_m=(float(window["x"][0][0, i]), float(window["y"][0][0, i])),
            zmp_model_m=zmp_model,
            com_measured_m=_xy(st.com_pos_m) if st is not None and st.com_pos_m else None,
            predicted_zmp_m=_decimate(np.stack([plan_x.predicted_zmp_m[:, i],
                                                plan_y.predicted_zmp_m[:, i]], axis=1)),
            predicted_com_m=_decimate(np.stack([plan_x.predicted_com_m[:, i],
                                                plan_y.predicted_com_m[:, i]], axis=1)),
            support_polygon_m=np.asarray(poly)[:16].tolist(),
            double_support=bool(track.double_support[0, i]), footsteps=steps,
            interaction_force_n=float(np.clip((1 if i == 0 else -1) * k_eq * delta,
                                              -1e3, 1e3))))
    return diags


def _xy(a) -> tuple[float, float]:
    return (float(a[0]), float(a[1]))


def _decimate(arr: np.ndarray) -> list:
    """At most MAX_PREVIEW (x, y) points of a (N, 2) trajectory (lists encode as arrays)."""
    step = max(1, math.ceil(len(arr) / MAX_PREVIEW))
    return arr[::step].tolist()


LEG_STIFFNESS, ARM_STIFFNESS = 0.9, 0.6
COMMAND_STIFFNESS = [ARM_STIFFNESS if i in (2, 3, 4, 5, 6, 18, 19, 20, 21, 22, 23, 24)
                     else LEG_STIFFNESS for i in range(schemas.N_JOINTS)]


def make_command(robot: int, seq: int, mode: str, out=None,
                 stiffness: list[float] | None = COMMAND_STIFFNESS,
                 validity_s: float = 0.1) -> schemas.RobotCommand:
    """The wire command of one robot for one tick (the server's, see server/live/loop.py)."""
    now = time.time()
    com = hand = None
    steps: list = []
    if out is not None:     # com mode: references, steps and the compliant hands (Fig. 15)
        ax, ay = out.com_acc_m_s2
        com = schemas.ComRef(pos_m=out.com_pos_m, vel_m_s=out.com_vel_m_s,
                             acc_m_s2=(max(-100.0, min(100.0, ax)), max(-100.0, min(100.0, ay))),
                             heading_rad=out.heading_rad)
        steps = out.footsteps
        hand = out.hand_offset_in_torso_m     # the robot's own torso frame, see RobotOutput
    return schemas.RobotCommand(robot=robot, seq=seq, stamp_s=now, valid_until_s=now + validity_s,
                                mode=mode, com_ref=com, footsteps=steps, stiffness=stiffness,
                                hand_offset_m=hand)


def wire_footsteps(steps, robot: int, t_s: float, frame: tuple[float, float]) -> list:
    """Robot ``robot``'s (0/1) planned landings as wire footsteps, minus its frame offset
    ``frame`` (m), times relative to ``t_s``: the steps not lifted yet, and those lifted
    within RESEND_AFTER_LIFT_S (a robot side whose clock runs behind ours still lifts them,
    lift time 0 = now; one that has begun the swing drops the copy: it owns a swing once
    begun)."""
    fx, fy = frame
    since = t_s - RESEND_AFTER_LIFT_S
    two_pi = 2 * math.pi
    return [schemas.Footstep(side="L" if f.side == "left" else "R", x_m=f.x_m - fx,
                             y_m=f.y_m - fy, yaw_rad=math.remainder(f.yaw_rad, two_pi),
                             t_s=max(0.0, f.land_s - t_s), lift_t_s=max(0.0, f.lift_s - t_s))
            for f in steps if f.robot == robot and f.lift_s > since][:schemas.MAX_FOOTSTEPS]
