import os
from pathlib import Path

import numpy as np
import pytest

# every kernel call of the suite, and of the processes it spawns (they inherit the environment),
# checked against the kernel's signature (controller.compiled_check); production runs unchecked
os.environ.setdefault("TANDEM_KERNELS", "checked")

# Debian's chromium for the browser tests (`make test` installs it when missing and run as
# root); TANDEM_CHROMIUM names another binary. tests/nice_chromium.sh runs it niced.
CHROMIUM_BIN = os.environ.get("TANDEM_CHROMIUM", "/usr/bin/chromium")
NICE_CHROMIUM = str(Path(__file__).with_name("nice_chromium.sh"))
BROWSER_FIXTURES = {"chromium", "nice_chromium"}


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
    browser = BROWSER_FIXTURES & set(item.fixturenames)
    if browser and not os.access(CHROMIUM_BIN, os.X_OK):
        pytest.skip(f"browser tests: no chromium at {CHROMIUM_BIN}; install it with "
                    "`sudo apt-get install chromium` (or set TANDEM_CHROMIUM)")


def pytest_configure(config):
    """Register the ``solo`` marker; compile the numba kinematics kernels before any test (a
    no-op when cached): the first compile takes ~20 s, which must not land inside a test's
    timeouts or a subprocess's start."""
    config.addinivalue_line("markers", "solo: runs alone, after the parallel tests (make test)")
    from robots.warm_up import warm_up
    warm_up()



# the live MuJoCo pair on the wall clock (`tandem sim --physics mujoco`): a robot side starved
# of its cycle braces, its IK falls behind and a robot can fall, so these run alone, after the
# rest (`make test`'s second pytest, ``-m solo``), with the machine to themselves
SOLO_TESTS = {"test_live_physics_pair_walks_to_a_goal", "test_quarter_turn_in_place_in_physics"}
# the walker's steps sampled at its cycle times, in-process: never beside a browser
REALTIME_MODULES = {"test_bridge_com", "test_bridge_com_stop"}


def pytest_collection_modifyitems(config, items):
    """Group the tests for pytest-xdist's ``--dist loadgroup`` (``make test`` runs two workers):
    each module stays on one worker (its module fixtures start once); every module that opens a
    browser and every module of :data:`REALTIME_MODULES` join one "realtime" group, run one
    after another on one worker, never two at once, while the other worker takes the rest. The
    group goes first, as the longest unit of work. :data:`SOLO_TESTS` are marked ``solo``."""
    realtime = {item.module.__name__ for item in items
                if BROWSER_FIXTURES & set(getattr(item, "fixturenames", ()))}
    realtime |= REALTIME_MODULES
    for item in items:
        module = item.module.__name__
        item.add_marker(pytest.mark.xdist_group("realtime" if module in realtime else module))
        if item.originalname in SOLO_TESTS:
            item.add_marker(pytest.mark.solo)
    items.sort(key=lambda item: item.module.__name__ not in realtime)    # stable: order kept
