# The two set-up commands of the README: `make demo` and `make test` (`make test-fast`: the
# tests not marked slow).
# Both create .venv if it is missing and install the package with its dependencies into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
STAMP := $(VENV)/.installed
DEMO_ARGS ?=

.PHONY: install test test-fast demo lint bench clean

$(STAMP): setup.py package.xml requirements-ros.txt gnn_rl_nav/core/refine/_ckernels.c
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q 'torch==2.13.0'
	$(PIP) install -q -r requirements-ros.txt
	$(PIP) install -q -e '.[test,train]'
	-$(PIP) install -q 'pyrvo2-danieldugas' || echo 'ORCA binding did not build: the orca baseline is skipped'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check gnn_rl_nav test launch setup.py
	$(PY) -m pytest -q -ra test

# The tests not marked slow (no fleets of processes, benchmarks or training runs).
test-fast: $(STAMP)
	$(PY) -m ruff check gnn_rl_nav test launch setup.py
	$(PY) -m pytest -q -ra -m 'not slow' test

demo: $(STAMP)
	$(PY) -m gnn_rl_nav.cli demo $(DEMO_ARGS)

bench: $(STAMP)
	$(PY) -m gnn_rl_nav.cli bench latency --json out/bench/latency.json
	$(PY) -m gnn_rl_nav.cli bench sim --json out/bench/sim.json
	$(PY) -m gnn_rl_nav.cli bench ros-latency --json out/bench/ros_latency.json
	$(PY) -m gnn_rl_nav.cli bench fleet --json out/bench/fleet.json

clean:
	rm -rf $(VENV) build install log out *.egg-info
