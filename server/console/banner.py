"""What state the pair is in, said loudly: the banner at the top of every console page.

:func:`pair_condition` reduces a :class:`~server.console.feed.Snapshot` (and the set of live
Zenoh roles) to one :class:`Condition`: its level, a headline, the reason the server gives and
the operator's next action. No GUI, no I/O: the panels only render it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from server.console.feed import Snapshot
from server.console.watch import Concern

STATUS_LOST_S = 1.0      # no server status for this long: the server (or its link) is lost
LEVEL_COLOURS = {"ok": "#2b8a3e", "info": "#1864ab", "warn": "#e67700", "stop": "#c92a2a"}


@dataclass(frozen=True)
class Condition:
    """One reading of the pair. ``stopped``: something is halted or e-stopped, so *Release
    E-STOP / resume* has something to do; ``latched``: an e-stop is latched (server or a robot
    side)."""
    level: str                  # ok | info | warn | stop
    headline: str
    reason: str = ""
    action: str = ""
    stopped: bool = False
    latched: bool = False
    state: str = ""             # the server's state name ("" when unknown)


def pair_condition(snap: Snapshot, alive: set[str], server_role: str = "server",
                   concerns: Sequence[Concern] = ()) -> Condition:
    """The pair's condition now: lost server, e-stop, a robot down, halt, starting, running
    with ``concerns`` (:class:`~server.console.watch.PairWatch`: amber), or running fine."""
    st = snap.status
    robots = [r.msg for r in snap.states.values() if r is not None]
    robot_latched = any(m.estop for m in robots)
    if st is None:
        return Condition("warn", "WAITING FOR THE SERVER", "no server status received yet",
                         "start it (<code>make run</code> or <code>tandem serve</code>)",
                         latched=robot_latched)
    s = st.msg
    if st.age_s > STATUS_LOST_S or (alive and server_role not in alive):
        why = (f"its Zenoh session is gone (last status {st.age_s:.1f} s ago)"
               if server_role not in alive else f"no status for {st.age_s:.1f} s")
        return Condition("stop", "SERVER STOPPED OR UNREACHABLE", why,
                         "restart <code>tandem serve</code> (<code>make run</code>); the robot "
                         "sides stop on their own when commands stop (100 ms deadline)",
                         latched=robot_latched, state=s.state)
    if s.state == "ESTOP":
        return Condition("stop", "E-STOP LATCHED", s.message,
                         "make the robots safe, then <i>Release E-STOP / resume</i> (needs control)"
                         ", then press <i>Forward</i>", stopped=True, latched=True, state=s.state)
    fallen = [m for m in sorted(robots, key=lambda m: m.robot) if m.fallen]
    if fallen:
        who = " AND ".join(f"ROBOT {m.robot}" for m in fallen)
        reason = s.message if s.state == "HALTED" else "; ".join(
            f"robot {m.robot} fell" + (f" ({m.stop_reason})" if m.stop_reason else "")
            for m in fallen)
        return Condition("stop", ("HALTED: " if s.state == "HALTED" else "") + f"{who} FELL",
                         reason, "stand it up (simulator: <i>Reset simulation</i>); its robot "
                         "side re-arms once it is upright on its feet for a second; then "
                         "<i>Release E-STOP / resume</i> (needs control), then press "
                         "<i>Forward</i>", stopped=True, latched=robot_latched, state=s.state)
    if s.state == "HALTED":
        return Condition("stop", "HALTED", s.message,
                         "fix the cause, then <i>Release E-STOP / resume</i> (needs control), "
                         "then press <i>Forward</i>", stopped=True, latched=robot_latched,
                         state=s.state)
    if robot_latched:
        return Condition("stop", "E-STOP LATCHED ON A ROBOT SIDE", s.message,
                         "<i>Release E-STOP / resume</i> (needs control)", stopped=True,
                         latched=True, state=s.state)
    if s.state == "STARTING":
        return Condition("info", "STARTING", s.message, "wait for both robots to stand",
                         state=s.state)
    if concerns:
        return Condition("warn", "RUNNING — CHECK THE PAIR",
                         "; ".join(c.reason for c in concerns),
                         "; ".join(dict.fromkeys(c.action for c in concerns)), state=s.state)
    return Condition("ok", "RUNNING", "" if s.message == "running" else s.message,
                     state=s.state)


def startup_condition(waiting: Sequence[str], cause: str = "") -> Condition:
    """The banner while the console's Zenoh node still waits at start-up: ``waiting`` is
    what it has not heard from ("the router", "the server", "robot 1 state", …) and ``cause``
    the likely reason, both from its :class:`~server.app.process.StartupWatch`
    (``waiting()``, ``last_cause``)."""
    return Condition("warn", f"WAITING FOR {', '.join(waiting).upper()}",
                     cause or "nothing heard yet",
                     "fix the cause named here; the console connects by itself once it hears "
                     "from them" if cause else "wait, or start what is missing")


def motion_refusal(c: Condition) -> str:
    """Why no goal may be sent in condition ``c`` ('' when one may): while anything is
    stopped, releasing it must not restart motion, so the pair takes motion only after."""
    if not c.stopped:
        return ""
    what = "an e-stop is latched" if c.latched else "the pair is halted"
    return f"{what}; release it (Release E-STOP / resume), then command again"


def banner_markdown(c: Condition, hint: str = "") -> str:
    """The banner's markdown (rendered HTML: a coloured box); ``hint`` replaces the action of a
    running pair (e.g. "press Forward" after a resume)."""
    action = c.action or hint
    colour = LEVEL_COLOURS[c.level]
    parts = [f"<b>{c.headline}</b>"]
    if c.reason:
        parts.append(f"<br/>Reason: {_escape(c.reason)}")
    if action:
        parts.append(f"<br/><b>Next:</b> {action}")
    return (f'<div style="background:{colour};color:white;padding:6px 10px;'
            f'border-radius:4px;font-size:0.95em">{"".join(parts)}</div>')


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
