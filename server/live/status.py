"""The loop's ServerStatus message: its state, its clock, each robot link and what it refused,
published every tick (the Diag beside it is :mod:`server.live.diagnostics`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from robots.wire import schemas
from server.live.links import LinkView
from server.live.rate import LoopStats
from server.live.states import ServerState

MAX_REJECT_CODES = 64        # ServerStatus.rejected holds at most this many codes


def server_status(seq: int, stamp_s: float, state: ServerState, stats: LoopStats,
                  views: Sequence[LinkView], rejected: Mapping[str, int], fsm_state: int,
                  fallbacks: list[str], message: str, warning: str) -> schemas.ServerStatus:
    """One ServerStatus from the loop's state and its robot links.

    Args:
        seq: the message's sequence number.
        stamp_s: its stamp (s since the epoch).
        state: the loop's state (RESUMING is published as STARTING).
        stats: the loop clock's period, jitter and p99 tick time (s) and overruns.
        views: each robot link as the loop sees it (robot 1, robot 2).
        rejected: the messages the node rejected, counted by code (the first 64 go out).
        fsm_state: the synchronization FSM's state (Fig. 7) of this tick, 0 without one.
        fallbacks: the MPC's latest fallbacks, newest first.
        message: the state's reason, or a fresh event.
        warning: a fresh refused setting or failed rebuild, or "".

    Returns:
        The message, ready for the outbox.
    """
    return schemas.ServerStatus(
        seq=seq, stamp_s=stamp_s,
        state=state.published,
        period_s=stats.period_s, jitter_s=stats.jitter_s, overruns=stats.overruns,
        tick_p99_s=stats.tick_p99_s,
        links=[schemas.LinkInfo(robot=v.robot, alive=v.alive,
                                state_age_s=min(v.state_age_s, 1e6),
                                last_seq=v.state.seq if v.state else -1,
                                safety=v.state.safety if v.state else None) for v in views],
        rejected=dict(list(rejected.items())[:MAX_REJECT_CODES]),
        fsm_state=fsm_state, fallbacks=fallbacks, message=message, warning=warning)
