"""The 60 Hz server loop: Zenoh in, :class:`PairController` tick, one command per robot out.

Server states: STARTING (waiting for both robots) → RUNNING; any robot missing (liveliness
lost, state stale > 200 ms, robot side stopped) → HALTED and a stop command to both; an
operator e-stop → ESTOP. Leaving HALTED or ESTOP takes an operator action (an EStop release),
and never restarts motion by itself (ISO 13850): a goal received while stopped is refused
(``Diag.last_command`` says why) and the release resumes with the pair standing.
The loop never waits on the network or a UI: operator inputs are collected by callbacks and
taken at a tick boundary; a parameter change is rebuilt on a worker thread and swapped in at a
later tick; the robot commands (latest wins per robot), then status and diagnostics, are
encoded and published by one outbox thread (:mod:`server.live.outbox`). A Diag goes
out every tick while RUNNING and at 10 Hz otherwise (parameters and dominant pole only, no
robots), so a halted console still sees what the server applied.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import logging
import math
import sys
import threading
import time
from typing import Callable

import numpy as np

from controller import planner as lp
from controller.world import World
from robots.wire import schemas, topics
from robots.wire.fields import ARMED_SAFETY
from server.live.diagnostics import DiagInputs, build_diag
from server.live.links import LinkMonitor
from server.live.operator import OperatorInbox
from server.live.outbox import Outbox
from server.live.rate import RateLimiter
from server.live.rebuild import Rebuilder
from server.live.states import STOPPED_STATES, ServerState, refusal
from server.live.status import server_status
from server.live.world_link import WorldLink
from server.net import transport
from server.pair import tuning
from server.pair.controller import PairController, make_command
from server.pair.setup import Setup

log = logging.getLogger("tandem.server")

COMMAND_VALIDITY_S = 0.1
MASS_REBUILD_KG = 0.1        # eq. 29's estimate rebuilds the model when it moves this far
RATE_HZ = 60.0
IDLE_DIAG_PERIOD_S = 0.1     # Diag while the controller is not running (parameters, |λ|)
NOTICE_S = 10.0              # how long an event (a refused setting, a rebuild) is published


class ServerLoop:
    """The pair's live loop over one Zenoh node (module docstring): :meth:`run` ticks it."""

    def __init__(self, node: transport.Node, setup: Setup | None = None,
                 rate_hz: float = RATE_HZ, on_tick: Callable[[dict], None] | None = None,
                 world: World | None = None):
        self.node = node
        self.pair = node.pair
        self.setup = setup or Setup()
        self.rate = RateLimiter(rate_hz)
        self.links = LinkMonitor()
        self.inbox = OperatorInbox()
        self.on_tick = on_tick
        self.state = ServerState.STARTING
        self.message = "waiting for both robots"
        self._notice: tuple[str, bool, float] = ("", False, -math.inf)   # text, warning, s
        self._epochs: tuple[int | None, int | None] = (None, None)   # RobotState.world_epoch
        self._mass_est: tuple[float, float] | None = None   # eq. 29: (m0 kg, robot 1's share)
        self.seq = 0
        self.t0 = time.monotonic()
        self.ctrl = PairController(self.setup, 0.0)
        self.values = tuning.current_values(self.setup.pair, self.setup.mpc, self.setup.sync,
                                            self.setup)
        self.fallbacks: list[str] = []
        self.last_operator = ""
        self.last_command = ""
        self.goal: schemas.Goal | None = None
        self._rebuild = Rebuilder()              # off the tick, in its own process
        self._pending_setup: Setup | None = None
        self._idle_diag_s = -1e9
        self.outbox = Outbox(node, self.pair)
        self.outbox.start()
        # the world planned in, the global path followed (server.pair.path_following)
        self.world = WorldLink(world, self.setup, self.outbox.post, self.pair)
        self.ctrl.obstacles = self.world.obstacles
        self._wire()

    # --- wiring ----------------------------------------------------------------------------------
    def _wire(self) -> None:
        p = self.pair
        for robot in (1, 2):
            self.node.subscribe(topics.state_key(p, robot), "state",
                                lambda m: self.links.on_state(m, time.monotonic()),
                                expect_robot=robot)
        self.node.subscribe(topics.goal_key(p), "goal", self.inbox.on_goal)
        self.node.subscribe(topics.params_key(p), "params", self.inbox.on_params,
                            param_ranges=tuning.RANGES)
        self.node.subscribe(topics.estop_key(p), "estop", self.inbox.on_estop)
        self.node.subscribe(topics.world_edit_key(p), "world_edit", self.inbox.on_world)
        self.node.liveliness(self.links.on_liveliness)

    # --- operator inputs -------------------------------------------------------------------------
    def _handle_operator(self, t_s: float) -> None:
        events, params, who = self.inbox.take()
        for event in events:
            if isinstance(event, schemas.EStop):
                self._handle_estop(event, t_s)
            else:
                self._handle_goal(event, t_s)
        if params:
            self._request_params(params, who)
        edit = self.inbox.take_world()
        if edit is not None:
            refused = self.world.edit(edit, self.ctrl.plan, t_s)
            if refused:
                self._notify(refused, warning=True)
            else:
                self.last_operator, self.last_command = edit.operator, "world edited"
                self.ctrl.obstacles = self.world.obstacles

    def _handle_estop(self, e: schemas.EStop, t_s: float) -> None:
        self.last_operator, self.last_command = e.operator, \
            "e-stop" if e.engage else "e-stop release"
        if e.engage:
            self._halt(ServerState.ESTOP,
                       f"e-stop by {e.operator}" + (f": {e.reason}" if e.reason else ""))
        elif self.state in STOPPED_STATES:
            self._resume(t_s, e.operator)

    def _handle_goal(self, goal: schemas.Goal, t_s: float = 0.0) -> None:
        """Take an operator goal, or refuse it while the pair is stopped: a goal sent while
        the e-stop is latched (or the pair halted) is discarded, never kept for the resume."""
        self.last_operator = goal.operator
        if goal.velocity is not None:
            vx, vy, wz = goal.velocity
            cmd = lp.StopCommand() if (vx, vy, wz) == (0.0, 0.0, 0.0) else \
                lp.VelocityCommand(vx, vy, wz)
            text = "stop" if isinstance(cmd, lp.StopCommand) else \
                f"velocity ({vx:.3f}, {vy:.3f}, {wz:.3f})"
        else:
            cmd = lp.GoalCommand(*goal.pose)
            text = "goal ({:.2f}, {:.2f}, {:.2f})".format(*goal.pose)
        if self.state in STOPPED_STATES:
            self.last_command = f"refused {text}: {refusal(self.state)}"
            log.warning("%s from %s", self.last_command, goal.operator)
            return
        self.goal, self.last_command = goal, text
        if self.world.goal(goal, self.ctrl.plan, t_s):    # planned through the world first
            self.last_command = f"{text} through the world: planning"
            cmd = lp.StopCommand()
        self.ctrl.set_command(cmd)

    def _request_params(self, values: dict[str, float], who: str) -> None:
        try:
            merged = {**self.values, **values}
            pair, mpc, sync = tuning.apply_values(self.setup.pair, self.setup.mpc,
                                                  self.setup.sync, merged)
        except ValueError as exc:
            self._notify(f"parameters from {who} refused: {exc}", warning=True)
            return
        self.last_operator, self.last_command = who, "params " + ", ".join(
            f"{k}={v:g}" for k, v in values.items())
        self.values = merged
        setup = dataclasses.replace(self.setup, pair=pair, mpc=mpc, sync=sync,
                                    **tuning.setup_values(merged))
        if setup.mass_from_estimate and self._mass_est is not None:   # the estimate rules m0
            setup = dataclasses.replace(setup, pair=setup.pair.replace(
                load_mass_kg=self._mass_est[0], load_share_robot1=self._mass_est[1]))
        self._pending_setup = setup
        if not self._rebuild.busy:
            self._rebuild.start(setup)

    def _reweigh(self, out) -> None:
        """Rebuild the model (off the tick) when eq. 29's estimate of m0 moved more than
        MASS_REBUILD_KG from the value in use, while the model takes m0 from the estimate
        (``m0_from_estimate``; the operator's set m0 stays in the tunables): the deadband is the
        hysteresis, so a noisy estimate near a value does not rebuild every tick."""
        m0 = out.mass_est_kg
        if m0 is None:
            return
        hi = tuning.BY_NAME["m0_kg"].hi
        m0 = min(max(m0, 0.0), hi)
        self._mass_est = (m0, float(out.load_share_est_robot1))
        pending = self._pending_setup or self.setup
        if not pending.mass_from_estimate or abs(m0 - pending.pair.load_mass_kg) <= MASS_REBUILD_KG:
            return
        pair = pending.pair.replace(load_mass_kg=m0,
                                    load_share_robot1=float(out.load_share_est_robot1))
        self._notify(f"carried mass estimated {m0:.2f} kg (eq. 29): model rebuilt")
        self._pending_setup = dataclasses.replace(pending, pair=pair)
        if not self._rebuild.busy:
            self._rebuild.start(self._pending_setup)

    @property
    def rebuilding(self) -> bool:
        """A parameter change is being built, or waits to be (the old model runs meanwhile)."""
        return self._rebuild.building is not None or self._pending_setup is not None

    def _maybe_swap(self) -> None:
        """Install a finished rebuild (at a tick boundary), then build what came meanwhile."""
        building = self._rebuild.building
        try:
            done = self._rebuild.take()
        except Exception as exc:   # noqa: BLE001 - ours raise ValueError, the solvers other types: report, keep the old model
            log.exception("rebuild failed")
            self._notify(f"rebuild failed: {exc}", warning=True)
            done = None
            if self._pending_setup is building:
                self._pending_setup = None
        if done is not None:
            self.setup, built = done
            self.ctrl.swap(self.setup, built)
            if self._pending_setup is building:
                self._pending_setup = None
        if self._rebuild.building is None and self._pending_setup is not None:
            self._rebuild.start(self._pending_setup)

    # --- state machine ---------------------------------------------------------------------------
    def _halt(self, state: ServerState, reason: str) -> None:
        if self.state != state:
            log.warning("%s: %s", state, reason)
        self.state, self.message = state, reason
        self.ctrl.set_command(lp.StopCommand())
        self.world.cancel()
        self._send_all("stop")

    def _resume(self, t_s: float, who: str) -> None:
        problems = [p for v in self._views() if (p := v.resume_problem())]
        if problems:
            self.message = f"cannot resume: {problems[0]}"
            return
        # standing where the feet came down: it steps again on a new command only (not for
        # the FSM's realignment)
        self.ctrl.restart_standing(t_s, tuple(v.state for v in self._views()))
        self.ctrl.set_command(lp.StopCommand())
        self.world.cancel()
        self.goal = None
        self._send_all("hold")
        self.state, self.message = ServerState.RESUMING, f"resumed by {who}"

    def _watch_world(self, views, t_s: float) -> None:
        """Restart the pair when a robot's world was reset (the simulator's Reset simulation,
        ``RobotState.world_epoch``): planner pose, MPC state, FSM, arms, frame observer and
        mass filter back to the start pose together, standing; the robot sides stop on the
        reset and are re-armed (RESUMING), except under a latched e-stop."""
        epochs = tuple(None if v.state is None else v.state.world_epoch for v in views)
        reset = any(e is not None and p is not None and e != p
                    for e, p in zip(epochs, self._epochs))
        self._epochs = tuple(p if e is None else e for e, p in zip(epochs, self._epochs))
        if not reset:
            return
        self.ctrl.reset(t_s)
        self.ctrl.set_command(lp.StopCommand())
        self.world.cancel(reset=True)
        self.goal = None
        self.last_command = "simulation reset"
        log.info("a robot's world was reset: the pair restarts at its start pose")
        if self.state in (ServerState.RUNNING, ServerState.RESUMING, ServerState.HALTED):
            self.state = ServerState.RESUMING
            self.message = "simulation reset: the pair restarts standing at its start pose"

    def _views(self):
        now = time.monotonic()
        return [self.links.view(r, now) for r in (1, 2)]

    # --- commands --------------------------------------------------------------------------------
    def _command(self, robot: int, mode: str, out=None) -> schemas.RobotCommand:
        self.seq += 1
        return make_command(robot, self.seq, mode, out, validity_s=COMMAND_VALIDITY_S)

    def _send_all(self, mode: str) -> None:
        for robot in (1, 2):
            self.outbox.send(robot, self._command(robot, mode))

    # --- the tick --------------------------------------------------------------------------------
    def tick(self) -> None:
        self._tick_t0 = time.perf_counter()      # Diag.tick_s: this tick's compute time
        now = time.monotonic()
        t_s = now - self.t0
        for robot, exc in self.outbox.take_rejected():
            self._halt(ServerState.HALTED, f"command to robot {robot} invalid: {exc}")
        self._handle_operator(t_s)
        self._maybe_swap()
        views = self._views()
        self._watch_world(views, t_s)
        problems = [v.problem() for v in views if v.problem()]
        states = tuple(v.state for v in views)
        if self.state is ServerState.STARTING and not problems:
            self.ctrl.reset(t_s)
            self._send_all("hold")
            self.state, self.message = ServerState.RESUMING, "both robots present"
        elif self.state is ServerState.RESUMING:
            newest = max(e for e in self._epochs if e is not None) if any(
                e is not None for e in self._epochs) else 0
            if all(v.state is not None and v.fresh and v.state.safety in ARMED_SAFETY
                   and v.state.world_epoch == newest for v in views):   # both after a reset
                self.state, self.message = ServerState.RUNNING, "running"
            elif not any(v.fresh for v in views):
                self._halt(ServerState.HALTED, problems[0] if problems else "robots silent")
            elif self.seq % 20 == 0:            # re-arm a robot side still in SAFE
                for v in views:
                    if v.state is not None and v.state.safety == "SAFE":
                        self.outbox.send(v.robot, self._command(v.robot, "hold"))
        elif self.state is ServerState.RUNNING and problems:
            self._halt(ServerState.HALTED, problems[0])
        out = None
        if self.state is ServerState.RUNNING:
            for text in self.world.follower.steer(self.ctrl, states, t_s):   # its waypoint
                self._notify(text, warning=True)
            out = self.ctrl.tick(t_s, self.rate.period_s, states)
            if not out.ok:
                self._halt(ServerState.HALTED, f"controller error: {out.error}")
            else:
                for robot in (1, 2):
                    self.outbox.send(robot, self._command(robot, "com", out.robots[robot - 1]))
                self._reweigh(out)
                if out.result.fallback:
                    self.fallbacks = ([f"t={t_s:.2f}s {p.fallback}" for p in out.result.axes.values()
                                       if p.fallback] + self.fallbacks)[:8]
        self._publish_status(views, out, t_s)
        self.world.publish(now)

    def _notify(self, text: str, warning: bool = False) -> None:
        """An event the operator should see for NOTICE_S (the state's own message stays)."""
        (log.warning if warning else log.info)(text)
        self._notice = (text, warning, time.monotonic())

    def _messages(self) -> dict[str, str]:
        """ServerStatus' message (the state's reason, or a fresh event while RUNNING) and
        warning (a fresh refused setting or failed rebuild)."""
        text, warning, at = self._notice
        fresh = time.monotonic() - at <= NOTICE_S
        running_event = fresh and self.state is ServerState.RUNNING
        return {"message": (text if running_event else self.message)[:256],
                "warning": text[:256] if fresh and warning else ""}

    def _publish_status(self, views, out, t_s: float) -> None:
        st = self.rate.stats()
        self.seq += 1
        now = time.time()
        status = server_status(self.seq, now, self.state, st, views, self.node.rejects.by_code(),
                               out.fsm_state if out is not None and out.ok else 0,
                               self.fallbacks, **self._messages())
        self.outbox.post(topics.status_key(self.pair), status)
        ok = out is not None and out.ok
        if ok or t_s - self._idle_diag_s >= IDLE_DIAG_PERIOD_S:
            if not ok:
                self._idle_diag_s = t_s
            plan = self.ctrl.plan
            self.outbox.post(topics.diag_key(self.pair), functools.partial(
                build_diag, out if ok else None, DiagInputs(
                    self.seq, now, t_s, time.perf_counter() - self._tick_t0, self.setup,
                    self.ctrl.stability, dict(self.values), self.goal, self.last_operator,
                    self.last_command, plan.planned_velocity, plan.command_clipped,
                    self.ctrl.goal_reached, self.ctrl.goal_missed_by)))
        if self.on_tick is not None:
            self.on_tick({"t_s": t_s, "state": self.state, "out": out})

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        # The loop shares the interpreter with the rebuild, publisher and Zenoh threads: a
        # 1 ms switch interval (default 5 ms) bounds how long it can wait for the GIL.
        sys.setswitchinterval(0.001)
        gc.collect()
        gc.freeze()     # everything built so far is long-lived: a full pass over it takes ~50 ms
        self._rebuild.prepare()
        # the first tick's one-time cost, now: eq. 21–22's estimator loads its compiled kernels
        self.ctrl.estimator().estimate(*[np.zeros(schemas.N_JOINTS)] * 2)     # (15–50 ms)
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop.is_set() and (end is None or time.monotonic() < end):
                self.rate.tick_started()
                try:
                    self.tick()
                except Exception as exc:   # noqa: BLE001 - halt, never die silently
                    log.exception("tick failed")
                    self._halt(ServerState.HALTED, f"tick failed: {exc}")
                self.rate.sleep()
        finally:
            self.world.close()
            self._rebuild.close()
            self.outbox.close()         # what is pending goes first, then the stops directly
            for _ in range(3):
                for robot in (1, 2):
                    try:
                        self.node.publish(topics.cmd_key(self.pair, robot),
                                          self._command(robot, "stop"))
                    except Exception:      # noqa: BLE001 - the stop path must not raise
                        log.exception("sending stop to robot %d failed", robot)

    @property
    def stats(self):
        return self.rate.stats()
