# Two commands do everything on a fresh machine (Python 3.10+ with venv):
#   make demo   closed loop over real DDS (plant + controller processes), with a summary
#   make test   the test suite
#   make bench  the performance benchmarks (a few minutes; figures in docs/performance.md)
# Both create or reuse .venv/ and install what they need from the package registries.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REQS := requirements.txt setup.py

export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_LOG_DIR ?= $(abspath log/ros)

.PHONY: demo test lint bench venv clean

venv: $(STAMP)

$(STAMP): $(REQS)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m rotor_plant.analysis trms
	mkdir -p runs
	$(PY) -m rotor_plant.bringup trms --scenario pitch_disturbance --mode realtime \
		--csv runs/demo_pitch_disturbance.csv --log runs/demo_nodes.log \
		--bag runs/demo.mcap --overwrite
	$(PY) -m rotor_bag.review runs/demo.mcap --plot runs/demo.png

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	cd benchmarks && ../$(PY) run_all.py

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy

clean:
	rm -rf build install log runs .pytest_cache
