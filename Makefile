# The two set-up commands of README: `make run` and `make test`.
# Both create .venv/ in the repo root when missing and install what they need.
# the interpreter .venv/ is made with: the fastest CPython >= 3.11 here that can make it
# (server/bench/interpreter.py: CPython builds differ up to 2x on plain Python, and a scenario's
# loop is mostly Python; docs/performance.md); `make PYTHON=...` names another
PYTHON ?= $(shell python3 server/bench/interpreter.py 2>/dev/null || echo python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.installed-run
STAMP_TEST := $(VENV)/.installed-test
RUN_ARGS ?=
# the demo room (docs/global-planner.md), the pair standing 1.5 m from its west wall;
# `make run WORLD=` runs without a world
WORLD ?= --world assets/worlds/demo_room.json --world-start 1.5,2.5
PYTEST_ARGS ?=
# two pytest-xdist workers (this machine's two cores); tests/conftest.py keeps each module on
# one worker and the browser tests on one worker, one at a time; then the live-physics tests
# (marker solo) alone (`|| [ $$? -eq 5 ]`: PYTEST_ARGS may select none of them)
PYTEST_WORKERS ?= 2

.PHONY: run test venv clean chromium

$(BIN)/python:
	@py="$(PYTHON)"; echo "creating $(VENV)/ with $$py"; "$$py" -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# after installing, build the compiled kernels ahead of time into build/ and warm numba's
# cache of them (robots.warm_up: ~40 s once, ~1 s when current)
$(STAMP_RUN): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/python -m robots.warm_up
	touch $@

$(STAMP_TEST): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m robots.warm_up
	touch $@ $(STAMP_RUN)

venv: $(STAMP_RUN)

run: $(STAMP_RUN)
	$(BIN)/tandem run $(WORLD) $(RUN_ARGS)

# Debian's chromium for the browser tests: installed when missing and run as root (as CI is);
# otherwise those tests skip with one line saying how to install it. A TANDEM_CHROMIUM binary
# (tests/conftest.py) is used as it is.
DEBIAN_CHROMIUM := /usr/bin/chromium
chromium:
	@if [ -z "$$TANDEM_CHROMIUM" ] && [ ! -x $(DEBIAN_CHROMIUM) ] && [ "$$(id -u)" = 0 ]; then \
	  echo "installing Debian's chromium for the browser tests (apt-get)"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get update -qq && apt-get install -y -qq chromium >/dev/null; \
	fi

test: $(STAMP_TEST) chromium
	$(BIN)/python -m pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not solo" $(PYTEST_ARGS)
	$(BIN)/python -m pytest -m solo $(PYTEST_ARGS) || [ $$? -eq 5 ]

clean:
	rm -rf $(VENV) build *.egg-info
