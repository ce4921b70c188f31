"""The model rebuild's own process (server.live.rebuild): what it builds is what the server
would build in-process, a failing build is reported and the child serves the next one, and
closing it ends the process."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from server.live.rebuild import Rebuilder
from server.pair.controller import PairController
from server.pair.setup import Setup


def _wait(rb: Rebuilder, timeout_s: float = 60.0):
    end = time.monotonic() + timeout_s
    while rb.busy and time.monotonic() < end:
        time.sleep(0.01)
    assert not rb.busy, "the rebuild did not finish"
    return rb.take()


def test_the_child_builds_what_the_server_would_and_survives_a_failed_build() -> None:
    setup = Setup()
    setup = dataclasses.replace(setup, pair=setup.pair.replace(load_mass_kg=1.7))
    rb = Rebuilder()
    try:
        assert rb.take() is None                       # nothing ran yet
        rb.start(setup)
        with pytest.raises(RuntimeError, match="already running"):
            rb.start(setup)
        got_setup, (ctrl, stability) = _wait(rb)
        assert got_setup == setup
        want_ctrl, want_stability = PairController.build(setup.pair, setup.mpc)
        # the same numbers up to the summation order of the child's single-threaded BLAS
        assert stability.k_eq_n_per_m == want_stability.k_eq_n_per_m
        assert stability.stable == want_stability.stable
        assert stability.dominant_pole == pytest.approx(want_stability.dominant_pole, abs=1e-9)
        for ax, axis in want_ctrl.axes.items():
            assert np.allclose(ctrl.models[ax].a, want_ctrl.models[ax].a, rtol=1e-12)
            assert np.allclose(ctrl.models[ax].b, want_ctrl.models[ax].b, rtol=1e-12)
            assert set(vars(ctrl.axes[ax])) == set(vars(axis))
        rb.start(object())                            # no .pair: the build raises in the child
        with pytest.raises(ValueError, match="AttributeError"):
            _wait(rb)
        rb.start(setup)                               # the same child builds the next one
        assert _wait(rb)[0] == setup
        child = rb._child
        assert child is not None and child.poll() is None
    finally:
        rb.close()
    assert child.wait(timeout=5.0) is not None        # closing ends the process
