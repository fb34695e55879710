# Two entry points for a fresh machine with no ROS install: `make demo` and `make test`.
# Both create .venv on first use; torch's CPU build is installed first so that nothing
# later can pull a CUDA build. The demo needs only the run-time packages; `make test` adds
# the benchmark world's `sim` extra and the test tools (pytest and pytest-xdist,
# scikit-learn, flake8, rosbags, colcon), in one pip run on a fresh venv, and runs the tests in
# two worker processes.
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_STAMP := $(VENV)/.installed-torch
RUN_STAMP := $(VENV)/.installed-run
TEST_STAMP := $(VENV)/.installed-test
ALL_STAMP := $(VENV)/.installed-all

.PHONY: setup demo test test-all lint clean

setup: $(TEST_STAMP)

$(TORCH_STAMP):
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	touch $@

$(RUN_STAMP): setup.py $(TORCH_STAMP)
	$(PY) -m pip install -q -e '.[cpu,ros]'
	touch $@

# The test extras include the run-time ones, so a fresh `make test` installs once.
$(TEST_STAMP): setup.py $(TORCH_STAMP)
	$(PY) -m pip install -q -e '.[cpu,ros,sim,test]'
	touch $(RUN_STAMP) $@

# Ray (the cluster extra) for the cluster tests, which only `make test-all` runs.
$(ALL_STAMP): setup.py $(TEST_STAMP)
	$(PY) -m pip install -q -e '.[cpu,ros,sim,test,cluster]'
	touch $@

demo: $(RUN_STAMP)
	$(VENV)/bin/riskmonitor demo --out out/demo

lint: $(TEST_STAMP)
	$(PY) -m flake8 riskmonitor_ros riskmonitor_bench test benchmarks scripts setup.py

# `make test` is what CI runs; the few tests marked `slow` (bench paper --quick, the Ray
# cluster, a second demo run, the live planner) take minutes each on 2 cores: `make test-all`.
test: lint
	$(PY) -m pytest -q -n 2 --dist loadgroup -m 'not slow' test

test-all: lint $(ALL_STAMP)
	$(PY) -m pytest -q -n 2 --dist loadgroup test

clean:
	rm -rf $(VENV) build install log *.egg-info
