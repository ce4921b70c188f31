"""§8.1 scenarios closed loop through the server's pair loop and the kinematic simulator behind
two bridges (MPC → commands → bridge → IK → sim → sensors → estimation → MPC), and the same
loop over the ideal model reproducing ``controller.scenarios.run`` exactly."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller import scenarios
from server.runs.paper_run import run_paper_scenario


def run_closed_loop(spec, nominal=True):
    return run_paper_scenario(spec, "sim", nominal=nominal)


@pytest.fixture(scope="module")
def symmetric():
    spec = dataclasses.replace(scenarios.scenario("symmetric"), n_steps=3)
    return run_closed_loop(spec)


def test_symmetric_keeps_distance(symmetric) -> None:
    m = symmetric.metrics
    assert np.all(np.isfinite(symmetric.com_m)) and np.all(np.isfinite(symmetric.zmp_m))
    # Measured 0.08 mm (default noise, 30 ms lag, one tick of command latency through the
    # bridges). The model plant gives 0; the simulator adds the frame observer's estimate
    # (encoder quantisation, τ 0.3 s, jumps above 5 mm) and lag differences: 1 mm bounds both.
    assert m["max_rel_disp_m"] < 1e-3
    assert symmetric.com_m[-1, 0, 0] > 0.1          # the pair did walk
    assert not m["would_have_fallen"] and m["min_zmp_margin_m"] > 0.0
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
    # the slip moves the torso at once, the IK's joints (the encoders) within a tick or two
    assert res.metrics["rel_pose_err_max_m"] < 0.005
    assert res.metrics["rel_pose_err_median_m"] < 0.001


@pytest.mark.parametrize("name", scenarios.SCENARIOS)
def test_model_plant_through_the_pair_loop_is_the_paper_model(name) -> None:
    """One loop: the §8.1 runs through the server's tick over the ideal model give
    ``controller.scenarios.run``'s trajectories (the pure reference) to rounding."""
    spec = scenarios.scenario(name)
    ref, res = scenarios.run(spec), run_paper_scenario(spec, "model")
    np.testing.assert_allclose(res.com_m, ref.com_m, atol=1e-12)
    np.testing.assert_allclose(res.zmp_m, ref.zmp_m, atol=1e-12)
    np.testing.assert_allclose(res.zmp_ref_m, ref.zmp_ref_m, atol=1e-12)
    for key in ("max_rel_disp_m", "final_rel_disp_m", "robot2_backward_m", "fallbacks"):
        assert res.metrics[key] == pytest.approx(ref.metrics[key], abs=1e-12), key
