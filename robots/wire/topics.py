"""The pair's Zenoh key layout, once: ``tandem/<pair>/<topic>`` per message kind.

:data:`TOPICS` maps each message kind to its key under the pair's prefix; :func:`key` builds
a key and :func:`parse` reads one back (the recorder and the replay use it), so the layout is
written in one place.
"""

from __future__ import annotations

import re

PAIR_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
ROBOTS = (1, 2)

# kind → key under tandem/<pair>/ ({robot} is 1 or 2)
TOPICS: dict[str, str] = {
    "state": "robot/{robot}/state",     # robot side → server, latest-wins
    "cmd": "robot/{robot}/cmd",         # server → robot side, never dropped silently
    "status": "server/status",
    "diag": "server/diag",              # the controller's per-tick diagnostics
    "params": "server/params",          # operator → server
    "goal": "server/goal",              # operator → server
    "estop": "server/estop",            # anyone → server and both robot sides
    "simctl": "sim/ctl",                # disturbance injection and reset, simulator only
    "world": "server/world",            # server → console, simulator: the world in use
    "world_edit": "server/world_edit",  # console (control holder) → server: an edited world
    "path": "server/path",              # server → console: the global path followed
}
ROBOT_KINDS = frozenset(k for k, t in TOPICS.items() if "{robot}" in t)
_BY_TEMPLATE = {t: k for k, t in TOPICS.items()}


def check_pair(pair: str) -> str:
    """``pair`` itself, or ValueError when it is not a valid pair name."""
    if not PAIR_RE.match(pair):
        raise ValueError(f"pair name {pair!r} must match {PAIR_RE.pattern}")
    return pair


def relative(kind: str, robot: int | None = None) -> str:
    """The key of ``kind`` under ``tandem/<pair>/`` (``robot`` for the per-robot kinds)."""
    template = TOPICS.get(kind)
    if template is None:
        raise ValueError(f"unknown message kind {kind!r}; known: {', '.join(TOPICS)}")
    if kind in ROBOT_KINDS:
        if robot not in ROBOTS:
            raise ValueError(f"robot must be 1 or 2, not {robot!r}")
        return template.format(robot=robot)
    return template


def key(pair: str, kind: str, robot: int | None = None) -> str:
    """The key of ``kind`` in ``pair`` (``robot`` for the per-robot kinds); ValueError else."""
    return f"tandem/{check_pair(pair)}/{relative(kind, robot)}"


def parse(pair: str, key_expr: str) -> tuple[str, int | None] | None:
    """``(kind, robot)`` of a key under ``tandem/<pair>/`` (robot None for pair-wide kinds),
    or None when it is not one of the pair's message topics."""
    prefix = f"tandem/{pair}/"
    if not key_expr.startswith(prefix):
        return None
    parts = key_expr[len(prefix):].split("/")
    robot = None
    if len(parts) == 3 and parts[0] == "robot" and parts[1] in ("1", "2"):
        robot = int(parts[1])
        parts[1] = "{robot}"
    kind = _BY_TEMPLATE.get("/".join(parts))
    return None if kind is None else (kind, robot)


def alive_key(pair: str, role: str) -> str:
    """``tandem/<pair>/alive/<role>``: one liveliness token per process."""
    if not PAIR_RE.match(role):
        raise ValueError(f"role {role!r} must match {PAIR_RE.pattern}")
    return f"tandem/{check_pair(pair)}/alive/{role}"


def state_key(pair: str, robot: int) -> str:
    return key(pair, "state", robot)


def cmd_key(pair: str, robot: int) -> str:
    return key(pair, "cmd", robot)


def status_key(pair: str) -> str:
    return key(pair, "status")


def diag_key(pair: str) -> str:
    return key(pair, "diag")


def simctl_key(pair: str) -> str:
    return key(pair, "simctl")


def params_key(pair: str) -> str:
    return key(pair, "params")


def goal_key(pair: str) -> str:
    return key(pair, "goal")


def estop_key(pair: str) -> str:
    return key(pair, "estop")


def world_key(pair: str) -> str:
    return key(pair, "world")


def world_edit_key(pair: str) -> str:
    return key(pair, "world_edit")


def path_key(pair: str) -> str:
    return key(pair, "path")
