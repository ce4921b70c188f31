"""The robot cycle's shortcuts give what the general code gives: a swing pose from an array
stance to the bit, and the walking test without its reason the same answer, a fall sample as its
dataclass builds it, a send's compiled checks as the lists' checks."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from robots.backends.base import Backend, BackendError, NonFiniteTarget, SensorFrame
from robots.bridge_commands import WALKS, CommandModes
from robots.fall_detector import FallSample, sample_of
from robots.nao_joints import N_JOINTS
from robots.swing import swing_sole_pose


def test_an_array_stance_swings_as_a_tuple() -> None:
    """``swing_sole_pose`` of a (3,) array start is that of its floats, to the bit."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        start, end = rng.uniform(-3.5, 3.5, 3), rng.uniform(-3.5, 3.5, 3)
        s, height = float(rng.uniform(-0.2, 1.2)), float(rng.uniform(0.0, 0.04))
        a = swing_sole_pose(start, end, s, height)
        b = swing_sole_pose(tuple(float(v) for v in start), tuple(end.tolist()), s, height)
        assert a.tobytes() == b.tobytes()


def _modes(walker: object, walk_vel: tuple[float, float, float] | None,
           steps: list[tuple[float, float]]) -> CommandModes:
    modes = CommandModes(SimpleNamespace(capabilities=None), None, None,
                         SimpleNamespace(walker=walker), None, lambda reason: None)
    modes.walk_vel, modes._steps = walk_vel, list(steps)
    return modes


def test_walking_without_why_answers_the_same() -> None:
    """``walking(why=False)`` is None exactly when ``walking()`` is, else :data:`WALKS`; the
    footsteps that have landed are dropped either way."""
    walkers = [None, SimpleNamespace(stopped=True, swinging="left", pending=(1,)),
               SimpleNamespace(stopped=False, swinging="left", pending=()),
               SimpleNamespace(stopped=False, swinging=None, pending=(1, 2)),
               SimpleNamespace(stopped=False, swinging=None, pending=())]
    for walker in walkers:
        for walk_vel in (None, (0.0, 0.0, 0.0), (0.1, 0.0, 0.0)):
            for steps in ([], [(0.5, 1.0)], [(0.2, 0.4), (0.9, 1.5)]):
                a, b = _modes(walker, walk_vel, steps), _modes(walker, walk_vel, steps)
                why, answer = a.walking(0.8), b.walking(0.8, why=False)
                assert (why is None) == (answer is None)
                assert answer in (None, WALKS)
                assert a._steps == b._steps


def test_a_frame_samples_as_the_dataclass_builds() -> None:
    """``sample_of`` gives the :class:`FallSample` its constructor gives, with and without a
    torso position."""
    imu, gyro, fsr = np.array([0.01, -0.02]), np.array([0.1, 0.2, -0.3]), np.full(8, 4.0)
    for torso in (None, np.array([0.1, 0.2, 0.31])):
        got = sample_of(0.5, imu, gyro, fsr, torso)
        want = FallSample(t_s=0.5, imu_angles_rad=(0.01, -0.02), gyro_rad_s=(0.1, 0.2, -0.3),
                          fsr_total_n=32.0, torso_height_m=None if torso is None else 0.31)
        assert got == want and vars(got) == vars(want)


class _Recorder(Backend):
    """A backend that keeps what it was given to write."""

    def __init__(self, writes_arrays: bool) -> None:
        self.writes_arrays, self.written = writes_arrays, []

    def open(self) -> None: ...
    def close(self) -> None: ...
    def read(self, timeout_s: float) -> SensorFrame: ...

    def _write(self, positions: list[float], stiffness: list[float]) -> None:
        self.written.append((positions, stiffness))


def _reference_fault(q: list[float], k: list[float]) -> type[Exception] | None:
    """What send refuses, as lists' checks say it."""
    if not all(math.isfinite(v) for v in q + k):
        return NonFiniteTarget
    return BackendError if min(k) < 0.0 or max(k) > 1.0 else None


def test_a_send_is_checked_as_lists_check_it() -> None:
    """``Backend.send`` refuses what the lists' checks refuse, with the same exception, and
    writes the same values otherwise (lists, or arrays with ``writes_arrays``), strided
    inputs included."""
    rng = np.random.default_rng(3)
    specials = (math.nan, math.inf, -math.inf, -0.0, 1.0, 0.0, -1e-300, 1.0 + 1e-16, 1.5)
    for i in range(400):
        q, k = rng.uniform(-2.0, 2.0, 50)[::2], rng.uniform(0.0, 1.0, N_JOINTS)
        if i % 2:
            (q if i % 4 == 1 else k)[rng.integers(N_JOINTS)] = specials[i // 4 % len(specials)]
        want = _reference_fault(q.tolist(), k.tolist())
        for arrays in (False, True):
            backend = _Recorder(arrays)
            if want is None:
                backend.send(q, k)
                (pos, stiff), = backend.written
                assert type(pos) is (np.ndarray if arrays else list)
                assert np.asarray(pos).tobytes() == q.tobytes()
                assert np.asarray(stiff).tobytes() == k.tobytes()
            else:
                with pytest.raises(BackendError) as err:
                    backend.send(q, k.tolist())
                assert type(err.value) is want and not backend.written
