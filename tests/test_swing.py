"""The shared swing-foot profile: its shape, and that it is the simulator's own trajectory."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.footsteps import Footstep
from robots.sim_body import BodyCommand, RobotBody
from robots.swing import DEFAULT_SWING_S, absolute_footsteps, swing_sole_pose
from robots.wire import schemas


def test_swing_starts_and_ends_on_the_floor_and_peaks_at_mid_swing() -> None:
    start, end = (0.0, 0.05, 0.0), (0.04, 0.06, 0.2)
    for s, xyz, yaw in ((0.0, (0.0, 0.05, 0.0), 0.0), (1.0, (0.04, 0.06, 0.0), 0.2),
                        (0.5, (0.02, 0.055, 0.03), 0.1)):
        T = swing_sole_pose(start, end, s, 0.03)
        assert np.allclose(T[:3, 3], xyz, atol=1e-12)
        assert math.isclose(math.atan2(T[1, 0], T[0, 0]), yaw, abs_tol=1e-12)
        assert np.allclose(T[:3, 2], [0.0, 0.0, 1.0])                    # the sole stays level
    heights = [swing_sole_pose(start, end, s, 0.03)[2, 3] for s in np.linspace(0, 1, 101)]
    assert int(np.argmax(heights)) == 50 and min(heights) >= 0.0
    for outside, edge in ((-0.5, 0.0), (1.7, 1.0)):                       # s is clamped
        assert np.array_equal(swing_sole_pose(start, end, outside, 0.03),
                              swing_sole_pose(start, end, edge, 0.03))


def test_swing_yaw_takes_the_shorter_arc_across_pi() -> None:
    # robot 2 faces π and the server wraps yaws to (−π, π]: π − 0.05 → −π + 0.05 turns by 0.1
    yaws = [math.atan2(T[1, 0], T[0, 0]) for T in
            (swing_sole_pose((0.0, 0.0, math.pi - 0.05), (0.0, 0.0, -math.pi + 0.05), s, 0.02)
             for s in np.linspace(0.0, 1.0, 21))]
    steps = np.abs([math.remainder(b - a, 2 * math.pi) for a, b in zip(yaws, yaws[1:])])
    assert steps.sum() == pytest.approx(0.1, abs=1e-9)


def test_swing_is_the_simulator_foot_trajectory() -> None:
    body = RobotBody(0, 0.0, np.zeros(2), {"left": np.array([0.0, 0.05]),
                                           "right": np.array([0.0, -0.05])})
    step = Footstep(0, "left", 0.04, 0.06, 0.1, lift_s=0.1, land_s=0.5)
    body.apply(BodyCommand(footsteps=(step,)))
    t, dt = 0.0, 0.01
    for _ in range(45):
        body.advance(t, dt, lambda: 0.0)
        t += dt
        s = (t - step.lift_s) / (step.land_s - step.lift_s)
        if 0.0 < s < 1.0:
            expected = swing_sole_pose((0.0, 0.05, 0.0), (0.04, 0.06, 0.1), s, body.step_height_m)
            assert np.allclose(body.foot_pose("left"), expected, atol=1e-12), t


def test_wire_footsteps_become_absolute_swing_intervals() -> None:
    steps = [schemas.Footstep(side="L", x_m=0.1, y_m=0.2, yaw_rad=0.3, t_s=0.9, lift_t_s=0.2),
             schemas.Footstep(side="R", x_m=0.4, y_m=0.5, yaw_rad=0.6, t_s=0.7),
             schemas.Footstep(side="R", x_m=0.4, y_m=0.5, yaw_rad=0.6, t_s=0.1)]
    out = absolute_footsteps(steps, 1, 10.0)
    assert out[0] == Footstep(1, "left", 0.1, 0.2, 0.3, 10.2, 10.9)
    assert out[1].side == "right" and out[1].lift_s == pytest.approx(10.7 - DEFAULT_SWING_S)
    assert out[2].lift_s == 10.0 and out[2].land_s == pytest.approx(10.1)   # lift not before now
    fields = {f.name for f in dataclasses.fields(Footstep)}
    assert all(set(vars(f)) == fields for f in out)                # made in one step, every field
