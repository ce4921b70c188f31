"""One tick of the central modules of Fig. 2, without I/O: measured states in → relative-pose
and mass estimation → local planner with the synchronization FSM → centralized MPC → arm
compliance → one command per robot, plus the tick's diagnostics.

The MPC runs on its own integrated state (the paper's scheme, §8.1); measurements enter through
the FSM (the relative position error re-times the footsteps, §7), the mass estimate, the arm
compliance and, when a slip is detected, the Fig. 14 reference offset.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from controller import planner as lp
from controller import planner_refs as refs
from controller.compliance import (ArmComplianceInputs, ArmComplianceParams, ArmComplianceState,
                                   arm_compliance_step)
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisReference, CentralizedController, ControlResult
from controller.params import MpcParams, PairParams, RobotParams
from controller.stability import StabilityReport, stability_report
from controller.sync_fsm import NO_ADJUSTMENT, SyncParams, SyncState
from controller.sync_fsm import update as fsm_update
from server import schemas
from server.schemas import MAX_PREVIEW

L_SHOULDER, R_SHOULDER = 2, 18      # LoLA indices of the shoulder pitches


def nao_pair() -> PairParams:
    """The simulated/real NAO pair: a 0.60 × 0.20 m table held at its short edges, hands 0.1 m
    ahead of each CoM (so L = 0.8 m between the CoMs), CoM at the height our URDF's legs reach
    while walking (0.26 m), the paper's masses, stiffnesses and m0."""
    return PairParams(robot1=RobotParams(com_height_m=0.26, hand_ref_x_m=0.1),
                      robot2=RobotParams(com_height_m=0.26, hand_ref_x_m=-0.1),
                      distance_m=0.80, object_length_m=0.60, object_width_m=0.20)


@dataclass(frozen=True)
class Setup:
    """Everything the central modules are configured with."""

    pair: PairParams = field(default_factory=nao_pair)
    mpc: MpcParams = field(default_factory=lambda: MpcParams(q_d=1e-4))
    sync: SyncParams = field(default_factory=SyncParams)
    arm: ArmComplianceParams = field(default_factory=ArmComplianceParams)
    start_pose: tuple[float, float, float] = (0.4, 0.0, 0.0)   # object centre (m, m, rad)

    def planner_params(self) -> lp.PlannerParams:
        """The planner centres each robot's feet on its static ZMP, which the carried load
        shifts toward the object (eq. 8–9 at rest): their spacing is less than L."""
        zmp = coupled_zmp_model(self.pair, "x").zmp(np.array([0, 0, 0, self.pair.distance_m, 0, 0]))
        return lp.PlannerParams(distance_m=float(zmp[1] - zmp[0]),
                                object_along_m=self.pair.object_length_m,
                                object_across_m=self.pair.object_width_m)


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
    _diag_inputs: tuple | None = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def diag_robots(self) -> list[schemas.RobotDiag]:
        return [] if self._diag_inputs is None else _robot_diags(*self._diag_inputs)


def _robot_diags(t_s, states, outputs, result, phases, track, window, delta, k_eq):
    """Per-robot diagnostics of one tick (pure: the tick's references, plans and states)."""
    diags = []
    plan_x, plan_y = result.axes["x"], result.axes["y"]
    for i in (0, 1):
        st = states[i]
        zmp_model = (float(plan_x.predicted_zmp_m[0, i]), float(plan_y.predicted_zmp_m[0, i]))
        poly = next((ph.polygon for ph in phases[i] if ph.t_start_s <= t_s < ph.t_end_s),
                    phases[i][-1].polygon)
        diags.append(schemas.RobotDiag(
            robot=i + 1, com_ref_m=outputs[i].com_pos_m,
            zmp_ref_m=(float(window["x"][0][0, i]), float(window["y"][0][0, i])),
            zmp_model_m=zmp_model,
            com_measured_m=_xy(st.com_pos_m) if st is not None and st.com_pos_m else None,
            predicted_zmp_m=_decimate(np.stack([plan_x.predicted_zmp_m[:, i],
                                                plan_y.predicted_zmp_m[:, i]], axis=1)),
            predicted_com_m=_decimate(np.stack([plan_x.predicted_com_m[:, i],
                                                plan_y.predicted_com_m[:, i]], axis=1)),
            support_polygon_m=np.asarray(poly)[:16].tolist(),
            double_support=bool(track.double_support[0, i]), footsteps=outputs[i].footsteps,
            interaction_force_n=float(np.clip((1 if i == 0 else -1) * k_eq * delta,
                                              -1e3, 1e3))))
    return diags


def _xy(a) -> tuple[float, float]:
    return (float(a[0]), float(a[1]))


def _decimate(arr: np.ndarray) -> list:
    """At most MAX_PREVIEW (x, y) points of a (N, 2) trajectory (lists encode as arrays)."""
    step = max(1, math.ceil(len(arr) / MAX_PREVIEW))
    return arr[::step].tolist()


class PairController:
    """The central modules for one parameter set; :meth:`swap` installs a rebuilt controller."""

    def __init__(self, setup: Setup, t_s: float = 0.0):
        self.setup = setup
        self.command: lp.Command = lp.StopCommand()
        self.ctrl = CentralizedController(setup.pair, setup.mpc)
        self.stability = stability_report(setup.pair, setup.mpc)
        self.reset(t_s)

    @staticmethod
    def build(pair: PairParams, mpc: MpcParams) -> tuple[CentralizedController, StabilityReport]:
        """The expensive part of a parameter change (run it off the tick path)."""
        return CentralizedController(pair, mpc), stability_report(pair, mpc)

    def swap(self, setup: Setup, built: tuple[CentralizedController, StabilityReport]) -> None:
        """Install a rebuilt controller at a tick boundary; the integrated state carries over."""
        self.setup = setup
        self.ctrl, self.stability = built
        self.pparams = setup.planner_params()

    def reset(self, t_s: float, pose: tuple[float, float, float] | None = None) -> None:
        """Stand still at ``pose`` (object centre): planner, MPC state, FSM, arms."""
        s = self.setup
        pose = pose or s.start_pose
        self.pparams = s.planner_params()
        self.plan = lp.initial_plan(self.pparams, pose, t_s)
        self.fsm = SyncState.NOMINAL
        self.arms = [ArmComplianceState.initial(s.arm) for _ in (0, 1)]
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        half = 0.5 * s.pair.distance_m
        x1, y1 = pose[0] - half * c, pose[1] - half * sn
        x2, y2 = pose[0] + half * c, pose[1] + half * sn
        self.state = {"x": np.array([x1, 0, 0, x2, 0, 0.0]),
                      "y": np.array([y1, 0, 0, y2, 0, 0.0])}
        self.ctrl.reset()

    def set_command(self, command: lp.Command) -> None:
        self.command = command

    # --- measurements ------------------------------------------------------------------------
    def measured_rel_disp(self, states: tuple[schemas.RobotState | None, ...]) -> float | None:
        """Measured x_c2 − x_c1 − L along the pair's axis, from the robots' CoM estimates."""
        if any(st is None or st.com_pos_m is None for st in states):
            return None
        yaw = self.plan.start.pose[2]
        d = np.array(states[1].com_pos_m) - np.array(states[0].com_pos_m)
        return float(d @ [math.cos(yaw), math.sin(yaw)]) - self.setup.pair.distance_m

    # --- references ----------------------------------------------------------------------------
    REUSE_TICKS = 30     # a sampled reference serves this many ticks while the plan is unchanged

    def _references(self, t_s: float, n: int):
        """Support phases and the sampled ZMP reference for the horizon, and the sample index
        of ``t_s`` in it. Re-planning every tick mostly reproduces the same steps: the sampling
        is redone only when the planned steps change or the cached span runs out."""
        s, plan = self.setup, self.plan
        period = s.pair.sample_period_s
        key = (plan.start, plan.start_zmp_m.tobytes(), plan.steps, s.mpc.constrain_zmp, n)
        cache = getattr(self, "_ref_cache", None)
        if cache is not None and cache[0] == key:
            k = int(round((t_s - cache[1]) / period))
            if 0 <= k <= self.REUSE_TICKS:
                return cache[2], cache[3], k
        span = n + self.REUSE_TICKS
        phases = refs.support_phases(plan, self.pparams, t_s + span * period)
        track = refs.reference_track(plan, self.pparams, period, span,
                                     bounds=s.mpc.constrain_zmp, phases=phases)
        self._ref_cache = (key, t_s, phases, track)
        return phases, track, 0

    # --- the tick ------------------------------------------------------------------------------
    def tick(self, t_s: float, dt_s: float,
             states: tuple[schemas.RobotState | None, schemas.RobotState | None]) -> TickOutput:
        s = self.setup
        rel_meas = self.measured_rel_disp(states)
        adjust = NO_ADJUSTMENT
        if rel_meas is not None:
            # the robot walking backward (ahead along the motion) leads: robot 2 for vx ≥ 0
            back = isinstance(self.command, lp.VelocityCommand) and self.command.vx_m_per_s < 0
            self.fsm, adjust = fsm_update(self.fsm, rel_meas, s.sync, 1 if back else 2)
        self.plan = lp.replan(self.plan, t_s, self.command, self.pparams, adjust)
        n = s.mpc.horizon_steps
        phases, track, k = self._references(t_s, n)
        window = track.window(k, n)
        axis_refs = {ax: AxisReference(*window[ax]) if s.mpc.constrain_zmp
                     else AxisReference(window[ax][0]) for ax in AXES}
        result = self.ctrl.step(self.state, axis_refs)
        if not result.ok:
            return TickOutput(False, result.error, None, result, int(self.fsm), 0.0,
                              rel_meas, self.plan.status.value)
        self.state = {ax: result.axes[ax].next_state for ax in AXES}
        steps = refs.footsteps(self.plan)
        outputs = []
        delta = float(self.state["x"][3] - self.state["x"][0] - s.pair.distance_m)
        k_eq = s.pair.k_eq_n_per_m("x")
        px, py = self.state["x"], self.state["y"]
        for i in (0, 1):
            st = states[i]
            hand = 0.0
            if st is not None:
                q_sh = 0.5 * (st.joint_pos_rad[L_SHOULDER] + st.joint_pos_rad[R_SHOULDER])
                if st.joint_target_rad is not None:
                    # Fig. 15's e is the shoulder motors' own error q_d − q: the robot's arm IK
                    # is not this loop's arm model, so read it off the robot's own target
                    q_d = 0.5 * (st.joint_target_rad[L_SHOULDER] + st.joint_target_rad[R_SHOULDER])
                    q_sh = self.arms[i].shoulder_cmd_rad - (q_d - q_sh)
                f_x = st.hand_force_n[0] if st.hand_force_n is not None else 0.0
                try:
                    self.arms[i], arm = arm_compliance_step(
                        self.arms[i], ArmComplianceInputs(q_sh, f_x), s.arm, dt_s)
                    hand = arm.hand_disp_m
                except ValueError:
                    hand = 0.0
            j = 3 * i                          # robot i's block in the axis state
            # steps not lifted yet: the robot side owns a swing once it has begun
            mine = [f for f in steps if f.robot == i and f.lift_s > t_s][:schemas.MAX_FOOTSTEPS]
            fsteps = [schemas.Footstep(side="L" if f.side == "left" else "R", x_m=f.x_m,
                                       y_m=f.y_m, yaw_rad=math.remainder(f.yaw_rad, 2 * math.pi),
                                       t_s=max(0.0, f.land_s - t_s),
                                       lift_t_s=max(0.0, f.lift_s - t_s)) for f in mine]
            outputs.append(RobotOutput(
                (float(px[j]), float(py[j])), (float(px[j + 1]), float(py[j + 1])),
                (float(px[j + 2]), float(py[j + 2])), fsteps, hand))
        return TickOutput(True, None, (outputs[0], outputs[1]), result, int(self.fsm),
                          delta, rel_meas, self.plan.status.value,
                          (t_s, states, outputs, result, phases, track, window, delta, k_eq))
