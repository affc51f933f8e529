# On Linux x86_64 with CPython 3.10-3.13 (where the ROS 2 wheels exist; elsewhere see
# Dockerfile and README):
#   make demo      closed loop over real DDS (plant + controller processes), recorded, reviewed
#   make test      the fast tier of the test suite (no process started but a few smoke runs)
#   make test-all  the full suite (every DDS, real-time and stress test)
#   make paper  the papers' figures, from runs recorded over DDS (figures in runs/paper/)
#   make bench  the performance benchmarks (a few minutes; figures in docs/performance.md)
# Each creates or reuses .venv/ and installs what it needs from the package registries.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REQS := requirements.txt setup.py

export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_LOG_DIR ?= $(abspath log/ros)

.PHONY: demo test test-all lint bench paper venv clean

venv: $(STAMP)

$(STAMP): $(REQS)
	@echo "setting up $(VENV)/ (first time: a few minutes, about 1 GB of wheels)"
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --progress-bar on --upgrade pip
	$(PY) -m pip install --progress-bar on -r requirements.txt
	$(PY) -m pip install --no-deps -e .
	touch $(STAMP)
	@echo "$(VENV)/ is ready"

demo: $(STAMP)
	$(PY) -m rotor_compose.analysis.cli trms
	mkdir -p runs
	$(PY) -m rotor_compose.bringup.cli trms --scenario pitch_disturbance --mode realtime \
		--csv runs/demo_pitch_disturbance.csv --log runs/demo_nodes.log \
		--bag runs/demo --overwrite
	$(PY) -m rotor_compose.review.cli runs/demo --plot runs/demo.png

# The tiers (test/conftest.py): markers set from what a test starts, held by a guard.
# pytest-xdist workers on the 2-core machine: two for the fast tier (CPU-bound: a third
# gained nothing, 1:22 against 1:25), three for the full suite, whose DDS tests wait on
# discovery and real time (idle, fresh clones, 2026-12-20: 11:02 with three, 1.82 cores
# busy; 13:10 to 15:52 with two, 1.3-1.6 cores). Whole files per worker in the full suite,
# so a file's module fixtures (the colcon build) are made once. PYTEST_ARGS adds options.
FAST_TIER := -m "not (dds or process) or smoke"
test: $(STAMP)
	$(PY) -m pytest $(FAST_TIER) -n 2 $(PYTEST_ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -n 3 --dist loadfile $(PYTEST_ARGS)

paper: $(STAMP)
	$(PY) -m rotor_compose.review.paper --out runs/paper

bench: $(STAMP)
	cd benchmarks && ../$(PY) run_all.py

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy

clean:
	rm -rf build install log runs .pytest_cache
