"""Compile (or load from numba's on-disk cache) every numba kernel of ``robots`` and
``controller`` once, and fill the cache of the URDF's arrays (``robots.nao_model``) beside them.

``python -m robots.warm_up`` runs it; ``make run`` / ``make test`` do so after installing, and
``tests/conftest.py`` before any test, so that no process compiles inside a deadline or a test's
timeout. It sits above the kernels it warms (``robots.ik_kernels``, the simulator's polygon
distance; the controller's closed-form, reference, heading and DAQP kernels), so the kernels import
nothing of the modules that use them.
"""

from __future__ import annotations

import time

import numpy as np

from controller import heading_kernels, mpc_kernels, qp_kernels, ref_kernels
from controller.model import PairParams
from robots.backends import mujoco as mujoco_backend
from robots.ik import NaoIK
from robots.ik_samples import sample_walking_target
from robots.physics import pair_kernels as physics_pair
from robots.physics.plant import SimPlant
from robots.sim_estimation import RelativePoseEstimator
from robots.sim_physics import signed_distance


def warm_up() -> float:
    """Run each kernel once; returns the seconds it took (~20 s cold, ~1 s from the cache)."""
    t0 = time.perf_counter()
    ik = NaoIK()                       # its model fills the URDF cache; its calibration runs the solve kernel
    target = sample_walking_target(np.random.default_rng(0))
    ik.solve(target, warm_start=ik.solve(target))
    ik.kin.forward(np.zeros(25))
    RelativePoseEstimator(0.6, 0.4, 0.6, ik.kin).estimate(np.zeros(25), np.zeros(25))
    signed_distance(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros(2))
    physics_pair.warm_up()
    plant = SimPlant(PairParams())      # the simulator's truth, sensor and FSR passes
    for _ in range(2):
        plant.step()
    mujoco_backend.warm_up()
    mpc_kernels.warm_up()
    ref_kernels.warm_up()
    heading_kernels.warm_up()
    assert qp_kernels.centre_bounds.signatures      # compiled at import, for its one signature
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"robots.warm_up: kinematics and controller kernels ready in {warm_up():.1f} s (compiled once, then cached)")
