"""The sampled ZMP reference a tick's MPC previews (eq. 15's Y^ref), kept across ticks.

Re-planning every tick mostly reproduces the same steps: the horizon is re-sampled only when
the planned steps change or the cached span runs out. A step leaving the plan once landed
(:func:`~controller.planner.replan`) changes nothing from then on: the samples are kept. New
steps of a receding walk are sampled from the landing they follow
(:func:`~controller.planner_refs.extend_zmp_reference`) on a worker thread, between ticks:
until the horizon reaches that landing the old samples are the same, and a tick that needs the
new ones before the worker made them makes them itself, so the outputs never depend on the
worker's timing.
"""

from __future__ import annotations

import concurrent.futures
import functools
import threading
from dataclasses import dataclass
from typing import Callable

from controller import planner as lp
from controller import planner_refs as refs
from controller.footsteps import ReferenceTrack

REUSE_TICKS = 240    # a sampled reference serves this many ticks (steps: 36) while it holds


@dataclass(frozen=True)
class _Sampled:
    """A plan's sampled reference: ``track`` sampled at t0_s + k·period; ``phases()`` its
    support phases (made on first call); ``key`` the plan it was made for (compared by value),
    ``made_of`` the very objects that key was made from (compared by identity, cheaply)."""

    key: tuple
    t0_s: float
    phases: Callable[[], tuple]
    track: ReferenceTrack
    made_of: tuple


def _plan_key(plan: lp.LocalPlan, constrain_zmp: bool, n: int) -> tuple:
    return (plan.start, plan.start_zmp_m.tobytes(), plan.steps, constrain_zmp, n)


def _same_objects(a: tuple, b: tuple) -> bool:
    """Whether the 5-tuples hold the very same objects, item by item (no array comparison)."""
    return a[0] is b[0] and a[1] is b[1] and a[2] is b[2] and a[3] is b[3] and a[4] == b[4]


def _only_landed_steps_left(old: tuple, new: tuple) -> bool:
    """Whether the plan keyed ``new`` is the one keyed ``old`` minus its first steps, those
    the planner drops once landed (its start is then the last dropped step's outcome): both
    give the same references from the new plan's time on."""
    old_steps, new_steps = old[2], new[2]
    j = len(old_steps) - len(new_steps)
    return (j > 0 and old[3:] == new[3:] and new[0] is old_steps[j - 1].after
            and old_steps[j:] == new_steps)


def _steps_added(old: tuple, new: tuple) -> int:
    """How many steps the unconstrained plan keyed ``new`` plans past the last step of the
    one keyed ``old`` (not a closing step), once the first steps that landed are dropped
    (as :func:`_only_landed_steps_left`); 0 when ``new`` is not such an extension. The
    references agree up to the old last step's landing."""
    old_steps, new_steps = old[2], new[2]
    if old[3] or old[3:] != new[3:] or not old_steps or old_steps[-1].closing:
        return 0
    last = old_steps[-1]
    j = next((j for j in range(len(new_steps) - 2, -1, -1) if new_steps[j] is last), None)
    if j is None:
        return 0
    dropped = len(old_steps) - (j + 1)
    if dropped < 0 or old_steps[dropped:] != new_steps[:j + 1]:
        return 0
    same_start = (new[0] is old[0] and new[1] == old[1]) if dropped == 0 \
        else new[0] is old_steps[dropped - 1].after
    return len(new_steps) - (j + 1) if same_start else 0


class ReferenceCache:
    """The sampled reference of a receding plan, reused across ticks. ``ticking``: a lock the
    caller holds during each tick; the worker samples new steps only while it is free."""

    def __init__(self, ticking: threading.Lock, reuse_ticks: int = REUSE_TICKS):
        self.reuse_ticks = reuse_ticks
        self._ticking = ticking
        self._sampled: _Sampled | None = None
        self._extension: tuple | None = None    # (plan key, track extended, Future)
        self._pool: concurrent.futures.ThreadPoolExecutor | None = None

    def reset(self) -> None:
        """Forget a pending extension (a reset plan or new planner parameters)."""
        self._extension = None

    def sample(self, plan: lp.LocalPlan, pparams: lp.PlannerParams, period_s: float,
               constrain_zmp: bool, n: int, t_s: float
               ) -> tuple[Callable[[], tuple], ReferenceTrack, int]:
        """(support phases as a zero-argument callable, the sampled track, the sample index of
        ``t_s`` in it) for ``plan``'s horizon of ``n`` samples. Only the diagnostics call the
        phases when the ZMP is not constrained: their polygons are made off the tick."""
        cache = self._sampled
        made_of = (plan.start, plan.start_zmp_m, plan.steps, constrain_zmp, n)
        if cache is not None and _same_objects(cache.made_of, made_of):
            key = cache.key     # the same objects (a replan that kept the plan): the same key
        else:
            key = _plan_key(plan, constrain_zmp, n)
        if cache is not None and cache.key != key:
            if _only_landed_steps_left(cache.key, key):
                cache = self._sampled = _Sampled(key, cache.t0_s, cache.phases, cache.track,
                                                 made_of)
            elif added := _steps_added(cache.key, key):       # a receding walk's new steps
                k = int(round((t_s - cache.t0_s) / period_s))
                found = self._extend(cache, key, plan, pparams, added, period_s, n, k)
                if found is None:
                    return cache.phases, cache.track, k
                cache = self._sampled = _Sampled(key, cache.t0_s, found[0], found[1], made_of)
        if cache is not None and cache.key == key:
            k = int(round((t_s - cache.t0_s) / period_s))
            if 0 <= k <= self.reuse_ticks:
                return cache.phases, cache.track, k
        span = n + self.reuse_ticks
        t_end = t_s + span * period_s
        if constrain_zmp:
            ph = refs.support_phases(plan, pparams, t_end)
            track = refs.reference_track(plan, pparams, period_s, span, bounds=True, phases=ph)
            phases = lambda: ph          # noqa: E731 - the polygons are made already
        else:       # no polygons on the tick path (they are most of a re-sampling's cost)
            track = refs.zmp_reference(plan, pparams, period_s, span)
            phases = functools.cache(functools.partial(refs.support_phases, plan, pparams, t_end))
        self._sampled = _Sampled(key, t_s, phases, track, made_of)
        return phases, track, 0

    def _extend(self, cache: _Sampled, key: tuple, plan: lp.LocalPlan,
                pparams: lp.PlannerParams, added: int, period_s: float, n: int, k: int):
        """(phases, track) with ``plan``'s ``added`` last steps sampled, or None while the
        horizon (from ``cache``'s sample ``k``, now) does not reach the landing they follow and
        the worker has not made them."""
        last = plan.steps[-added - 1]
        args = (cache.track, cache.t0_s, last, plan.steps[-added:], pparams)
        job = self._extension
        if job is None or job[0] != key or job[1] is not cache.track:
            job = self._extension = (key, cache.track, self._worker().submit(self._between_ticks,
                                                                             *args))
        if not job[2].done() and 0 <= k <= self.reuse_ticks \
                and cache.t0_s + (k + n) * period_s < last.land_s:
            return None         # the samples the horizon reads are the same: made after the tick
        # ready, or needed now (then made here: the worker waits for this tick to end)
        track = job[2].result() if job[2].done() else refs.extend_zmp_reference(*args)
        self._extension = None
        t_end = cache.t0_s + (cache.track.n_samples - 1) * period_s
        return functools.cache(functools.partial(refs.support_phases, plan, pparams, t_end)), track

    def _between_ticks(self, *args) -> ReferenceTrack:
        """:func:`~controller.planner_refs.extend_zmp_reference` on the worker, once no tick runs."""
        with self._ticking:
            return refs.extend_zmp_reference(*args)

    def _worker(self) -> concurrent.futures.ThreadPoolExecutor:
        """The thread that samples new steps between ticks (made on first use)."""
        if self._pool is None:
            self._pool = concurrent.futures.ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="tandem-refs")
        return self._pool
