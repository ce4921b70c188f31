"""Build the compiled kernels of ``robots`` and ``controller`` ahead of time, warm numba's
on-disk cache of them, fill the cache of the URDF's arrays (``robots.nao_model``), and
byte-compile the project's packages (:func:`byte_compile`).

``python -m robots.warm_up`` runs it; ``make run`` / ``make test`` do so after installing, and
``tests/conftest.py`` before any test, so that no process compiles inside a deadline or a test's
timeout. When the ahead-of-time build (:mod:`robots.kernel_build`) is not current, a child
process on numba's JIT (``TANDEM_KERNELS=jit``) compiles each kernel (numba's cache: the
fallback's and the build's) and builds them; this process then loads them as
:mod:`controller.compiled` chose (:func:`exercise`). Where the build fails (no C compiler), it says so and every
kernel runs on numba's JIT, as without a build.
"""

from __future__ import annotations

import compileall
import importlib
import os
import subprocess
import sys
import time

import numpy as np

from controller import compiled
from robots import kernel_build

PACKAGES = ("controller", "robots", "server")


def exercise() -> None:
    """Import every kernel module (each kernel with a signature is compiled, or loaded from
    numba's cache, as it is decorated, on the JIT) and run the kinematics and the simulator
    once (their helpers called from Python, the URDF cache)."""
    for name in kernel_build.kernel_modules():
        importlib.import_module(name)
    from controller.model import PairParams
    from robots.ik import NaoIK
    from robots.ik_samples import sample_walking_target
    from robots.physics.plant import SimPlant
    from robots.sim_estimation import RelativePoseEstimator
    from robots.sim_physics import signed_distance

    ik = NaoIK()                       # its model fills the URDF cache; its calibration runs the solve kernel
    target = sample_walking_target(np.random.default_rng(0))
    ik.solve(target, warm_start=ik.solve(target))
    ik.kin.forward(np.zeros(25))
    RelativePoseEstimator(0.6, 0.4, 0.6, ik.kin).estimate(np.zeros(25), np.zeros(25))
    signed_distance(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.zeros(2))
    plant = SimPlant(PairParams())      # the simulator's truth, sensor and FSR passes
    for _ in range(2):
        plant.step()


def byte_compile() -> bool:
    """Write the bytecode of :data:`PACKAGES` (``__pycache__``): an environment with
    ``PYTHONDONTWRITEBYTECODE`` set (this machine's) otherwise compiles every module from source
    in every process, 0.1 s of each command's start-up here. A ``.pyc`` older than its source
    is not used (Python checks). Returns whether every file compiled."""
    root = compiled.ROOT
    return all([compileall.compile_dir(root / p, quiet=1) for p in PACKAGES])


def warm_up() -> float:
    """Build the kernels when the build is not current, then run each once; returns the seconds
    it took (~1 s when current; ~50 s to compile and build; the JIT alone: ~20 s cold)."""
    t0 = time.perf_counter()
    if os.environ.get(compiled.MODE_ENV) != compiled.JIT and not kernel_build.current():
        env = dict(os.environ, **{compiled.MODE_ENV: compiled.JIT})
        done = subprocess.run([sys.executable, "-m", "robots.warm_up", "--build"], env=env, check=False)
        if done.returncode != 0:
            print("robots.warm_up: the ahead-of-time build of the kernels failed (see above); "
                  "they run on numba's JIT", file=sys.stderr)
    exercise()
    if not byte_compile():
        print("robots.warm_up: some modules did not byte-compile (see above)", file=sys.stderr)
    return time.perf_counter() - t0


def _build() -> None:
    """The child of :func:`warm_up`, on numba's JIT: warm numba's cache, then build."""
    exercise()
    kernel_build.build_if_stale()


if __name__ == "__main__":
    if sys.argv[1:] == ["--build"]:
        _build()
    else:
        seconds = warm_up()
        mode = "ahead-of-time build" if compiled.build() is not None else "numba's JIT"
        print(f"robots.warm_up: kinematics and controller kernels ready in {seconds:.1f} s ({mode})")
