"""One client's tuning folder: sliders from :data:`server.pair.tuning.TUNABLES`, the pole read-out
and what happens to a change.

A change is judged first (:func:`gains.assess`, on the plant the server runs): one that is
invalid is never sent, one that is unstable or near critical waits for *Confirm and apply*.
Only the client holding control may change anything; a viewer's edit is put back at once with
a message. A sent value is *awaiting* until the server's diagnostics show it (the server publishes
them while halted too): the widgets never jump back to an older server value meanwhile; if a fresh Diag still shows another value :data:`CONFIRM_S` after sending, the
server did not take it and the panel says so (with the server's own message).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from controller.params import CONTROLLERS, k_eq
from robots.wire import schemas
from server.console.commands import Commander, Sent
from server.console.gains import Assessment, assess, default_values
from server.console.prediction import DeltaPrediction, Predictor
from server.console.scene import set_if_changed
from server.pair.tuning import TUNABLES, Tunable

LOG_SLIDERS = ("q_e", "r")                     # shown as log10 sliders
KEQ_LABEL = "K_eq [N/m] (sets K1 = K2 = 2 K_eq)"
CONFIRM_S = 1.5          # a sent value the server's fresh Diag does not show by then: refused
FRESH_DIAG_S = 0.5       # only a Diag younger than this says what the server runs now
# a viewer's number boxes look and act disabled (viser disables a slider's track only)
VIEWER_CSS = ("<style>.mantine-Slider-root[data-disabled] ~ .mantine-NumberInput-root input"
              "{pointer-events:none;opacity:0.45;background:#f1f3f5}</style>")


def slider_label(t: Tunable) -> str:
    base = f"log10 {t.label}" if t.name in LOG_SLIDERS else t.label
    return f"{base} [{t.unit}]" if t.unit else base


def same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


class TuningPanel:
    """The tuning widgets of client ``cid``; ``report(Sent)`` shows an outcome to the client;
    ``register(handle)`` adds a widget to the client's command widgets (disabled for viewers)."""

    def __init__(self, gui: Any, cid: int, commander: Commander,
                 report: Callable[[Sent], None], register: Callable[[Any], Any]) -> None:
        self.cid, self.cmd, self._report = cid, commander, report
        self.applied: dict[str, float] = default_values()
        self.pending: dict[str, float] = {}
        self.awaiting: dict[str, tuple[float, float]] = {}     # name -> (value, sent wall s)
        self.assessment: Assessment = assess(self.applied)
        self._inputs: dict[str, Any] = {}
        self.server_state = ""                  # the server's state, set by the client panel
        self.prediction: DeltaPrediction | None = None
        self._predictor: Predictor | None = None    # started on the first change
        self._lock = threading.RLock()              # GUI callbacks vs. the prediction thread
        self._sender: int | None = None             # who asked for the change being predicted
        gui.add_html(VIEWER_CSS)
        with gui.add_folder("Tuning", order=4.0):
            self.server_md = gui.add_markdown("_server: no diagnostics yet_")
            self.pole_md = gui.add_markdown(self.assessment.markdown(applied=True))
            self.predict_md = gui.add_markdown("_a change is predicted (Δ against the arms' "
                                               "range) before it is applied_")
            self.confirm = register(gui.add_button("Confirm and apply", color="orange",
                                                   visible=False))
            self.confirm.on_click(lambda ev: self._confirm(ev.client_id))
            self.revert = register(gui.add_button("Revert to applied values"))
            self.revert.on_click(lambda ev: self._revert())
            self.keq = register(gui.add_slider(KEQ_LABEL, 5.0, 500.0, 0.1, round(
                k_eq(self.applied["k1_n_per_m"], self.applied["k2_n_per_m"]), 1)))
            self.keq.on_update(lambda ev: self._keq_changed(ev.client_id))
            for t in TUNABLES:
                handle = register(self._input(gui, t, self.applied[t.name]))
                self._inputs[t.name] = handle
                handle.on_update(lambda ev, t=t: self._changed(ev.client_id, t, ev.target.value))

    @staticmethod
    def _input(gui: Any, t: Tunable, value: float) -> Any:
        label = slider_label(t)
        if t.kind == "choice":
            return gui.add_dropdown(label, CONTROLLERS, initial_value=CONTROLLERS[int(value)])
        if t.kind == "bool":
            return gui.add_checkbox(label, bool(value))
        if t.name in LOG_SLIDERS:
            return gui.add_slider(label, math.log10(t.lo), math.log10(t.hi), 0.1,
                                  round(math.log10(value), 1))
        return gui.add_slider(label, t.lo, t.hi, t.step, value)

    # --- from the server ---------------------------------------------------------------------
    def sync(self, diag: schemas.Diag | None, age_s: float, status_message: str = "") -> None:
        """Follow the server's parameters and stability from a Diag (``age_s`` old)."""
        if diag is None:
            return
        set_if_changed(self.server_md, "content", (
            f"**Server runs:** K_eq {diag.k_eq_n_per_m:.1f} N/m, |λ| "
            f"**{diag.dominant_pole_abs:.5f}** "
            f"({'stable' if diag.stable else '**UNSTABLE**'}), controller `{diag.controller}`"
            + ("" if age_s <= FRESH_DIAG_S else f" — _as of {age_s:.0f} s ago_")
            + "  \n" + mass_markdown(diag)))
        if age_s > FRESH_DIAG_S or not diag.params:
            return      # an old Diag is not what the server runs now: keep what is shown
        server = {k: float(v) for k, v in diag.params.items() if k in self._inputs}
        refused = []
        for name, (value, sent_s) in list(self.awaiting.items()):
            if name in server and same(server[name], value):
                del self.awaiting[name]
            elif diag.stamp_s > sent_s + CONFIRM_S:
                del self.awaiting[name]
                refused.append(f"{name}={value:g}")
        changed = {k: v for k, v in server.items() if k not in self.pending
                   and k not in self.awaiting and not same(self.applied.get(k, math.nan), v)}
        if refused:
            self._report(Sent(False, self.cmd.operator(self.cid),
                              f"the server did not apply {', '.join(refused)}"
                              + (f" ({status_message})" if status_message else ""), time.time()))
        if changed:
            self.applied.update(changed)
            self._show(self.applied, changed)
            if not self.pending:
                self.assessment = assess(self.applied)
                self.pole_md.content = self.assessment.markdown(applied=True)

    def _show(self, values: Mapping[str, float], names: Any = None) -> None:
        """Set widgets (programmatic sets run callbacks with client None: ignored)."""
        for t in TUNABLES:
            if names is not None and t.name not in names:
                continue
            handle, v = self._inputs[t.name], values[t.name]
            if t.kind == "choice":
                handle.value = CONTROLLERS[int(v)]
            elif t.kind == "bool":
                handle.value = bool(v)
            elif t.name in LOG_SLIDERS:
                handle.value = round(math.log10(v), 1)
            else:
                handle.value = v
        self.keq.value = round(k_eq(values["k1_n_per_m"], values["k2_n_per_m"]), 1)

    # --- callbacks ---------------------------------------------------------------------------
    @staticmethod
    def _to_value(t: Tunable, shown: Any) -> float:
        if t.kind == "choice":
            return float(CONTROLLERS.index(shown))
        if t.name in LOG_SLIDERS:
            return min(t.hi, max(t.lo, 10.0 ** float(shown)))
        return float(shown)

    def _view_only(self, client_id: int | None) -> bool:
        """A viewer's edit: put the widgets back and say why (True)."""
        if self.cmd.arbiter.may_command(client_id):
            return False
        self._show({**self.applied, **self.pending})
        self._report(Sent(False, self.cmd.operator(client_id),
                          "view only: take control to change parameters", time.time()))
        return True

    def _keq_changed(self, client_id: int | None) -> None:
        if client_id is None or self._view_only(client_id):
            return
        k = 2.0 * float(self.keq.value)
        self.pending.update(k1_n_per_m=k, k2_n_per_m=k)
        for name in ("k1_n_per_m", "k2_n_per_m"):
            self._inputs[name].value = k
        self._evaluate(client_id)

    def _changed(self, client_id: int | None, t: Tunable, shown: Any) -> None:
        if client_id is None or self._view_only(client_id):
            return
        self.pending[t.name] = self._to_value(t, shown)
        self._evaluate(client_id)

    def _evaluate(self, client_id: int) -> None:
        """Judge the pending change: invalid → never sent; otherwise predicted first (on the
        prediction thread, :meth:`_predicted`), sent when both the pole and the prediction
        are fine, else held for *Confirm and apply*."""
        with self._lock:
            self.assessment = a = assess({**self.applied, **self.pending})
            self.pole_md.content = a.markdown()
            if not a.valid:
                self.confirm.visible = False
                self._report(Sent(False, self.cmd.operator(client_id), f"not sent: {a.error}",
                                  0.0))
                return
            self.confirm.visible = not a.ok
            if not a.ok:
                self._report(Sent(False, self.cmd.operator(client_id),
                                  f"not sent: {a.verdict} setting needs confirmation", 0.0))
            self._sender = client_id
            self.predict_md.content = "_predicting Δ for this change …_"
            if self._predictor is None:
                self._predictor = Predictor(self._predicted)
            self._predictor.request(a.values)

    def _predicted(self, values: dict[str, float], prediction: DeltaPrediction) -> None:
        with self._lock:
            if not self.pending or values != self.assessment.values:
                return                 # sent, reverted or changed again meanwhile
            self.prediction = prediction
            self.predict_md.content = prediction.markdown()
            if self.assessment.ok and not prediction.near_limit:
                self._send(self._sender)
            elif self.assessment.ok:
                self.confirm.visible = True
                self._report(Sent(False, self.cmd.operator(self._sender), "not sent: the "
                                  "predicted Δ nears the arms' limit; needs confirmation", 0.0))

    def close(self) -> None:
        """Stop the prediction thread (the page closed)."""
        if self._predictor is not None:
            self._predictor.close()

    def _send(self, client_id: int | None) -> None:
        if not self.pending:
            return
        sent = self.cmd.params(client_id, self.pending)
        if sent.ok and self.server_state not in ("RUNNING", ""):
            sent = Sent(True, sent.operator, f"{sent.text} — the pair is {self.server_state}: "
                        "the server applies it now; its diagnostics confirm it",
                        sent.stamp_s)
        self._report(sent)
        if sent.ok:
            self.awaiting.update({k: (v, sent.stamp_s) for k, v in self.pending.items()})
            self.applied.update(self.pending)
            self.pending.clear()
            self.pole_md.content = self.assessment.markdown(applied=True)

    def _confirm(self, client_id: int | None) -> None:
        with self._lock:
            a = assess({**self.applied, **self.pending})
            if a.valid:
                self.assessment = a
                self.confirm.visible = False
                self._send(client_id)

    def _revert(self) -> None:
        with self._lock:
            self.pending.clear()
            self.confirm.visible = False
            self._show(self.applied)
            self.assessment = assess(self.applied)
            self.pole_md.content = self.assessment.markdown(applied=True)


def mass_markdown(diag: schemas.Diag) -> str:
    """The carried mass m0, set and estimated side by side, and which one the model uses."""
    set_kg = diag.params.get("m0_kg")
    est = "—" if diag.mass_est_kg is None else f"{diag.mass_est_kg:.2f} kg"
    uses = "the estimate" if diag.params.get("m0_from_estimate", 1.0) else "the set m0"
    set_text = "—" if set_kg is None else f"{set_kg:.2f} kg"
    return f"**m0:** set {set_text} · estimated (eq. 29) {est} · the model uses **{uses}**"
