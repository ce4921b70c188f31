"""A parameter change's rebuild in its worker process (server/pair/rebuild.py) gives what
building in this process gives."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from server.pair import rebuild
from server.pair.controller import Setup


def test_the_worker_builds_what_this_process_builds():
    s = Setup()
    mpc = dataclasses.replace(s.mpc, q_d=3e-4)
    rebuild.build(s.pair, mpc)                      # starts the worker (built here meanwhile)
    deadline = time.monotonic() + 60.0
    while not rebuild._worker.poll_ready():
        assert time.monotonic() < deadline, "the rebuild worker never started"
        time.sleep(0.1)
    ctrl, report = rebuild.build(s.pair, mpc)
    here, report_here = rebuild.build_here(s.pair, mpc)
    assert rebuild._worker is not None and rebuild._worker.proc.poll() is None
    assert report.magnitude == report_here.magnitude
    for ax in ("x", "y"):
        np.testing.assert_array_equal(ctrl.axes[ax].cond.h, here.axes[ax].cond.h)
