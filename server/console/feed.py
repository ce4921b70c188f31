"""The console's inputs: latest-wins subscriptions to the pair's state stream and a short history.

The console is a client of the state stream. :class:`Feed` subscribes to both robots' state, the
server status and the controller diagnostics; each Zenoh callback only stores the message (and,
for diagnostics, appends one row to :class:`History`), so the stream never waits on drawing.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from robots.wire import mailboxes, schemas, topics
from server.net import transport

HISTORY_S = 10.0                 # plotted window, s
HISTORY_ROWS = 1200              # ring-buffer length (20 s at 60 Hz)
DEFAULT_REL_DISP_BOUNDS_M = (-0.05, 0.05)

# one column per plotted quantity (t_s first). ZMPs are in cm relative to the robot's CoM
# reference (eq. 2: z = x_c − (h/g) ẍ_c): the pair's frame, so sway and error read after metres
# of walking; Δ in cm; times in ms.
COLUMNS = ("t_s",
           "zmp1_x", "zmp1_ref_x", "zmp1_y", "zmp1_ref_y",
           "zmp2_x", "zmp2_ref_x", "zmp2_y", "zmp2_ref_y",
           "rel_disp", "rel_disp_measured", "rel_disp_lo", "rel_disp_hi",
           "force1", "force2", "solve_ms", "tick_ms",
           "estimation_ms", "plan_ms", "mpc_ms", "compliance_ms")
STAGES = ("estimation", "plan", "mpc", "compliance")      # Diag.stage_s keys
CM_PER_M = 100.0


@dataclass(frozen=True)
class Received:
    """A message and its age (s) when the snapshot was taken."""
    msg: Any
    age_s: float


@dataclass(frozen=True)
class Snapshot:
    """What the console knows right now (any part may be None before its first message)."""
    states: dict[int, Received | None]
    status: Received | None
    diag: Received | None


def _row(d: schemas.Diag) -> tuple[float, ...]:
    out: list[float] = [d.t_s]
    by_robot = {r.robot: r for r in d.robots}
    for rid in (1, 2):
        r = by_robot.get(rid)
        if r is None:
            out += [math.nan] * 4
            continue
        zmp = r.zmp_measured_m if r.zmp_measured_m is not None else r.zmp_model_m
        cx, cy = r.com_ref_m
        out += [CM_PER_M * (zmp[0] - cx), CM_PER_M * (r.zmp_ref_m[0] - cx),
                CM_PER_M * (zmp[1] - cy), CM_PER_M * (r.zmp_ref_m[1] - cy)]
    lo, hi = d.rel_disp_bounds_m or (d.params.get("rel_disp_min_m", DEFAULT_REL_DISP_BOUNDS_M[0]),
                                     d.params.get("rel_disp_max_m", DEFAULT_REL_DISP_BOUNDS_M[1]))
    measured = math.nan if d.rel_disp_measured_m is None else d.rel_disp_measured_m
    out += [CM_PER_M * v for v in (d.rel_disp_m, measured, lo, hi)]
    out += [by_robot[rid].interaction_force_n if rid in by_robot else math.nan for rid in (1, 2)]
    out += [d.solver_time_s * 1e3, d.tick_s * 1e3]
    out += [d.stage_s[k] * 1e3 if k in d.stage_s else math.nan for k in STAGES]
    return tuple(out)


class History:
    """Thread-safe ring buffer of per-tick plot rows (columns :data:`COLUMNS`), held in one
    preallocated array (a window is a copy of a slice, not a list of tuples turned into one)."""

    def __init__(self, maxlen: int = HISTORY_ROWS) -> None:
        self._lock = threading.Lock()
        self._buf = np.full((maxlen, len(COLUMNS)), np.nan)
        self._n = 0                  # rows held
        self._next = 0               # where the next row goes
        self.version = 0

    def append(self, diag: schemas.Diag) -> None:
        """One row per controller tick (a Diag without robots, from a server that is not
        running, adds none: the traces stop where the controller stopped)."""
        if not diag.robots:
            return
        row = _row(diag)
        size = len(self._buf)
        with self._lock:
            if self._n and row[0] < self._buf[(self._next - 1) % size, 0]:
                self._n = 0                  # controller restarted: start a new trace
            self._buf[self._next] = row
            self._next = (self._next + 1) % size
            self._n = min(self._n + 1, size)
            self.version += 1

    def window(self, seconds: float = HISTORY_S) -> dict[str, np.ndarray]:
        """Columns of the rows within ``seconds`` of the newest one (empty arrays if none)."""
        with self._lock:
            if not self._n:
                return {c: np.zeros(0) for c in COLUMNS}
            idx = (self._next - self._n + np.arange(self._n)) % len(self._buf)
            arr = self._buf[idx]
        arr = arr[arr[:, 0] >= arr[-1, 0] - seconds]
        return {c: arr[:, i] for i, c in enumerate(COLUMNS)}


class Feed:
    """Subscriptions of one console to pair ``pair`` on ``node`` (call once per node)."""

    def __init__(self, node: transport.Node, pair: str) -> None:
        self.node = node
        self.pair = pair
        self.states = {r: node.latest(topics.state_key(pair, r), "state", expect_robot=r)
                       for r in (1, 2)}
        self.status = node.latest(topics.status_key(pair), "status")
        self.diag = mailboxes.Latest()
        self.history = History()
        node.subscribe(topics.diag_key(pair), "diag", self._on_diag)

    def _on_diag(self, msg: schemas.Diag) -> None:
        self.diag.put(msg)
        self.history.append(msg)

    @staticmethod
    def _received(box: mailboxes.Latest, now: float) -> Received | None:
        item = box.get()
        return None if item is None else Received(item[0], now - item[1])

    def snapshot(self) -> Snapshot:
        now = time.monotonic()
        return Snapshot(states={r: self._received(b, now) for r, b in self.states.items()},
                        status=self._received(self.status, now),
                        diag=self._received(self.diag, now))
