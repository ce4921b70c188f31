"""The kinematic simulator as a bridge backend: one :class:`SimClock` steps the shared
:class:`~robots.sim.SimPair` in real time, and one :class:`SimBackend` per robot gives each
:class:`~robots.bridge.Bridge` its view of it. `tandem sim` is therefore two ordinary bridges
(same safety state machine, watchdog and e-stop as on a real NAO) over a simulated pair.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Sequence

import numpy as np

from controller.compiled import kernel
from controller.frozen import frozen_from
from robots.backends.base import (
    FSR_POS_LEFT_M,
    FSR_POS_RIGHT_M,
    Backend,
    BackendCapabilities,
    BackendError,
    SensorFrame,
)
from robots.nao_model import default_model
from robots.sim import SimPair, SimSnapshot
from robots.sim_body import BodyCommand
from robots.swing import absolute_footsteps

log = logging.getLogger("tandem.sim")
NAO_MASS_KG = default_model().total_mass      # the feet carry this plus the robot's load share


class SimClock:
    """Steps a pair at ``rate_hz`` on its own thread (:meth:`start`), or once per
    :meth:`step_once` (a lockstep caller); thread-safe access via :attr:`lock`. The pair is a
    :class:`~robots.sim.SimPair` or anything with its ``step(dt)`` and ``state()`` (whose
    snapshot has a ``tick``), e.g. :class:`~robots.physics.pair.PhysicsPair`."""

    def __init__(self, sim: SimPair, rate_hz: float = 60.0):
        self.sim = sim
        self.period_s = 1.0 / rate_hz
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        self.snapshot: SimSnapshot = sim.state()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-clock", daemon=True)
        self.overruns = 0
        self.step_s_max = 0.0
        self.epoch = 0          # resets of the pair (Reset simulation), under the lock

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        with self.cond:
            self.cond.notify_all()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        nxt = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            self.step_once()
            took = time.perf_counter() - t0
            self.step_s_max = max(self.step_s_max, took)
            if took > 0.05:
                log.warning("simulator step took %.0f ms", took * 1e3)
            nxt += self.period_s
            delay = nxt - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                self.overruns += 1
                if delay < -0.05:
                    log.warning("simulator clock %.0f ms late", -delay * 1e3)
                nxt = time.perf_counter()

    def step_once(self) -> None:
        """Advance the pair by one period and wake the readers."""
        with self.cond:
            self.sim.step(self.period_s)
            self.snapshot = self.sim.state()
            self.cond.notify_all()

    def wait_tick(self, after: int, timeout_s: float) -> SimSnapshot:
        return self.wait_tick_epoch(after, timeout_s)[0]

    def wait_tick_epoch(self, after: int, timeout_s: float) -> tuple[SimSnapshot, int]:
        """The first snapshot after tick ``after`` and the reset epoch it belongs to (taken
        together, so a snapshot from before a reset never carries the new epoch)."""
        with self.cond:
            if self.snapshot.tick <= after:          # a lockstep caller's is there already
                self.cond.wait_for(lambda: self.snapshot.tick > after or self._stop.is_set(),
                                   timeout=timeout_s)
            return self.snapshot, self.epoch

    def publish_reset(self) -> None:
        """After the pair was reset in place (under :attr:`lock`): count the reset and wake the
        readers with the reset pair's snapshot as the next tick."""
        self.epoch += 1
        self.sim.tick += 1
        self.snapshot = self.sim.state()
        self.cond.notify_all()

    def apply(self, robot: int, cmd: BodyCommand) -> None:
        with self.lock:
            self.sim.apply_command(robot, cmd)


def _split_matrix(pos: np.ndarray) -> np.ndarray:
    """(4, 3) least-squares map from (Σ f x, Σ f y, Σ f) to the four FSR forces."""
    return np.linalg.pinv(np.vstack([pos.T, np.ones(4)]))


_SPLIT = {id(FSR_POS_LEFT_M): _split_matrix(FSR_POS_LEFT_M),
          id(FSR_POS_RIGHT_M): _split_matrix(FSR_POS_RIGHT_M)}
_SPLITS = np.stack([_SPLIT[id(FSR_POS_LEFT_M)], _SPLIT[id(FSR_POS_RIGHT_M)]])   # left, right


def fsr_from_cop(cop: np.ndarray, force_n: float, pos: np.ndarray) -> np.ndarray:
    """Four FSR forces (N) on one foot whose weighted centre is ``cop`` (ankle frame, m): a
    least-squares split with the total ``force_n`` (0 for a foot in the air), numpy's
    arithmetic on floats: its clip at 0 as ``np.maximum(f, 0.0)`` (a NaN kept, −0.0 made 0.0)
    and its scaling element by element."""
    x, y = float(cop[0]), float(cop[1])
    if not force_n > 0.0 or not (math.isfinite(x) and math.isfinite(y)):
        return np.zeros(4)
    split = _SPLIT.get(id(pos))
    if split is None:
        split = _split_matrix(pos)
    a, b, c, d = [v if v > 0.0 or v != v else 0.0
                  for v in (split @ (x * force_n, y * force_n, force_n)).tolist()]
    total = a + b + c + d                    # f.sum(): four elements are summed in order
    # the total is what a foot carries (the force observer reads it); the clip moves the centre
    if not total > 0.0:
        return np.full(4, force_n / 4)
    scale = force_n / total
    return np.array([a * scale, b * scale, c * scale, d * scale])


@kernel()
def split_into(out: np.ndarray, x: float, y: float, force_n: float, split: np.ndarray) -> None:
    """:func:`fsr_from_cop` of the CoP (``x``, ``y``; ankle frame, m) carrying ``force_n`` with
    its split matrix ``split`` (4, 3), written into ``out`` (4,) N; ``out`` is left as it is
    for a foot in the air (the product BLAS's, as numpy's)."""
    if not force_n > 0.0 or not (np.isfinite(x) and np.isfinite(y)):
        return
    f = np.dot(split, np.array([x * force_n, y * force_n, force_n]))
    for j in range(4):
        f[j] = f[j] if f[j] > 0.0 or f[j] != f[j] else 0.0         # np.maximum(f, 0.0)
    total = f[0] + f[1] + f[2] + f[3]
    for j in range(4):
        out[j] = f[j] * (force_n / total) if total > 0.0 else force_n / 4


@kernel("f8[::1](f8[:, :, ::1], UniTuple(b1, 2), f8[:, ::1], f8, f8[:, :, ::1])")
def feet_fsr(feet: np.ndarray, contact: tuple[bool, bool], cops: np.ndarray, force_n: float,
             splits: np.ndarray) -> np.ndarray:
    """The eight FSR forces (N; left, right) of the soles ``feet`` (2, 4, 4; world) in
    ``contact`` with their CoPs ``cops`` (2, 2; world, m), each carrying ``force_n``: each
    one's :func:`split_into` of its CoP in its ankle frame (``splits`` (2, 4, 3); the
    products BLAS's, as numpy's)."""
    out = np.zeros(8)
    for k in range(2):
        if contact[k]:
            rot = np.ascontiguousarray(feet[k, :2, :2])
            local = np.dot(rot.T, cops[k] - feet[k, :2, 3])
            split_into(out[4 * k:4 * k + 4], local[0], local[1], force_n, splits[k])
    return out


_STIFFNESS = np.full(25, 0.8)        # what the simulated joints report, copied into each frame


class ClockedBackend(Backend):
    """Robot ``robot`` (1 or 2) of a pair stepped by a :class:`SimClock`: each read waits for
    the clock's next tick."""

    def __init__(self, clock: SimClock, robot: int):
        if robot not in (1, 2):
            raise ValueError(f"robot must be 1 or 2; got {robot!r}")
        self.clock = clock
        self.robot = robot
        self.i = robot - 1
        self.rate_hz = 1.0 / clock.period_s
        self._tick = -1
        self._epoch = clock.epoch
        self.is_open = False

    def open(self) -> None:
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def _next_snapshot(self, timeout_s: float):
        """The clock's snapshot after the last one read (BackendError if none comes)."""
        if not self.is_open:
            raise BackendError(f"{self.name} backend closed")
        snap, epoch = self.clock.wait_tick_epoch(self._tick, timeout_s)
        if snap.tick <= self._tick:
            raise BackendError(f"{self.name} stalled")
        self._tick, self._epoch = snap.tick, epoch
        return snap

    def _stale(self) -> bool:
        """Whether the pair was reset since the last read: a command made for the world
        before the reset is dropped (the robot side has not seen the reset yet)."""
        return self.clock.epoch != self._epoch


class SimBackend(ClockedBackend):
    """Robot ``robot`` (1 or 2) of a clocked SimPair.

    A command's ``hand_offset_m`` (the server's Fig. 15 hand displacement) never reaches the
    simulated hands: the simulator's arm springs (``robots.sim_physics.series_springs``) already
    are the closed-loop compliant arms, so applying the server's displacement on top would count
    the compliance twice. (``robots.sim_body.BodyCommand.hand_offset_m`` is another thing: a
    shift of the springs' rest point, which no wire command sets.)
    """

    name = "sim"
    capabilities = BackendCapabilities(own_motion=True)    # its own IK moves the joints
    writes_arrays = True                 # the targets are only kept: no lists made of them

    def __init__(self, clock: SimClock, robot: int):
        super().__init__(clock, robot)
        self.last_written: tuple[np.ndarray, np.ndarray] | None = None

    def read(self, timeout_s: float) -> SensorFrame:
        snap = self._next_snapshot(timeout_s)
        r = snap.robots[self.i]
        total = float(r.carried_mass_kg + NAO_MASS_KG) * 9.81
        share = 1.0 if sum(r.feet_contact) == 1 else 0.5
        fsr = feet_fsr(r.feet_in_world, r.feet_contact, r.fsr_cop_m, share * total, _SPLITS)
        torso = r.torso_in_world
        (t00, _, _, tx), (t10, _, _, ty), (_, _, _, tz) = torso[:3].tolist()
        vx, vy = r.com_vel_m_s.tolist()
        return SensorFrame(
            stamp_s=time.monotonic(), joint_pos_rad=r.joint_angles_meas_rad.copy(),
            joint_stiffness=_STIFFNESS.copy(), fsr_n=fsr,
            imu_angles_rad=r.imu_rpy_rad[:2], com_pos_m=r.com_pos_m[:2],
            com_vel_m_s=r.com_vel_m_s,             # the snapshot's float64 arrays (views)
            gyro_rad_s=np.zeros(3), accel_m_s2=np.zeros(3),
            torso_xyz_m=np.array([tx, ty, tz]),
            torso_rpy_rad=np.array([0.0, 0.0, math.atan2(t10, t00)]),
            walking=math.hypot(vx, vy) > 1e-3, world_epoch=self._epoch)

    def _write(self, positions: np.ndarray, stiffness: np.ndarray) -> None:
        self.last_written = (positions, stiffness)   # the simulated joints follow its own IK

    def stop_walk(self) -> None:
        """Stop in place: cancel the steps not yet lifted and hold the CoM where it is (in the
        robot's odometry, which its commands are in: the world less its slips)."""
        if self._stale():
            return
        with self.clock.lock:
            r = self.clock.snapshot.robots[self.i]
            self.clock.sim.apply_command(self.i, BodyCommand(
                com_pos_m=np.asarray(r.com_pos_m[:2]) - r.world_offset_m, com_vel_m_s=np.zeros(2),
                com_acc_m_s2=np.zeros(2), footsteps=()))

    def footsteps(self, steps: Sequence[object]) -> None:
        self.motion(steps, None, None)

    def anchor_com(self, pos_m: Sequence[float]) -> None:
        if self._stale():
            return
        with self.clock.lock:
            self.clock.sim.anchor_odometry(self.i, np.asarray(pos_m, dtype=float))
            self.clock.snapshot = self.clock.sim.state()

    def set_com_ref(self, pos_m: Sequence[float], vel_m_s: Sequence[float]) -> None:
        self.motion(None, pos_m, vel_m_s)

    def motion(self, steps: Sequence[object] | None, pos_m: Sequence[float] | None,
               vel_m_s: Sequence[float] | None) -> None:
        """The footsteps and the CoM reference of one com command as one simulator command
        (what the robot does with them is the same as with two, one after the other)."""
        if self._stale():
            return
        com = pos_m is not None and vel_m_s is not None
        with self.clock.lock:
            out = None if steps is None else \
                tuple(absolute_footsteps(steps, self.i, self.clock.sim.t_s))
            self.clock.sim.apply_command(self.i, frozen_from(BodyCommand, {   # it makes the arrays
                "com_pos_m": pos_m if com else None, "com_vel_m_s": vel_m_s if com else None,
                "com_acc_m_s2": None, "footsteps": out, "hand_offset_m": None,
                "joint_targets_rad": None}))
