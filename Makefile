# pincode: the two commands are `make demo` and `make test` (README).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
TORCH_VERSION ?= 2.13.0
# make test runs pytest on 2 workers (pytest-xdist); the tests that start servers are one xdist group
# (tests/conftest.py), so one worker runs them all on one set of servers. PYTEST_ARGS= runs it serially.
# Measured 2026-12-24 on the shared 2-core AMD EPYC (AVX2, AVX-512; another engineer's training kept
# the load average at 6-7, so these are noisy): make test 14 min 31 s (pytest 865 s, 998 tests; lint and
# a cold mypy about 30 s), pytest alone serially before 820 s; the suite used 680 s of CPU, 78 % of
# one core, so on an idle machine the two workers have room the loaded one did not give them. On the same
# CPU idle, the same day (commit 7ff19a1, 1000 tests): `.ci/run` from a fresh clone 7 min 32 s (venv
# install and lint with a cold mypy about 86 s, pytest 366 s); make test in a set-up tree 6 min 5 s
# (pytest 364 s); make test-shuffled (seed 4043852644) 6 min 13 s, all passed.
PYTEST_ARGS ?= -n 2 --dist loadgroup
# make test-shuffled: pytest-randomly on (off in pyproject's addopts), with the seed it prints in the header;
# repeat an order with  make test-shuffled SHUFFLE_ARGS=--randomly-seed=N
SHUFFLE_ARGS ?=

.PHONY: setup setup-locked lock test test-shuffled test-fast demo down clean

# Create the virtual environment: torch first (the CPU build on this disk), then the project.
$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet torch==$(TORCH_VERSION)
	$(PIP) install --quiet -e '.[test]'
	touch $@

setup: $(VENV)/.installed

# The production environment from requirements.lock (docs/operations.md, "Installing"): torch pinned and
# installed first (never resolved by pip from a bare requirement), then every run-time package at its
# locked version, then pincode itself as a regular (not editable) install without dependencies; pip check
# fails when the lock misses one. Another folder: make setup-locked VENV=/srv/pincode/venv
setup-locked: requirements.lock
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet torch==$(TORCH_VERSION)
	$(PIP) install --quiet -r requirements.lock
	$(PIP) install --quiet --no-deps .
	$(PIP) check

# Rewrite requirements.lock from the development environment (after a dependency change passed make test).
lock: setup
	$(PY) infra/lock.py

# Lint, format check and types (seconds), then the whole test suite. pytest exits 5 when it
# collects no test: that fails here, as it should.
test: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports
	$(VENV)/bin/pytest $(PYTEST_ARGS)

# The same suite (no lint) in a random order: a test that leans on what another one left fails here.
test-shuffled: setup
	$(VENV)/bin/pytest -p randomly $(SHUFFLE_ARGS) $(PYTEST_ARGS)

# The suite without the tests that start servers (Prefect, MLflow, the worker), run benchmarks or are
# marked slow (markers: pyproject.toml; set from fixtures and folders in tests/conftest.py). No lint.
test-fast: setup
	$(VENV)/bin/pytest -m "not services and not bench and not slow" $(PYTEST_ARGS)

# The main job, as far as it exists.
demo: setup
	bash infra/demo.sh

audit: setup ; $(PIP) install --quiet pip-audit && $(VENV)/bin/pip-audit --vulnerability-service pypi --progress-spinner off
down:
	bash infra/services.sh stop 2>/dev/null || true

clean:
	rm -rf $(VENV) data .state
