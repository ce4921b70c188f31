"""One browser client's control panel: the state banner, E-STOP, control hand-over,
teleoperation, tuning (:mod:`tuning_panel`), the camera and the simulation.

Built per client (``client.gui``) so a viewer's command widgets can be disabled while another
client holds control. Callbacks only validate and publish through :class:`Commander`; they never
touch controller objects and never wait for the server. :meth:`ClientPanel.update` (from the
console's draw thread) shows the pair's :class:`~server.console.banner.Condition`: a loud banner
with the reason and the next action, a latched-looking E-STOP, *Release E-STOP / resume*
enabled only when something is stopped, and "press Forward" after a resume.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from robots.wire import schemas
from server.console.banner import Condition, banner_markdown
from server.console.camera import CameraFollow
from server.console.commands import Commander, Sent, planner_speed_limits
from server.console.feed import Snapshot
from server.console.goal import FRAMES, GoalDraft, pair_pose, typed_goal
from server.console.scene import set_if_changed
from server.console.tuning_panel import KEQ_LABEL, TuningPanel

__all__ = ["ClientPanel", "KEQ_LABEL"]

TELEOP = {  # label -> (vx, vy, wz) as multiples of (speed, speed, turn rate); hotkey
    "Forward": ((1, 0, 0), "arrowup"), "Back": ((-1, 0, 0), "arrowdown"),
    "Left": ((0, 1, 0), "A"), "Right": ((0, -1, 0), "D"),
    "Turn left": ((0, 0, 1), "arrowleft"), "Turn right": ((0, 0, -1), "arrowright"),
    "Stop": ((0, 0, 0), "space"),
}
RESUME_HINT_S = 30.0
RESUME_HINT = ("the robots stand still after a resume: press <i>Forward</i> (↑) or "
               "<i>Start walking to goal</i>")


class ClientPanel:
    """The widgets of one client and what they publish; ``goal`` is the goal being composed
    (shared by every page), ``pair_pose()`` the pair's pose now (None: not known)."""

    def __init__(self, client: viser.ClientHandle, commander: Commander, *, simulation: bool,
                 goal: GoalDraft, pair_pose: Callable[[], tuple[float, float, float] | None]
                 ) -> None:
        self.client = client
        self.cid = client.client_id
        self.cmd = commander
        self.goal = goal
        self._pair_pose = pair_pose
        self._commands: list[Any] = []          # disabled unless this client holds control
        self._motion: list[Any] = []            # ... and also while the pair is stopped
        self.mine = False
        self.condition: Condition | None = None
        self._hint_until = 0.0
        self._centre: np.ndarray | None = None
        self.updates = 0                        # calls of update(), for tests
        gui = client.gui
        self.banner = gui.add_html(banner_markdown(Condition("warn", "CONNECTING")), order=-1.0)
        # always visible, always enabled: E-STOP
        self.estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.HAND_STOP, order=0.0,
                                    hint="Stop both robots now (any client may press it)")
        self.estop.on_click(lambda ev: self._report(self.cmd.estop(ev.client_id, True)))
        self.resume = gui.add_button("Release E-STOP / resume", order=0.1, color="green",
                                     disabled=True)
        self.resume.on_click(lambda ev: self._report(self.cmd.estop(ev.client_id, False)))
        self.control_md = gui.add_markdown("", order=1.0)
        self.name = gui.add_text("Your name", commander.tab_id(self.cid), order=1.05,
                                 hint="shown to the other operators (default: this tab's id)")
        self.name.on_update(lambda ev: self._rename(ev.client_id))
        self.take = gui.add_button("Take control", order=1.1, color="blue")
        self.take.on_click(lambda ev: self.cmd.arbiter.take(self.cid))
        self.give = gui.add_button("Release control", order=1.2)
        self.give.on_click(lambda ev: self.cmd.arbiter.release(self.cid))
        self.feedback = gui.add_markdown("_no command sent yet_", order=1.3)
        self._teleop(gui)
        self.tuning = TuningPanel(gui, self.cid, commander, self._report, self._register)
        self.camera = CameraFollow(client.camera)
        with gui.add_folder("View", order=4.5):
            self.follow = gui.add_checkbox("Camera follows the pair", True)
            self.follow.on_update(lambda ev: setattr(self.camera, "enabled",
                                                     bool(self.follow.value)))
            gui.add_button("Recentre view").on_click(
                lambda ev: self.camera.recentre(self._centre))
        if simulation:
            self._simulation(gui)
        self.set_holder(commander.arbiter.holder)

    # --- building ----------------------------------------------------------------------------
    def _register(self, handle: Any) -> Any:
        self._commands.append(handle)
        return handle

    def _button(self, gui: Any, label: str, **kw: Any) -> Any:
        return self._register(gui.add_button(label, **kw))

    def _motion_button(self, gui: Any, label: str, **kw: Any) -> Any:
        """A button that makes the pair walk: greyed while an e-stop or a halt is latched."""
        handle = gui.add_button(label, **kw)
        self._motion.append(handle)
        return handle

    def _teleop(self, gui: Any) -> None:
        with gui.add_folder("Teleoperation", order=3.0):
            # what the planner plans at most (forward; sideways and turning as it says)
            vx, vy, wz = planner_speed_limits(self.goal.params)
            self.speed = gui.add_slider("Speed [m/s]", 0.005, round(vx, 3), 0.005,
                                        min(0.05, round(vx, 3)))
            self.turn = gui.add_slider("Turn rate [rad/s]", 0.005, round(wz, 3), 0.005,
                                       round(wz, 3))
            gui.add_markdown(f"The planner plans at most {vx:.3f} m/s forward or back, "
                             f"{vy:.3f} m/s sideways and {wz:.3f} rad/s turning (each alone).")
            self.planned_md = gui.add_markdown("")
            for label, (mult, key) in TELEOP.items():
                self._motion_button(gui, label, hint=f"key: {key}").on_click(
                    lambda ev, m=mult: self._velocity(ev.client_id, m))
                gui.add_command(f"Teleop: {label}", hotkey=key).on_trigger(
                    lambda ev, m=mult: self._velocity(self.cid, m))
            self._motion_button(gui, "Stop walking").on_click(
                lambda ev: self._velocity(ev.client_id, (0, 0, 0)))
            gui.add_markdown("Keys: ↑/↓ forward/back, A/D left/right, ←/→ turn, space stop.")
        self._goal_folder(gui)

    def _goal_folder(self, gui: Any) -> None:
        with gui.add_folder("Goal", order=3.5):
            gui.add_markdown("Drag the gizmo, Shift+click the floor, or type a pose and "
                             "preview it; the pair walks only on *Start walking to goal*.")
            self.goal_x = self._register(gui.add_number("x [m]", 0.3, step=0.05))
            self.goal_y = self._register(gui.add_number("y [m]", 0.0, step=0.05))
            self.goal_yaw = self._register(gui.add_number("yaw [deg]", 0.0, step=5.0))
            self.goal_frame = self._register(gui.add_dropdown("frame", FRAMES, initial_value=FRAMES[1]))
            self._button(gui, "Preview typed goal").on_click(
                lambda ev: self._preview_typed(ev.client_id))
            self.goal_md = gui.add_markdown("_no goal composed_")
            self._motion_button(gui, "Start walking to goal", color="teal",
                                hint="send the previewed goal").on_click(
                lambda ev: self._start_goal(ev.client_id))
            self._button(gui, "Cancel goal", hint="stop at the next step").on_click(
                lambda ev: self._cancel_goal(ev.client_id))

    def _simulation(self, gui: Any) -> None:
        with gui.add_folder("Simulation", order=5.0):
            self.slip_cm = gui.add_slider("Slip size [cm]", -5.0, 5.0, 0.5, 2.0)
            # in the pair's frame: along its axis (+ toward robot 2) or across it (+ left)
            self.slip_dir = gui.add_dropdown("Slip direction", schemas.SLIP_DIRECTIONS,
                                             initial_value=schemas.SLIP_DIRECTIONS[0])
            for robot in (1, 2):
                self._button(gui, f"Slip robot {robot}").on_click(
                    lambda ev, r=robot: self._report(self.cmd.sim(
                        ev.client_id, "slip", r, self.slip_cm.value / 100.0,
                        self.slip_dir.value)))
            self.step_err_cm = gui.add_slider("Step-length error [cm]", -2.0, 2.0, 0.1, 0.5)
            self._button(gui, "Apply step error").on_click(lambda ev: self._report(
                self.cmd.sim(ev.client_id, "step_error", 0, self.step_err_cm.value / 100.0)))
            self.noise = gui.add_slider("Sensor noise (× nominal)", 0.0, 10.0, 0.1, 1.0)
            self._button(gui, "Apply noise").on_click(lambda ev: self._report(
                self.cmd.sim(ev.client_id, "noise", 0, self.noise.value)))
            self._button(gui, "Reset simulation", color="gray").on_click(
                lambda ev: self._report(self.cmd.sim(ev.client_id, "reset")))

    # --- state from the app ------------------------------------------------------------------
    def set_holder(self, holder: int | None, previous: int | None = None) -> None:
        """Enable the command widgets only for the client holding control; tell a client that
        lost control who took it."""
        self.mine = mine = holder == self.cid
        for handle in self._commands:
            handle.disabled = not mine
        self._enable_stopped()
        me = self.cmd.operator(self.cid)
        if mine:
            self.control_md.content = f"**In control** as `{me}`"
        elif holder is None:
            self.control_md.content = f"Viewing as `{me}` — nobody holds control"
        else:
            self.control_md.content = (f"Viewing as `{me}` — control held by "
                                       f"`{self.cmd.operator(holder)}`")
            if previous == self.cid:
                self.client.add_notification(
                    "Control taken", f"{self.cmd.operator(holder)} took control from you.",
                    color="orange", auto_close_seconds=10.0)

    def _enable_stopped(self) -> None:
        """*Release E-STOP / resume* only when something is stopped; the motion buttons only
        when nothing is (the server refuses motion then: a release must not restart it)."""
        stopped = self.condition is not None and self.condition.stopped
        self.resume.disabled = not (self.mine and stopped)
        for handle in self._motion:
            handle.disabled = not self.mine or stopped

    def update(self, cond: Condition, snap: Snapshot, now: float) -> None:
        """Show ``cond`` (banner, E-STOP look, resume) and the server's parameters; follow the
        pair with the camera."""
        before = self.condition
        self.condition = cond
        if before is not None and before.stopped and cond.state == "RUNNING" and not cond.stopped:
            self._hint_until = now + RESUME_HINT_S
        diag = snap.diag.msg if snap.diag is not None else None
        if diag is not None and diag.walking:
            self._hint_until = 0.0
        hint = RESUME_HINT if cond.level == "ok" and now < self._hint_until else ""
        set_if_changed(self.banner, "content", banner_markdown(cond, hint))
        set_if_changed(self.estop, "label", "E-STOP LATCHED" if cond.latched else "E-STOP")
        set_if_changed(self.estop, "icon",
                       viser.Icon.LOCK if cond.latched else viser.Icon.HAND_STOP)
        set_if_changed(self.estop, "color", "dark" if cond.latched else "red")
        if before is None or before.stopped != cond.stopped:
            self._enable_stopped()
        set_if_changed(self.planned_md, "content", planned_markdown(diag))
        self.tuning.server_state = cond.state
        if snap.diag is not None:
            status = snap.status.msg.message if snap.status is not None else ""
            self.tuning.sync(snap.diag.msg, snap.diag.age_s, status)
        pose = pair_pose(snap)
        self._centre = None if pose is None else np.array([pose[0], pose[1], 0.0])
        self.camera.update(self._centre)
        self.updates += 1

    # --- callbacks ---------------------------------------------------------------------------
    def _rename(self, client_id: int | None) -> None:
        if client_id != self.cid:
            return                         # a programmatic set
        self.cmd.set_name(self.cid, str(self.name.value))
        self.cmd.arbiter.announce()        # every panel shows the holder's new name
    def _report(self, sent: Sent) -> None:
        mark = "sent" if sent.ok else "**NOT SENT**"
        self.feedback.content = f"{mark} `{sent.operator}`: {sent.text}"

    def show_goal(self, text: str) -> None:
        """Show what the goal being composed would do (from the app, on any change)."""
        set_if_changed(self.goal_md, "content", text)

    def _preview_typed(self, client_id: int | None) -> None:
        if not self.cmd.arbiter.may_command(client_id):
            return
        values = (float(self.goal_x.value), float(self.goal_y.value), float(self.goal_yaw.value))
        try:
            pose = typed_goal(values, str(self.goal_frame.value), self._pair_pose())
        except ValueError as exc:
            self.show_goal(f"**not previewed**: {exc}")
            return
        self.goal.propose(pose, self._pair_pose())

    def _start_goal(self, client_id: int | None) -> None:
        pose = self.goal.pose
        if pose is None:
            self._report(Sent(False, self.cmd.operator(client_id), "no goal composed: drag the "
                              "gizmo or type one and preview it", 0.0))
            return
        sent = self.cmd.pose(client_id, *pose)
        self._report(sent)
        if sent.ok:
            self.goal.clear()

    def _cancel_goal(self, client_id: int | None) -> None:
        """Drop the goal being composed and stop the walk at the next step (a zero velocity:
        the planner's closing step)."""
        if self.cmd.arbiter.may_command(client_id):
            self.goal.clear()
        self._velocity(client_id, (0, 0, 0))

    def _velocity(self, client_id: int | None, mult: tuple[float, float, float]) -> None:
        v, w = float(self.speed.value), float(self.turn.value)
        self._report(self.cmd.velocity(client_id, mult[0] * v, mult[1] * v, mult[2] * w))


def planned_markdown(diag: schemas.Diag | None) -> str:
    """What the planner plans now and whether it clipped the command ('' when standing)."""
    if diag is None or diag.planned_velocity is None or not any(diag.planned_velocity):
        return ""
    vx, vy, wz = diag.planned_velocity
    text = f"Planned: {vx:+.3f} m/s, {vy:+.3f} m/s, {wz:+.3f} rad/s"
    if diag.command_clipped and diag.goal_velocity is not None:
        cx, cy, cw = diag.goal_velocity
        text += (f" — **clipped** from {cx:+.3f}, {cy:+.3f}, {cw:+.3f} "
                 "(the planner's step limits)")
    return text
