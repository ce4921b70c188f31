import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(20190225)


def pytest_configure(config):
    """Compile the numba kinematics kernels before any test (a no-op when cached): the first
    compile takes ~20 s, which must not land inside a test's timeouts or a subprocess's start."""
    from robots.ik_kernels import warm_up
    warm_up()
