"""The live loop's states (:class:`ServerState`, the transitions in :mod:`server.live.loop`)
and what a stopped pair answers a goal."""

from __future__ import annotations

import enum

__all__ = ["STOPPED_STATES", "ServerState", "refusal"]


class ServerState(enum.StrEnum):
    """The loop's states (:mod:`server.live.loop`); RESUMING is published as STARTING."""

    STARTING = "STARTING"
    RESUMING = "RESUMING"
    RUNNING = "RUNNING"
    HALTED = "HALTED"
    ESTOP = "ESTOP"

    @property
    def published(self) -> str:
        """The state as ``ServerStatus.state`` names it."""
        return ServerState.STARTING.value if self is ServerState.RESUMING else self.value


STOPPED_STATES = (ServerState.ESTOP, ServerState.HALTED)   # left by an operator's release only


def refusal(state: ServerState) -> str:
    """Why a goal is refused in ``state`` (one of STOPPED_STATES) and what to do instead."""
    what = "the e-stop is latched" if state is ServerState.ESTOP else "the pair is halted"
    return f"{what}; release it (Release E-STOP / resume), then command again"
