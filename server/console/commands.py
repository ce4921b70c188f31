"""Operator commands: who holds control, and the messages a click turns into.

:class:`ControlArbiter` makes control explicit: at most one browser client holds it, any client
can take it over (everyone sees who holds it), and commands from the others are refused here
(their buttons are disabled too, but a disabled button is not a security boundary). E-STOP is
the exception: every client may engage it.

:class:`Commander` builds and publishes Goal / Params / EStop / SimControl messages with a
per-console sequence number and the operator id ``<console role>.c<client id>`` (the tab id), or
``<name>:<tab id>`` once the operator has set a readable name (:meth:`Commander.set_name`); it
validates
first (:func:`robots.wire.schemas.encode` inside :meth:`transport.Node.publish`) and never raises
into a GUI callback: it returns a :class:`Sent` saying what happened.
"""

from __future__ import annotations

import collections
import itertools
import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from controller import planner as lp
from robots.wire import schemas, topics
from server.net import transport
from server.pair import tuning

log = logging.getLogger("tandem.console")

MAX_SPEED_M_S = 0.2          # sanity bounds of a velocity command (the planner clips below)
MAX_TURN_RAD_S = 1.0
MAX_NAME_CHARS = 32


@dataclass(frozen=True)
class Sent:
    """Outcome of one command: ``ok``, the operator, a one-line description or the reason."""
    ok: bool
    operator: str
    text: str
    stamp_s: float


class ControlArbiter:
    """At most one client id holds control; ``on_change(holder, previous)`` runs after each
    change."""

    def __init__(self, on_change: Callable[[int | None, int | None], None] | None = None
                 ) -> None:
        self._lock = threading.Lock()
        self._holder: int | None = None
        self._on_change = on_change

    @property
    def holder(self) -> int | None:
        with self._lock:
            return self._holder

    def _set(self, holder: int | None) -> None:
        with self._lock:
            previous = self._holder
            self._holder = holder
        if holder != previous and self._on_change is not None:
            self._on_change(holder, previous)

    def take(self, client_id: int) -> None:
        """``client_id`` takes control (from whoever held it)."""
        self._set(client_id)

    def release(self, client_id: int) -> None:
        """Give control up (only the holder can)."""
        if self.holder == client_id:
            self._set(None)

    def may_command(self, client_id: int | None) -> bool:
        return client_id is not None and client_id == self.holder

    def announce(self) -> None:
        """Run ``on_change(holder, None)`` without a change (e.g. an operator renamed)."""
        if self._on_change is not None:
            self._on_change(self.holder, None)


class Commander:
    """Publishes operator messages for pair ``node.pair``; keeps the last few for the page."""

    def __init__(self, node: transport.Node, role: str, arbiter: ControlArbiter) -> None:
        self.node = node
        self.role = role
        self.arbiter = arbiter
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self.log: collections.deque[Sent] = collections.deque(maxlen=8)
        self._names: dict[int, str] = {}
        # why the pair takes no motion now ('' when it does), set by the console from the
        # banner's condition: a goal is refused here with that reason (and by the server)
        self.motion_refused = ""

    def tab_id(self, client_id: int) -> str:
        return f"{self.role}.c{client_id}"

    def operator(self, client_id: int | None) -> str:
        """Operator id of a browser client (``None``: this process itself): its readable name
        and tab id (``Alice:console-1a2b.c3``), or the tab id alone."""
        if client_id is None:
            return self.role
        name = self._names.get(client_id)
        return f"{name}:{self.tab_id(client_id)}" if name else self.tab_id(client_id)

    def set_name(self, client_id: int, name: str) -> str:
        """Give client ``client_id`` a readable name (what the wire's operator ids allow:
        letters, digits, ``_ . -``, spaces become ``_``; at most MAX_NAME_CHARS; '' or its tab
        id: none); returns its operator id."""
        clean = "".join(c if c.isascii() and (c.isalnum() or c in "_.-") else "_"
                        for c in str(name).strip())[:MAX_NAME_CHARS].strip("_")
        if clean and clean != self.tab_id(client_id):
            self._names[client_id] = clean
        else:
            self._names.pop(client_id, None)
        return self.operator(client_id)

    def forget(self, client_id: int) -> None:
        self._names.pop(client_id, None)

    def _publish(self, client_id: int | None, key: str, build: Callable[..., object],
                 text: str, *, needs_control: bool = True, motion: bool = False) -> Sent:
        op = self.operator(client_id)
        now = time.time()
        if needs_control and not self.arbiter.may_command(client_id):
            sent = Sent(False, op, f"refused ({text}): {op} does not hold control", now)
        elif motion and self.motion_refused:
            sent = Sent(False, op, f"refused ({text}): {self.motion_refused}", now)
        else:
            try:
                with self._lock:
                    seq = next(self._seq)
                self.node.publish(key, build(seq=seq, stamp_s=now, operator=op))
                sent = Sent(True, op, text, now)
            except schemas.MessageRejected as exc:
                sent = Sent(False, op, f"not sent ({text}): {exc.reason}", now)
            except Exception as exc:          # noqa: BLE001 - a GUI callback must not die
                log.exception("publishing %s failed", text)
                sent = Sent(False, op, f"not sent ({text}): {exc}", now)
        self.log.append(sent)
        (log.info if sent.ok else log.warning)("%s: %s", op, sent.text)
        return sent

    # --- the messages ----------------------------------------------------------------------
    def velocity(self, client_id: int | None, vx: float, vy: float, wz: float) -> Sent:
        vx = max(-MAX_SPEED_M_S, min(MAX_SPEED_M_S, vx))
        vy = max(-MAX_SPEED_M_S, min(MAX_SPEED_M_S, vy))
        wz = max(-MAX_TURN_RAD_S, min(MAX_TURN_RAD_S, wz))
        return self._publish(client_id, topics.goal_key(self.node.pair),
                             lambda **kw: schemas.Goal(velocity=(vx, vy, wz), **kw),
                             f"velocity ({vx:+.3f} m/s, {vy:+.3f} m/s, {wz:+.2f} rad/s)",
                             motion=True)

    def pose(self, client_id: int | None, x: float, y: float, yaw: float) -> Sent:
        yaw = math.remainder(yaw, 2 * math.pi)
        return self._publish(client_id, topics.goal_key(self.node.pair),
                             lambda **kw: schemas.Goal(pose=(x, y, yaw), **kw),
                             f"goal pose ({x:+.2f} m, {y:+.2f} m, {math.degrees(yaw):+.0f}°)",
                             motion=True)

    def params(self, client_id: int | None, values: Mapping[str, float]) -> Sent:
        bad = validate_values(values)
        if bad:
            sent = Sent(False, self.operator(client_id), f"not sent: {bad}", time.time())
            self.log.append(sent)
            return sent
        vals = {k: float(v) for k, v in values.items()}
        text = "params " + ", ".join(f"{k}={v:g}" for k, v in sorted(vals.items()))
        return self._publish(client_id, topics.params_key(self.node.pair),
                             lambda **kw: schemas.Params(values=vals, **kw), text)

    def estop(self, client_id: int | None, engage: bool) -> Sent:
        """Engage is allowed for every client; release needs control."""
        return self._publish(client_id, topics.estop_key(self.node.pair),
                             lambda **kw: schemas.EStop(engage=engage, reason="console", **kw),
                             "E-STOP engage" if engage else "E-STOP release",
                             needs_control=not engage)

    def sim(self, client_id: int | None, action: str, robot: int = 0, value: float = 0.0,
            direction: str = "along") -> Sent:
        """A :class:`~robots.wire.schemas.SimControl` (a slip ``direction``: along or across
        the pair's axis)."""
        return self._publish(client_id, topics.simctl_key(self.node.pair),
                             lambda **kw: schemas.SimControl(action=action, robot=robot,
                                                             value=value, direction=direction,
                                                             **kw),
                             f"sim {action} robot {robot} value {value:g}"
                             + (f" {direction}" if action == "slip" else ""))


def planner_speed_limits(params: lp.PlannerParams) -> tuple[float, float, float]:
    """The fastest velocity the planner plans, each axis alone (vx m/s, vy m/s, wz rad/s): what
    it reports planning (``LocalPlan.planned_velocity``) for a command beyond its step limits;
    faster commands are clipped to it (``Diag.command_clipped``), combined ones scaled."""
    out = []
    for axis, far in enumerate((MAX_SPEED_M_S, MAX_SPEED_M_S, MAX_TURN_RAD_S)):
        v = [0.0, 0.0, 0.0]
        v[axis] = far
        plan = lp.replan(lp.initial_plan(params, (0.0, 0.0, 0.0)), 0.0,
                         lp.VelocityCommand(*v), params)
        out.append(abs(float(plan.planned_velocity[axis])))
    return out[0], out[1], out[2]


def validate_values(values: Mapping[str, float]) -> str:
    """'' if every name is a tunable and every value finite, in range and integral where it
    must be (:func:`server.pair.tuning.problem`); else the first problem."""
    for name, value in values.items():
        bad = tuning.problem(name, value)
        if bad:
            return bad
    return ""
