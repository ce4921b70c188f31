"""A tuning change is predicted before it is applied: the pair loop over the kinematic
simulator with the candidate parameters, its Δ judged against the arms' range."""

from __future__ import annotations

import threading

from server.console.gains import default_values
from server.console.prediction import Predictor, predict


def test_the_server_defaults_hold_and_a_drifting_setting_needs_confirmation():
    ok = predict(default_values())
    assert not ok.error and ok.settle_s is not None and not ok.near_limit, ok
    assert 0.005 < ok.worst_abs_m < 0.015          # the 1 cm slip, recovered
    assert ok.arm_range_m == (-0.02, 0.02)
    # K_eq 100 N/m with Q_d = 0: the relative mode is unobserved (eq. 17): Δ never settles
    drift = predict({**default_values(), "k1_n_per_m": 200.0, "k2_n_per_m": 200.0, "q_d": 0.0})
    assert drift.settle_s is None and drift.near_limit, drift
    assert "never settles" in drift.markdown()


def test_the_predictor_runs_the_latest_request():
    done: list[dict] = []
    finished = threading.Event()

    def on_done(values, prediction):
        done.append(values)
        if values.get("m0_kg") == 0.9:
            finished.set()

    p = Predictor(on_done)
    try:
        for m0 in (0.6, 0.7, 0.8, 0.9):             # a dragged slider
            p.request({**default_values(), "m0_kg": m0})
        assert finished.wait(60.0)
    finally:
        p.close()
    assert done[-1]["m0_kg"] == 0.9 and len(done) <= 2   # the first may have started already
