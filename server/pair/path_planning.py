"""The global planner's own process for the live server (``server.pair.path_following``): one
worker process at a lower priority than the 60 Hz loop; the newest request waits for the
running one and replaces any other waiting one; results are picked up by the tick
(:meth:`Worker.take`), which never waits on a search.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable

from controller.global_planner import GlobalPlannerParams
from controller.obstacles import Pose
from controller.world import World

log = logging.getLogger("tandem.server")


@dataclass(frozen=True)
class PlanRequest:
    """One planning job: from ``start`` to ``goal`` (object centre, m, m, rad) in ``world``."""

    seq: int
    world: World
    start: Pose
    goal: Pose
    why: str
    revision: int = 0              # which of the follower's worlds it is planned in


def _plan_job(plan: Callable[..., Any], job: PlanRequest, params: GlobalPlannerParams,
              budget_s: float) -> Any:
    """One planning job in the planning process; an exception comes back as the result."""
    try:
        return plan(job.world, job.start, job.goal, params, time_budget_s=budget_s)
    except Exception as exc:   # noqa: BLE001 - a failed plan is a "no path", never a dead worker
        return exc


PLANNER_NICE = 10            # the planning process's priority (the server's loop runs at −10)


def _lower_priority(pid: int = 0) -> None:
    """The planning process (``pid``; 0: this one) yields the CPU to the 60 Hz loop (it
    inherits the server's raised priority otherwise)."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, PLANNER_NICE)
    except OSError:            # not permitted here: plan at the inherited priority
        pass


def _ready() -> bool:
    """The planning process's warm-up job (its imports done before the first goal)."""
    return True


class Worker:
    """The planning process (one; the newest request waits for the running one and replaces
    any other waiting): the search runs in its own interpreter, so it never holds the
    tick's; results are picked up by the tick (:meth:`take`)."""

    def __init__(self, plan: Callable[..., Any], budget_s: float,
                 params: GlobalPlannerParams) -> None:
        self.plan, self.budget_s, self.params = plan, budget_s, params
        self._cond = threading.Condition()
        self._pool: ProcessPoolExecutor | None = None
        self._running: PlanRequest | None = None
        self._queued: PlanRequest | None = None
        self._result: tuple[PlanRequest, Any] | None = None
        self._closed = False

    def start(self) -> None:
        """Start the planning process now (its start-up is a second or two of imports)."""
        with self._cond:
            if self._pool is None and not self._closed:
                before = {p.pid for p in multiprocessing.active_children()}
                self._pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_lower_priority)
                self._pool.submit(_ready)           # the process starts here …
                for child in multiprocessing.active_children():
                    if child.pid not in before:     # … and imports at nice 10 from the start
                        _lower_priority(child.pid)

    def submit(self, job: PlanRequest) -> None:
        self.start()
        with self._cond:
            if self._running is None:
                self._launch(job)
            else:
                self._queued = job

    def _launch(self, job: PlanRequest) -> None:      # with the lock held
        self._running = job
        fut = self._pool.submit(_plan_job, self.plan, job, self.params, self.budget_s)
        fut.add_done_callback(lambda f, job=job: self._done(job, f))

    def _done(self, job: PlanRequest, fut: Future) -> None:
        try:
            result = fut.result()
        except Exception as exc:   # noqa: BLE001 - the process died: report, as no path
            log.exception("global planning failed")
            result = exc
        with self._cond:
            self._result, self._running = (job, result), None
            if self._queued is not None and not self._closed:
                job, self._queued = self._queued, None
                self._launch(job)
            self._cond.notify_all()

    def take(self) -> tuple[PlanRequest, Any] | None:
        with self._cond:
            out, self._result = self._result, None
            return out

    def peek(self) -> tuple[PlanRequest, Any] | None:
        with self._cond:
            return self._result

    def wait_idle(self, timeout_s: float) -> bool:
        """Wait until no job is queued or running (the in-process runs, not the live tick)."""
        end = time.monotonic() + timeout_s
        with self._cond:
            while (self._running is not None or self._queued is not None) \
                    and time.monotonic() < end:
                self._cond.wait(timeout=max(0.0, end - time.monotonic()))
            return self._running is None and self._queued is None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
