"""One browser client's control panel: E-STOP, control hand-over, teleoperation, tuning, sim.

Built per client (``client.gui``) so a viewer's command widgets can be disabled while another
client holds control. Callbacks only validate and publish through :class:`Commander`; they never
touch controller objects and never wait for the server. A tuning change is judged first
(:func:`gains.assess`); one that is invalid is never sent, one that is unstable or near critical
waits for the "Confirm" button.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import viser

from controller.params import CONTROLLERS
from server.console.commands import MAX_SPEED_M_S, MAX_TURN_RAD_S, Commander, Sent
from server.console.gains import Assessment, assess, default_values
from server.tuning import TUNABLES, Tunable

LOG_SLIDERS = ("q_e", "r")                     # shown as log10 sliders
KEQ_LABEL = "K_eq [N/m] (sets K1 = K2 = 2 K_eq)"
TELEOP = {  # label -> (vx, vy, wz) as multiples of (speed, speed, turn rate); hotkey
    "Forward": ((1, 0, 0), "arrowup"), "Back": ((-1, 0, 0), "arrowdown"),
    "Left": ((0, 1, 0), "A"), "Right": ((0, -1, 0), "D"),
    "Turn left": ((0, 0, 1), "arrowleft"), "Turn right": ((0, 0, -1), "arrowright"),
    "Stop": ((0, 0, 0), "space"),
}


def slider_label(t: Tunable) -> str:
    base = f"log10 {t.label}" if t.name in LOG_SLIDERS else t.label
    return f"{base} [{t.unit}]" if t.unit else base


class ClientPanel:
    """The widgets of one client and what they publish; ``goal_pose()`` reads the gizmo."""

    def __init__(self, client: viser.ClientHandle, commander: Commander, *, simulation: bool,
                 goal_pose: Callable[[], tuple[float, float, float]]) -> None:
        self.client = client
        self.cid = client.client_id
        self.cmd = commander
        self._goal_pose = goal_pose
        self.applied: dict[str, float] = default_values()
        self.pending: dict[str, float] = {}
        self.assessment: Assessment = assess(self.applied)
        self._commands: list[Any] = []          # disabled unless this client holds control
        self._inputs: dict[str, Any] = {}
        gui = client.gui
        # always visible, always enabled: E-STOP
        self.estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.HAND_STOP, order=0.0,
                                    hint="Stop both robots now (any client may press it)")
        self.estop.on_click(lambda ev: self._report(self.cmd.estop(ev.client_id, True)))
        self.resume = self._button(gui, "Release E-STOP / resume", order=0.1, color="green")
        self.resume.on_click(lambda ev: self._report(self.cmd.estop(ev.client_id, False)))
        self.control_md = gui.add_markdown("", order=1.0)
        self.take = gui.add_button("Take control", order=1.1, color="blue")
        self.take.on_click(lambda ev: self.cmd.arbiter.take(self.cid))
        self.give = gui.add_button("Release control", order=1.2)
        self.give.on_click(lambda ev: self.cmd.arbiter.release(self.cid))
        self.feedback = gui.add_markdown("_no command sent yet_", order=1.3)
        self._teleop(gui)
        self._tuning(gui)
        if simulation:
            self._simulation(gui)
        self.set_holder(commander.arbiter.holder)

    # --- building ----------------------------------------------------------------------------
    def _button(self, gui: Any, label: str, **kw: Any) -> Any:
        handle = gui.add_button(label, **kw)
        self._commands.append(handle)
        return handle

    def _teleop(self, gui: Any) -> None:
        with gui.add_folder("Teleoperation", order=3.0):
            self.speed = gui.add_slider("Speed [m/s]", 0.01, MAX_SPEED_M_S, 0.01, 0.05)
            self.turn = gui.add_slider("Turn rate [rad/s]", 0.05, MAX_TURN_RAD_S, 0.05, 0.3)
            for label, (mult, key) in TELEOP.items():
                self._button(gui, label, hint=f"key: {key}").on_click(
                    lambda ev, m=mult: self._velocity(ev.client_id, m))
                gui.add_command(f"Teleop: {label}", hotkey=key).on_trigger(
                    lambda ev, m=mult: self._velocity(self.cid, m))
            self._button(gui, "Start walking to goal", color="teal",
                         hint="send the gizmo's pose as the goal").on_click(
                lambda ev: self._report(self.cmd.pose(ev.client_id, *self._goal_pose())))
            self._button(gui, "Stop walking").on_click(
                lambda ev: self._velocity(ev.client_id, (0, 0, 0)))
            gui.add_markdown("Keys: ↑/↓ forward/back, A/D left/right, ←/→ turn, space stop. "
                             "Drag the gizmo to set the goal pose.")

    def _tuning(self, gui: Any) -> None:
        with gui.add_folder("Tuning", order=4.0):
            self.pole_md = gui.add_markdown(self.assessment.markdown())
            self.confirm = self._button(gui, "Confirm and apply", color="orange", visible=False)
            self.confirm.on_click(lambda ev: self._confirm(ev.client_id))
            self.revert = self._button(gui, "Revert to applied values")
            self.revert.on_click(lambda ev: self._revert())
            keq = self.applied["k1_n_per_m"] * self.applied["k2_n_per_m"] / (
                self.applied["k1_n_per_m"] + self.applied["k2_n_per_m"])
            self.keq = gui.add_slider(KEQ_LABEL, 5.0, 500.0, 0.1, round(keq, 1))
            self._commands.append(self.keq)
            self.keq.on_update(lambda ev: self._keq_changed(ev.client_id))
            for t in TUNABLES:
                handle = self._input(gui, t, self.applied[t.name])
                self._inputs[t.name] = handle
                self._commands.append(handle)
                handle.on_update(lambda ev, t=t: self._changed(ev.client_id, t, ev.target.value))

    @staticmethod
    def _input(gui: Any, t: Tunable, value: float) -> Any:
        label = slider_label(t)
        if t.name == "controller":
            return gui.add_dropdown(label, CONTROLLERS, initial_value=CONTROLLERS[int(value)])
        if t.integer and t.hi - t.lo == 1:
            return gui.add_checkbox(label, bool(value))
        if t.name in LOG_SLIDERS:
            return gui.add_slider(label, math.log10(t.lo), math.log10(t.hi), 0.1,
                                  round(math.log10(value), 1))
        return gui.add_slider(label, t.lo, t.hi, t.step, value)

    def _simulation(self, gui: Any) -> None:
        with gui.add_folder("Simulation", order=5.0):
            self.slip_cm = gui.add_slider("Slip size [cm]", -5.0, 5.0, 0.5, 2.0)
            for robot in (1, 2):
                self._button(gui, f"Slip robot {robot}").on_click(
                    lambda ev, r=robot: self._report(
                        self.cmd.sim(ev.client_id, "slip", r, self.slip_cm.value / 100.0)))
            self.step_err_cm = gui.add_slider("Step-length error [cm]", -2.0, 2.0, 0.1, 0.5)
            self._button(gui, "Apply step error").on_click(lambda ev: self._report(
                self.cmd.sim(ev.client_id, "step_error", 0, self.step_err_cm.value / 100.0)))
            self.noise = gui.add_slider("Sensor noise (× nominal)", 0.0, 10.0, 0.1, 1.0)
            self._button(gui, "Apply noise").on_click(lambda ev: self._report(
                self.cmd.sim(ev.client_id, "noise", 0, self.noise.value)))
            self._button(gui, "Reset simulation", color="gray").on_click(
                lambda ev: self._report(self.cmd.sim(ev.client_id, "reset")))

    # --- state from the app ------------------------------------------------------------------
    def set_holder(self, holder: int | None) -> None:
        """Enable the command widgets only for the client holding control."""
        mine = holder == self.cid
        for handle in self._commands:
            handle.disabled = not mine
        me = self.cmd.operator(self.cid)
        if mine:
            self.control_md.content = f"**In control** as `{me}`"
        elif holder is None:
            self.control_md.content = f"Viewing as `{me}` — nobody holds control"
        else:
            self.control_md.content = (f"Viewing as `{me}` — control held by "
                                       f"`{self.cmd.operator(holder)}`")

    def sync_params(self, server_values: Mapping[str, float]) -> None:
        """Show the server's parameter values when this client has nothing pending."""
        if self.pending:
            return
        changed = {k: float(v) for k, v in server_values.items()
                   if k in self._inputs and abs(self.applied.get(k, math.nan) - v) > 1e-12}
        if not changed:
            return
        self.applied.update(changed)
        self._show(self.applied)
        self.assessment = assess(self.applied)
        self.pole_md.content = self.assessment.markdown()

    def _show(self, values: Mapping[str, float]) -> None:
        """Set the widgets (programmatic sets call callbacks with client None: ignored)."""
        for t in TUNABLES:
            handle, v = self._inputs[t.name], values[t.name]
            if t.name == "controller":
                handle.value = CONTROLLERS[int(v)]
            elif t.integer and t.hi - t.lo == 1:
                handle.value = bool(v)
            elif t.name in LOG_SLIDERS:
                handle.value = round(math.log10(v), 1)
            else:
                handle.value = v
        self.keq.value = round(values["k1_n_per_m"] * values["k2_n_per_m"]
                               / (values["k1_n_per_m"] + values["k2_n_per_m"]), 1)

    # --- callbacks ---------------------------------------------------------------------------
    def _report(self, sent: Sent) -> None:
        mark = "sent" if sent.ok else "**NOT SENT**"
        self.feedback.content = f"{mark} `{sent.operator}`: {sent.text}"

    def _velocity(self, client_id: int | None, mult: tuple[float, float, float]) -> None:
        v, w = float(self.speed.value), float(self.turn.value)
        self._report(self.cmd.velocity(client_id, mult[0] * v, mult[1] * v, mult[2] * w))

    @staticmethod
    def _to_value(t: Tunable, shown: Any) -> float:
        if t.name == "controller":
            return float(CONTROLLERS.index(shown))
        if t.name in LOG_SLIDERS:
            return min(t.hi, max(t.lo, 10.0 ** float(shown)))
        return float(shown)

    def _keq_changed(self, client_id: int | None) -> None:
        if client_id is None:
            return
        k = 2.0 * float(self.keq.value)
        self.pending.update(k1_n_per_m=k, k2_n_per_m=k)
        for name in ("k1_n_per_m", "k2_n_per_m"):
            self._inputs[name].value = k
        self._evaluate(client_id)

    def _changed(self, client_id: int | None, t: Tunable, shown: Any) -> None:
        if client_id is None:
            return
        self.pending[t.name] = self._to_value(t, shown)
        self._evaluate(client_id)

    def _evaluate(self, client_id: int) -> None:
        values = {**self.applied, **self.pending}
        self.assessment = a = assess(values)
        self.pole_md.content = a.markdown()
        if not a.valid:
            self.confirm.visible = False
            self._report(Sent(False, self.cmd.operator(client_id), f"not sent: {a.error}", 0.0))
        elif a.ok:
            self.confirm.visible = False
            self._send(client_id)
        else:
            self.confirm.visible = True
            self._report(Sent(False, self.cmd.operator(client_id),
                              f"not sent: {a.verdict} setting needs confirmation", 0.0))

    def _send(self, client_id: int | None) -> None:
        if not self.pending:
            return
        sent = self.cmd.params(client_id, self.pending)
        self._report(sent)
        if sent.ok:
            self.applied.update(self.pending)
            self.pending.clear()

    def _confirm(self, client_id: int | None) -> None:
        a = assess({**self.applied, **self.pending})
        if a.valid:
            self.confirm.visible = False
            self._send(client_id)

    def _revert(self) -> None:
        self.pending.clear()
        self.confirm.visible = False
        self._show(self.applied)
        self.assessment = assess(self.applied)
        self.pole_md.content = self.assessment.markdown()
