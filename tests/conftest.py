import os
from pathlib import Path

import numpy as np
import pytest

# Debian's chromium for the browser tests (`make test` installs it when missing and run as
# root); TANDEM_CHROMIUM names another binary. tests/nice_chromium.sh runs it niced.
CHROMIUM_BIN = os.environ.get("TANDEM_CHROMIUM", "/usr/bin/chromium")
NICE_CHROMIUM = str(Path(__file__).with_name("nice_chromium.sh"))


@pytest.fixture
def rng():
    return np.random.default_rng(20190225)


@pytest.fixture(scope="session")
def chromium() -> str:
    """The browser executable for Playwright where no live robot process runs next to it (the
    console over an in-process pair, replays): :data:`CHROMIUM_BIN` itself, at the same
    priority as the test, so nothing in the test can starve its renderer (niced and pinned to
    one CPU, a second page once waited 300 s for its renderer behind the test's own threads)."""
    return CHROMIUM_BIN


@pytest.fixture(scope="session")
def nice_chromium() -> str:
    """The browser executable next to live robot processes (simulator, bridges, whose watchdogs
    must not starve): :data:`NICE_CHROMIUM` around :data:`CHROMIUM_BIN`."""
    return NICE_CHROMIUM


def pytest_runtest_setup(item):
    """Skip every test that needs the browser when :data:`CHROMIUM_BIN` is missing, from this
    one place, so the summary shows one line (with the command to run) for all of them."""
    browser = {"chromium", "nice_chromium"} & set(item.fixturenames)
    if browser and not os.access(CHROMIUM_BIN, os.X_OK):
        pytest.skip(f"browser tests: no chromium at {CHROMIUM_BIN}; install it with "
                    "`sudo apt-get install chromium` (or set TANDEM_CHROMIUM)")


def pytest_configure(config):
    """Compile the numba kinematics kernels before any test (a no-op when cached): the first
    compile takes ~20 s, which must not land inside a test's timeouts or a subprocess's start."""
    from robots.warm_up import warm_up
    warm_up()
