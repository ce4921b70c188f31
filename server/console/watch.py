"""What makes a running pair not fine, watched over time: the concerns the banner turns amber
for (issue 24: green only when the FSM is nominal and |Δ| is inside half the arms' range).

:class:`PairWatch` reads each snapshot's Diag and keeps only what needs time: since when the
FSM has been away from nominal, and when the slip count last rose. A concern holds while its
cause does and clears by itself when it no longer holds.
"""

from __future__ import annotations

from dataclasses import dataclass

from server.console.feed import Snapshot
from server.console.plots import FSM_NAMES

FSM_AWAY_S = 2.0              # an FSM state other than nominal for longer than this
SLIPS_RECENT_S = 5.0          # slips detected within this window are "rising"
ARMS_AT_LIMIT = {3: "close", 5: "far"}          # FSM states 3 and 5 (§7)
DEFAULT_ARM_RANGE_M = (-0.02, 0.02)             # SyncParams' ε2, ε4 when the Diag has none


@dataclass(frozen=True)
class Concern:
    """One reason a running pair is not fine, and what the operator can do about it."""

    reason: str
    action: str


class PairWatch:
    """Concerns from successive snapshots (call :meth:`concerns` at the banner's rate)."""

    def __init__(self) -> None:
        self._away_since: float | None = None
        self._slips: int | None = None
        self._slip_at = -1e9

    def concerns(self, snap: Snapshot, now_s: float) -> list[Concern]:
        """The concerns now (``now_s``: monotonic s): the server's warning (a refused
        setting), then what the Diag shows; [] when the pair is fine."""
        out: list[Concern] = []
        warning = "" if snap.status is None else snap.status.msg.warning
        if warning:
            out.append(Concern(warning, "check the value against its range in <i>Tuning</i>"))
        d = None if snap.diag is None else snap.diag.msg
        if d is None or not d.robots:
            self._away_since = None
            return out
        fsm = d.fsm_state
        if fsm in (0, 1):
            self._away_since = None
        elif self._away_since is None:
            self._away_since = now_s
        if fsm in ARMS_AT_LIMIT:
            out.append(Concern(f"FSM {FSM_NAMES[fsm]}: the arms are at their limit",
                               "press <i>Stop</i> and let the FSM bring Δ back; if it stays, "
                               "<i>E-STOP</i>"))
        elif self._away_since is not None and now_s - self._away_since > FSM_AWAY_S:
            out.append(Concern(f"FSM {FSM_NAMES.get(fsm, fsm)} for "
                               f"{now_s - self._away_since:.0f} s",
                               "press <i>Stop</i> and let the pair settle"))
        if self._slips is not None and d.slips_detected > self._slips:
            self._slip_at = now_s
        self._slips = d.slips_detected
        if now_s - self._slip_at <= SLIPS_RECENT_S:
            out.append(Concern(f"slips detected rising ({d.slips_detected})",
                               "check the feet and the floor; a slip the observer could not "
                               "absorb shows as Δ"))
        if d.goal_missed_by is not None:
            err_m, err_rad = d.goal_missed_by
            out.append(Concern(f"goal missed by {1e3 * err_m:.0f} mm, {1e3 * err_rad:.0f} mrad "
                               "after its corrections",
                               "give the goal again (or a relative one) to walk the rest"))
        rel = d.rel_disp_measured_m if d.rel_disp_measured_m is not None else d.rel_disp_m
        lo, hi = (d.params.get("fsm_eps2_m", DEFAULT_ARM_RANGE_M[0]),
                  d.params.get("fsm_eps4_m", DEFAULT_ARM_RANGE_M[1]))
        if rel is not None and not 0.5 * lo <= rel <= 0.5 * hi and fsm not in ARMS_AT_LIMIT:
            out.append(Concern(f"Δ {100 * rel:+.1f} cm, beyond half the arms' range "
                               f"({50 * lo:+.1f} … {50 * hi:+.1f} cm)",
                               "press <i>Stop</i> and watch Δ settle"))
        return out
