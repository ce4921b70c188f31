"""§8.1 scenarios closed loop through the kinematic simulator (MPC → IK → sim → sensors →
estimation → MPC)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller import scenarios
from robots.closed_loop import run_closed_loop


@pytest.fixture(scope="module")
def symmetric():
    spec = dataclasses.replace(scenarios.scenario("symmetric"), n_steps=3)
    return run_closed_loop(spec)


def test_symmetric_keeps_distance(symmetric) -> None:
    m = symmetric.metrics
    assert np.all(np.isfinite(symmetric.com_m)) and np.all(np.isfinite(symmetric.zmp_m))
    # Measured 0.03 mm (default noise, 30 ms lag). The model plant gives 0; the simulator
    # adds the estimate of robot 2's odometry offset (0.4-0.8 mm quantisation error, low-passed
    # with 0.5 s, jumps only above 5 mm) and lag differences: 1 mm bounds both with margin.
    assert m["max_rel_disp_m"] < 1e-3
    assert symmetric.com_m[-1, 0, 0] > 0.1          # the pair did walk
    assert not m["would_have_fallen"] and m["min_zmp_margin_m"] > 0.01
    assert m["arm_limit_ticks"] == 0 and m["ik_failures"] == 0
    assert m["rel_pose_err_max_m"] < 0.002          # §7: < 2 mm with 12-bit encoders
    assert m["mass_err_kg"] < 0.05


def test_metrics_keys_match_model_plant(symmetric) -> None:
    model = scenarios.run(dataclasses.replace(scenarios.scenario("symmetric"), n_steps=3))
    assert set(model.metrics) <= set(symmetric.metrics)
    for key in ("rel_pose_err_max_m", "mass_err_kg", "min_zmp_margin_m", "would_have_fallen",
                "arm_limit_ticks"):
        assert key in symmetric.metrics


def test_slip_is_seen_and_corrected() -> None:
    spec = dataclasses.replace(scenarios.scenario("slip-offset"), n_steps=4)
    res = run_closed_loop(spec, nominal=False)
    k = int(round(spec.slip_time_s / spec.pair.sample_period_s))
    assert res.rel_disp_m[k + 1] == pytest.approx(0.02, abs=0.002)   # the slip happened
    model = scenarios.run(spec)
    # The controller saw it through the encoders: the pair ends where the model plant does.
    assert res.rel_disp_m[-1] == pytest.approx(model.rel_disp_m[-1], abs=0.003)
    assert res.metrics["rel_pose_err_max_m"] < 0.003
