"""The fall detector (robots/fall_detector.py) on synthetic sensor sequences: quiet while a NAO
stands, walks, turns or is jolted; fast on a topple (tilt, tilt rate with the feet unloading,
a low torso); latched until the robot is up on its feet for a second; bad input refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.fall_detector import FallParams, FallSample, FallState, tilt_rad, update

P = FallParams()
WEIGHT_N = 5.3 * 9.81
DT_S = 0.01                       # a 100 Hz robot cycle (LoLA's is 12 ms)


def run(frames, state: FallState | None = None) -> list[FallState]:
    """The detector's state after each of ``frames`` (t s, roll, pitch, gyro x, y, z, FSR N,
    height m or None)."""
    state = state or FallState()
    out = []
    for t, roll, pitch, gx, gy, gz, fsr, z in frames:
        state = update(state, FallSample(t, (roll, pitch), (gx, gy, gz), fsr, z), P, WEIGHT_N)
        out.append(state)
    return out


def first_fall_s(states: list[FallState]) -> float | None:
    return next((s.fell_at_s for s in states if s.fallen), None)


def test_tilt_is_the_torso_axis_angle_from_the_vertical() -> None:
    assert tilt_rad((0.0, 0.0)) == 0.0
    assert tilt_rad((0.3, 0.0)) == pytest.approx(0.3)
    assert tilt_rad((0.0, -0.4)) == pytest.approx(0.4)
    assert tilt_rad((0.3, 0.4)) == pytest.approx(math.acos(math.cos(0.3) * math.cos(0.4)))


def test_standing_walking_and_turning_never_trigger(rng) -> None:
    """60 s each: standing with IMU noise and a 0.03 rad bias; walking at 0.6 s steps with the
    torso swaying ±0.08 rad, the gyro at the sway's rate plus noise and the FSR total swinging
    between 0.45 and 1.55 weights (a foot's impact, the other's lift-off); the same walk
    turning at 1 rad/s (yaw rate is no tilt rate); torso height ±2 cm around 0.30 m."""
    t = np.arange(0.0, 60.0, DT_S)
    n = len(t)
    noise = lambda s: rng.normal(0.0, s, n)           # noqa: E731
    stand = zip(t, 0.03 + noise(0.01), noise(0.01), noise(0.05), noise(0.05), noise(0.05),
                WEIGHT_N * (1 + noise(0.05)), 0.305 + noise(0.002))
    assert not any(s.fallen or s.pending_s is not None for s in run(stand))
    w = 2 * math.pi / 1.2                            # one sway per two steps
    sway = 0.08 * np.sin(w * t)
    for yaw_rate in (0.0, 1.0):
        walk = zip(t, sway, 0.5 * sway, 0.08 * w * np.cos(w * t) + noise(0.1), noise(0.1),
                   yaw_rate + noise(0.1), WEIGHT_N * (1 + 0.55 * np.sin(2 * w * t)),
                   0.30 + 0.02 * np.sin(2 * w * t))
        assert first_fall_s(run(walk)) is None


def test_a_jolt_with_the_feet_loaded_and_a_one_frame_glitch_do_not_trigger() -> None:
    """A slip's jolt: tilt 0.4 rad swinging at 3 rad/s while the feet still carry the robot
    (no FSR loss, under the tilt limit); then one frame of a 1 rad tilt (shorter than
    ``confirm_s``) and one of a 5 cm torso height."""
    jolt = [(k * DT_S, 0.4, 0.0, 3.0, 0.0, 0.0, WEIGHT_N, 0.30) for k in range(50)]
    glitch = [(0.5 + k * DT_S, 1.0 if k == 3 else 0.0, 0.0, 0.0, 0.0, 0.0, WEIGHT_N,
               0.05 if k == 6 else 0.30) for k in range(10)]
    states = run(jolt + glitch)
    assert first_fall_s(states) is None and states[-1] == FallState()


def test_a_slow_topple_is_caught_when_the_tilt_passes_its_limit() -> None:
    """The tilt grows at 0.8 rad/s with the feet loaded (the physics' wrong leg gain): fallen
    ``confirm_s`` after the tilt passes ``tilt_limit_rad`` (0.625 s), one cycle at most later."""
    frames = [(k * DT_S, 0.0, 0.8 * k * DT_S, 0.0, 0.8, 0.0, WEIGHT_N, 0.30) for k in range(200)]
    states = run(frames)
    crossing_s = P.tilt_limit_rad / 0.8
    fell = first_fall_s(states)
    assert fell is not None and crossing_s + P.confirm_s <= fell <= crossing_s + P.confirm_s + \
        DT_S + 1e-9, fell
    assert states[-1].reason.startswith("fall: tilt ") and states[-1].fallen


def test_a_fast_topple_unloading_the_feet_is_caught_before_the_tilt_limit() -> None:
    """The torso tips at 2.5 rad/s and the feet unload as it goes (FSR total falling from the
    weight to nothing over 0.2 s): fallen on the tilt rate and FSR loss, before the tilt
    reaches ``tilt_limit_rad``."""
    frames = [(k * DT_S, 2.5 * k * DT_S, 0.0, 2.5, 0.0, 0.0,
               WEIGHT_N * max(0.0, 1.0 - k * DT_S / 0.2), 0.30) for k in range(40)]
    states = run(frames)
    fallen = next(s for s in states if s.fallen)
    assert fallen.reason.startswith("fall: topple"), fallen.reason
    assert 2.5 * fallen.fell_at_s < P.tilt_limit_rad, fallen.fell_at_s


def test_a_collapse_is_caught_on_the_torso_height_where_it_is_known() -> None:
    """Weak legs: the torso sinks 1 m/s with little tilt; caught on the height limit — and not
    at all when the backend cannot tell the height (LoLA)."""
    sink = lambda z: [(k * DT_S, 0.05, 0.0, 0.0, 0.0, 0.0, WEIGHT_N,  # noqa: E731
                       None if z is None else 0.30 - k * DT_S) for k in range(30)]
    states = run(sink(0.30))
    assert states[-1].reason.startswith("fall: height"), states[-1]
    assert first_fall_s(states) == pytest.approx(0.10 + P.confirm_s, abs=DT_S + 1e-9)
    assert first_fall_s(run(sink(None))) is None


def test_the_fall_stays_latched_until_the_robot_is_up_on_its_feet_for_a_second() -> None:
    """Lying (tilt 1.6 rad), then upright but held in the air (no FSR load), then on its feet
    with one wobble beyond ``upright_tilt_rad``: it clears ``clear_after_s`` after the wobble,
    not before."""
    lying = [(k * DT_S, 0.0, 1.6, 0.0, 0.0, 0.0, 10.0, 0.08) for k in range(100)]
    held = [(1.0 + k * DT_S, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.35) for k in range(300)]
    feet = [(4.0 + k * DT_S, 0.0, 0.25 if k == 50 else 0.0, 0.0, 0.0, 0.0, WEIGHT_N, 0.30)
            for k in range(300)]
    states = run(lying + held + feet)
    assert first_fall_s(states) == pytest.approx(P.confirm_s)
    assert all(s.fallen for s in states[2:100 + 300 + 50 + 100])
    cleared = next(i for i, s in enumerate(states) if i > 400 and not s.fallen)
    assert (lying + held + feet)[cleared][0] == pytest.approx(4.5 + DT_S + P.clear_after_s)
    assert not states[-1].fallen and states[-1] == FallState()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.34, 0.34), st.floats(-0.34, 0.34),
                          st.floats(-8.7, 8.7), st.floats(-8.7, 8.7), st.floats(-8.7, 8.7),
                          st.floats(0.0, 200.0), st.floats(0.2, 0.4)),
                min_size=1, max_size=60))
def test_no_fall_under_the_topple_angle_or_with_the_feet_loaded(frames):
    """Any sequence under the tilt limit (roll, pitch within ±0.34 rad: tilt < 0.49 rad) and
    above the height limit, at any gyro rate within the NAO's ±500 °/s, whose feet carry more
    than ``fsr_loss_fraction`` of the weight whenever the tilt is beyond ``falling_tilt_rad``,
    is no fall."""
    loaded = 1.01 * P.fsr_loss_fraction * WEIGHT_N
    seq = [(k * DT_S, r, p, gx, gy, gz,
            max(f, loaded) if tilt_rad((r, p)) > P.falling_tilt_rad else f, z)
           for k, (r, p, gx, gy, gz, f, z) in enumerate(frames)]
    assert first_fall_s(run(seq)) is None


def test_bad_input_is_refused_and_changes_nothing() -> None:
    state = FallState(pending_s=0.9)
    good = FallSample(1.0, (0.0, 0.6), (0.0, 0.0, 0.0), WEIGHT_N, 0.3)
    for bad in (FallSample(1.0, (math.nan, 0.6), (0.0, 0.0, 0.0), WEIGHT_N, 0.3),
                FallSample(1.0, (0.0, 0.6), (0.0, math.inf, 0.0), WEIGHT_N, 0.3),
                FallSample(1.0, (0.0, 0.6), (0.0, 0.0, 0.0), WEIGHT_N, math.nan),
                FallSample(1.0, (0.0,), (0.0, 0.0, 0.0), WEIGHT_N, 0.3)):   # type: ignore[arg-type]
        with pytest.raises(ValueError):
            update(state, bad, P, WEIGHT_N)
    with pytest.raises(ValueError):
        update(state, good, P, 0.0)
    assert state == FallState(pending_s=0.9)
    assert update(state, good, P, WEIGHT_N).fallen          # the same state, good input: a fall
    with pytest.raises(ValueError):
        FallParams(tilt_limit_rad=-0.1)
    with pytest.raises(ValueError):
        FallParams(upright_tilt_rad=0.4)                     # above the topple angle
    with pytest.raises(ValueError):
        FallParams(confirm_s=math.nan)
