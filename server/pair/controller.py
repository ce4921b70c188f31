"""One tick of the central modules of Fig. 2, without I/O: measured states in → relative-pose
and mass estimation → local planner with the synchronization FSM → centralized MPC → arm
compliance → one command per robot, plus the tick's diagnostics.

The loop is closed on what a NAO measures (§7, §8.2):

* the relative pose comes from both robots' arm encoders and the object's geometry (eq. 21–24,
  :class:`~robots.sim_estimation.RelativePoseEstimator`), in robot 1's torso frame: Δ_meas
  along the pair's axis, the lateral offset ℓ_meas across it; the robots' self-reported CoM
  is not used (``Setup.rel_source = "com"`` is for the ideal model plant, which has no arms);
* the MPC's state is corrected from (Δ_meas, ℓ_meas) by the frame observer
  (:mod:`controller.frame_observer`): a slip re-anchors it, small errors are filtered in;
* robot 2 is commanded in its own frame (CoM references and footsteps minus the observed
  offset ô, a world vector), so its next footsteps land where the pair's plan wants them; a
  standing pair whose robot 2 stands off its planned feet takes the FSM's realignment step
  (:func:`controller.sync_fsm.realignment`): the footstep
  correction is sized by the measured error itself, and cannot wind up. With
  ``MpcParams.zmp_ref_offset_on_error`` (Fig. 14) the detected jump moves robot 2's ZMP
  reference instead and its footsteps stay where the slip put them; a walk planned in advance
  (§8.1, :class:`FixedWalk`) keeps its footsteps in each robot's frame as the paper did;
* the synchronization FSM (Fig. 7) classifies Δ_meas with hysteresis; its step-length changes
  (§7) apply only with ``SyncParams.step_gain`` > 0 (off by default: the frame correction does
  their work exactly, and both together would count the error twice);
* the carried mass and load share come from the robot sides' hand forces (eq. 29).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import numpy as np

from controller import planner as lp
from controller import planner_refs as refs
from controller.compliance import ArmComplianceState
from controller.estimation import MassFilterState, mass_filter_step, split_load
from controller.frame_observer import FrameObserverState, observe_planar
from controller.frozen import frozen_from
from controller.model import AXES
from controller.mpc import AxisReference, CentralizedController
from controller.obstacles import EMPTY_MAP, ObstacleMap
from controller.pair_frame import (
    pair_frame,
    references_to_frame,
    result_to_world,
    state_to_frame,
)
from controller.params import MpcParams, PairParams
from controller.stability import StabilityReport, stability_report
from controller.sync_fsm import NO_ADJUSTMENT, SyncState, adjustment, next_state, realignment
from robots.sim_estimation import RelativePoseEstimator
from robots.wire import schemas
from server.pair import rel_pose
from server.pair.arms import hand_displacement
from server.pair.goal_closing import GoalCloser
from server.pair.heading import PlannedHeading
from server.pair.outputs import COMMAND_STIFFNESS, RobotOutput, TickOutput, make_command, wire_footsteps
from server.pair.references import ReferenceCache
from server.pair.setup import FixedWalk, Setup
from server.pair.stance import restart_stance

__all__ = ["COMMAND_STIFFNESS", "FixedWalk", "PairController", "RobotOutput", "Setup",
           "TickOutput", "make_command"]


class PairController:
    """The central modules for one parameter set; :meth:`swap` installs a rebuilt controller.
    ``walk``: follow a walk planned in advance instead of the receding planner."""

    def __init__(self, setup: Setup, t_s: float = 0.0, walk: FixedWalk | None = None):
        self.setup = setup
        self.walk = walk
        self.obstacles: ObstacleMap = EMPTY_MAP   # the world's, checked by every replan (§7)
        self.set_command(lp.StopCommand())
        self.ctrl = CentralizedController(setup.pair, setup.mpc)
        self.stability = stability_report(setup.pair, setup.mpc, self.ctrl.axes["x"])
        self._estimator: RelativePoseEstimator | None = None
        self._k_eq = setup.pair.k_eq_n_per_m("x")
        self._steps: tuple = ((), ())        # the plan's steps and their landings (footsteps)
        self._heading = PlannedHeading()
        self._headings: tuple = (None, (0.0, 0.0))     # the plan's start, its torso headings
        self._ticking = threading.Lock()      # held by each tick (the references' worker waits)
        self.references = ReferenceCache(self._ticking)
        self.reset(t_s)

    @staticmethod
    def build(pair: PairParams, mpc: MpcParams) -> tuple[CentralizedController, StabilityReport]:
        """The expensive part of a parameter change (run it off the tick path)."""
        ctrl = CentralizedController(pair, mpc)
        return ctrl, stability_report(pair, mpc, ctrl.axes["x"])

    def swap(self, setup: Setup, built: tuple[CentralizedController, StabilityReport]) -> None:
        """Install a rebuilt controller at a tick boundary; the integrated state carries over."""
        geometry = (self.setup.pair.object_length_m, self.setup.pair.object_width_m)
        self.setup = setup
        self.ctrl, self.stability = built
        self._k_eq = setup.pair.k_eq_n_per_m("x")
        pparams = setup.planner_params()
        if pparams != self.pparams:      # the feet's spacing moved (m0, K): new references
            self.pparams = pparams
            self.references.reset()
        if (setup.pair.object_length_m, setup.pair.object_width_m) != geometry:
            self._estimator = None

    def restart_standing(self, t_s: float, states) -> None:
        """:meth:`reset` ``still`` at :func:`~server.pair.stance.restart_stance` (its CoMs kept)."""
        x, y = self.state["x"][[0, 3]], self.state["y"][[0, 3]]
        pose, feet = restart_stance(states, tuple(zip(x, y)), self.plan.start.pose[2])
        self.reset(t_s, pose, still=True, feet=feet)
        if feet is not None:
            self.state["x"][[0, 3]], self.state["y"][[0, 3]] = x, y
            rel, pred = self.measured_rel_pose(states), self.predicted_rel_pose()
            if rel is not None:         # where the pair stands, no slip
                self.observer = FrameObserverState(residual_m=(rel[0] - pred[0], rel[1] - pred[1]))

    def reset(self, t_s: float, pose: tuple[float, float, float] | None = None, *,
              still: bool = False, feet=None) -> None:
        """Stand still at ``pose`` (object centre): planner, MPC state, FSM, arms, observer.

        Args:
            t_s: the time of the reset (s).
            pose: the object centre's (x m, y m, yaw rad); default ``Setup.start_pose``.
            still: take no step at all, not even the FSM's realignment, until a command other
                than stop (:meth:`set_command`): the restart after an e-stop's release or a halt's
                resume, which must not by itself set the pair walking (ISO 13850), wherever it stands.
            feet: the robots' ankles ``[robot][0 left | 1 right]`` (x m, y m, yaw rad); default side by side.
        """
        s = self.setup
        self.still = still
        pose = pose or s.start_pose
        self.pparams = s.planner_params()
        self.plan = lp.initial_plan(self.pparams, pose, t_s, feet)
        self.references.reset()
        self.fsm = SyncState.NOMINAL
        self.arms = [ArmComplianceState.initial(s.arm) for _ in (0, 1)]
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        half = 0.5 * s.pair.distance_m
        x1, y1 = pose[0] - half * c, pose[1] - half * sn
        x2, y2 = pose[0] + half * c, pose[1] + half * sn
        self.state = {"x": np.array([x1, 0, 0, x2, 0, 0.0]),
                      "y": np.array([y1, 0, 0, y2, 0, 0.0])}
        if self.walk is not None:
            self.state = {ax: np.array(v, dtype=float) for ax, v in self.walk.start_state.items()}
        self.observer = FrameObserverState()
        self._feet_offset = (0.0, 0.0)      # ô when robot 2's feet were last placed (world, m)
        self._t_s = t_s
        self.mass = [MassFilterState(), MassFilterState()]
        self.ctrl.reset()

    def set_command(self, command: lp.Command, close_on: lp.GoalCommand | None = None) -> None:
        """The operator's command; a goal is closed on the measured pose once the plan
        reaches it (:mod:`server.pair.goal_closing`): ``close_on`` when given (a path's last
        waypoint, commanded in the plan's frame), else the command itself."""
        self.command = command
        if not isinstance(command, lp.StopCommand):
            self.still = False
        goal = close_on if close_on is not None else command
        self.closer = GoalCloser(goal if isinstance(goal, lp.GoalCommand) else None,
                                 self.setup.goal_closure)

    @property
    def goal_reached(self) -> bool:
        """The plan stands at its goal and the measured pose is within the closure's
        tolerances."""
        return (self.plan.status is lp.PlannerStatus.GOAL_REACHED and self.closer.closed
                and self.closer.missed_by is None)

    @property
    def goal_missed_by(self) -> tuple[float, float] | None:
        """How far (m, rad) the measured pose stayed from the goal after its last correction;
        None while the goal is open or when it was reached."""
        if self.plan.status is not lp.PlannerStatus.GOAL_REACHED or not self.closer.closed:
            return None
        return self.closer.missed_by

    @property
    def goal_corrections(self) -> int:
        """How many times the current goal was re-aimed from the measured pose."""
        return self.closer.corrections

    # --- measurements ------------------------------------------------------------------------
    @property
    def axis(self) -> np.ndarray:
        """The pair's axis (robot 1 → robot 2) in the world now, (2,)."""
        return np.array(self._axis_xy())

    @property
    def yaw_rad(self) -> float:
        """The pair's heading now (rad): where the robots' torsos point, turning with the feet."""
        if self.walk is not None or not self._turned():
            return 0.0                  # the §8.1 walks and a pair that never turned: along x
        return float(self._horizon_yaws()[0])

    def _horizon_yaws(self) -> np.ndarray:
        """planned_yaw now and at the N horizon samples (rad; :class:`PlannedHeading`)."""
        return self._heading.horizon(self.plan, self._t_s, self.setup.pair.sample_period_s,
                                     self.setup.mpc.horizon_steps)

    def _turned(self) -> bool:
        """Whether the plan turns (:func:`server.pair.heading.turned`)."""
        return self._heading.turned(self.plan)

    def _axis_xy(self) -> tuple[float, float]:
        """(cos, sin) of :attr:`yaw_rad`."""
        if self.walk is not None or not self._turned():
            return 1.0, 0.0             # cos 0, sin 0
        return self._heading.axis(self.plan, self._t_s, self.setup.pair.sample_period_s,
                                  self.setup.mpc.horizon_steps)

    def estimator(self) -> RelativePoseEstimator:
        if self._estimator is None:
            p = self.setup.pair
            self._estimator = RelativePoseEstimator(p.object_length_m, p.object_width_m,
                                                    p.object_length_m)
        return self._estimator

    def measured_rel_pose(self, states: tuple[schemas.RobotState | None, ...]
                          ) -> tuple[float, float] | None:
        """Measured (Δ, ℓ) along and across the pair's axis (m; :func:`rel_pose.measured_rel_pose`
        with ``Setup.rel_source``), or None without both states."""
        return rel_pose.measured_rel_pose(states, self.setup.rel_source, self.estimator,
                                          self._axis_xy(), self.setup.pair.distance_m)

    def measured_rel_disp(self, states: tuple[schemas.RobotState | None, ...]) -> float | None:
        """Measured Δ along the pair's axis (m, :meth:`measured_rel_pose`), or None."""
        rel = self.measured_rel_pose(states)
        return None if rel is None else rel[0]

    def predicted_rel_pose(self) -> tuple[float, float]:
        """The MPC state's (Δ, ℓ) along and across the planned axis (m)."""
        x, y = self.state["x"], self.state["y"]
        along, across = rel_pose.in_pair_frame(x.item(3) - x.item(0), y.item(3) - y.item(0),
                                               self._axis_xy())
        return along - self.setup.pair.distance_m, across

    def predicted_rel_disp(self) -> float:
        """The MPC state's Δ along the pair's axis (m)."""
        return self.predicted_rel_pose()[0]

    def _observe(self, rel_meas: tuple[float, float], dt_s: float) -> None:
        """Correct robot 2's state and the frame offset ô from (Δ_meas, ℓ_meas) (frame_observer)."""
        self.observer, corr, _ = observe_planar(self.observer, rel_meas, self.predicted_rel_pose(),
                                                self._axis_xy(), self.setup.observer, dt_s)
        if corr != (0.0, 0.0):      # new arrays: the last tick's output holds the old ones
            x, y = self.state["x"].copy(), self.state["y"].copy()
            x[3] += corr[0]
            y[3] += corr[1]
            self.state = {"x": x, "y": y}

    def _realign(self, t_s: float) -> int:
        """The FSM's realignment step (:func:`~controller.sync_fsm.realignment`) of a standing
        pair for robot 2's feet, placed with ô as it was at their last step (0 while the pair
        steps): stepping in place in the plan, robot 2 steps back under it in its own frame."""
        if any(st.t_start_s <= t_s for st in self.plan.steps):
            self._feet_offset = self.observer.offset_xy_m       # the feet follow ô
            return 0
        (ox, oy), (fx, fy) = self.observer.offset_xy_m, self._feet_offset
        # the feet less where the plan wants them: moved with ô since they were placed
        return realignment(rel_pose.in_pair_frame(ox - fx, oy - fy, self._axis_xy()),
                           self.setup.sync)

    def _weigh(self, states, dt_s: float) -> tuple[float | None, float | None]:
        """Eq. 29 on the robot sides' filtered vertical hand forces: (m0 kg, robot 1's share),
        None until both robot sides report a force."""
        st1, st2 = states
        if st1 is None or st2 is None or st1.hand_force_z_n is None or st2.hand_force_z_n is None:
            return None, None
        params, mass = self.setup.mass_filter, self.mass
        mass[0], m1 = mass_filter_step(mass[0], float(st1.hand_force_z_n), params, dt_s)
        mass[1], m2 = mass_filter_step(mass[1], float(st2.hand_force_z_n), params, dt_s)
        load = split_load(m1, m2)
        return load.total_kg, load.share_robot1

    # --- the tick ------------------------------------------------------------------------------
    def tick(self, t_s: float, dt_s: float,
             states: tuple[schemas.RobotState | None, schemas.RobotState | None]) -> TickOutput:
        with self._ticking:         # the worker samples new steps only between ticks
            return self._tick(t_s, dt_s, states)

    def _tick(self, t_s: float, dt_s: float,
              states: tuple[schemas.RobotState | None, schemas.RobotState | None]) -> TickOutput:
        s = self.setup
        clock = time.perf_counter
        t0 = clock()
        self._t_s = t_s
        rel_pose = self.measured_rel_pose(states)
        rel_meas = None if rel_pose is None else rel_pose[0]
        adjust = NO_ADJUSTMENT
        if rel_pose is not None:
            self._observe(rel_pose, dt_s)
            self.fsm = next_state(self.fsm, rel_meas, s.sync)
            if s.sync.step_gain != 0.0:         # else the frame correction re-places the feet
                # the robot walking backward (ahead along the motion) leads: robot 2 for vx ≥ 0
                back = isinstance(self.command, lp.VelocityCommand) and self.command.vx_m_s < 0
                adjust = adjustment(self.fsm, rel_meas, s.sync, 1 if back else 2)
            side = self._realign(t_s) if self.walk is None and not self.still else 0
            if side:
                adjust = dataclasses.replace(adjust, realign_side=side)
        mass_kg, share = self._weigh(states, dt_s)
        t1 = clock()
        n = s.mpc.horizon_steps
        if self.walk is None:
            aim = self.closer.command(self.plan, states, t_s, self.estimator())
            if aim is not None:
                self.command = aim
            self.plan = lp.replan(self.plan, t_s, self.command, self.pparams, adjust,
                                  self.obstacles)
            phases, track, k = self.references.sample(
                self.plan, self.pparams, s.pair.sample_period_s, s.mpc.constrain_zmp, n, t_s)
            steps, status = self._footsteps(), self.plan.status.value
            # Fig. 14: the ZMP reference follows the slipped feet, so they stay where they are
            step_frames = not s.mpc.zmp_ref_offset_on_error
        else:
            walk = self.walk
            phases, track = (lambda: walk.plan.phases), walk.track
            k = min(int(round(t_s / s.pair.sample_period_s)), track.n_samples - 1)
            steps = self.walk.plan.footsteps
            status = "walking" if t_s < self.walk.plan.duration_s else "standing"
            step_frames = False     # the pre-planned steps, in each robot's own frame
        window = track.window(k, n, bounds=s.mpc.constrain_zmp)
        axis_refs = {ax: frozen_from(AxisReference, {"zmp_ref_m": ref, "zmp_min_m": lo,
                                                     "zmp_max_m": hi})
                     for ax, (ref, lo, hi) in window.items()}
        state = self.state
        frame = None
        if self.walk is None and self._turned():   # the model holds with the pair along x
            yaws = self._horizon_yaws()
            if yaws.max() > yaws.min() or yaws[0] != 0.0:     # (feet still turning to 0: too)
                sx, sy = state["x"].tolist(), state["y"].tolist()
                centre = (0.5 * (sx[0] + sx[3]), 0.5 * (sy[0] + sy[3]))    # the pair's (m)
                frame = pair_frame(yaws[0], yaws[1:], s.pair.distance_m, s.pair.sample_period_s, centre,
                                   self.ctrl.zmp_acc_gain_s2)
                state = state_to_frame(state, frame)
                axis_refs = references_to_frame(axis_refs, frame)
        t2 = clock()
        result = self.ctrl.step(state, axis_refs)
        if frame is not None:
            result = result_to_world(result, frame)
        t3 = clock()
        stage = {"estimation": t1 - t0, "plan": t2 - t1, "mpc": t3 - t2}
        if not result.ok:
            return TickOutput(False, result.error, None, result, int(self.fsm), 0.0,
                              rel_meas, status, mass_est_kg=mass_kg, load_share_est_robot1=share,
                              slips_detected=self.observer.slips, stage_s=stage)
        self.state = {ax: result.axes[ax].next_state for ax in AXES}
        delta = self.predicted_rel_disp()
        px, py = self.state["x"].tolist(), self.state["y"].tolist()     # floats, in one call
        # robot 2 is commanded in its own frame: the pair's world minus its observed offset
        off = self.observer.offset_xy_m
        frames = ((0.0, 0.0), (float(off[0]), float(off[1])))
        outputs = []
        headings = self._torso_headings()
        for i in (0, 1):
            self.arms[i], hand = hand_displacement(self.arms[i], states[i], s.arm, dt_s)
            j = 3 * i                          # robot i's block in the axis state
            ox, oy = frames[i]
            fsteps = wire_footsteps(steps, i, t_s, frames[i] if step_frames else (0.0, 0.0))
            outputs.append(frozen_from(RobotOutput, {
                "com_pos_m": (px[j] - ox, py[j] - oy), "com_vel_m_s": (px[j + 1], py[j + 1]),
                "com_acc_m_s2": (px[j + 2], py[j + 2]), "footsteps": fsteps, "hand_disp_m": hand,
                "heading_rad": headings[i]}))
        stage["compliance"] = clock() - t3          # the arms and the per-robot outputs
        return frozen_from(TickOutput, {
            "ok": True, "error": None, "robots": (outputs[0], outputs[1]), "result": result,
            "fsm_state": int(self.fsm), "rel_disp_m": delta, "rel_disp_measured_m": rel_meas,
            "planner_status": status, "mass_est_kg": mass_kg, "load_share_est_robot1": share,
            "slips_detected": self.observer.slips, "stage_s": stage,
            "_diag_inputs": (t_s, states, outputs, frames, step_frames, result,
                             phases, track, window, delta, self._k_eq)})

    def _torso_headings(self) -> tuple[float, float]:
        """Both robots' torso headings at the plan's start (rad, ``planner.torso_target``),
        remade only when the start changes."""
        start = self.plan.start
        if self._headings[0] is not start:
            d = self.setup.pair.distance_m
            self._headings = (start, tuple(lp.torso_target(start.pose, 0.0, i, d)[2]
                                           for i in (0, 1)))
        return self._headings[1]

    def _footsteps(self) -> tuple:
        """The plan's landings (planner_refs.footsteps), remade only when its steps change."""
        if self._steps[0] != self.plan.steps:
            self._steps = (self.plan.steps, refs.footsteps(self.plan))
        return self._steps[1]
