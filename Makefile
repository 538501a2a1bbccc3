# Two commands do all the set-up on a fresh machine:
#   make sim   - create .venv if missing, install, start the ROS 2 node with the default preset
#   make test  - create .venv if missing, install, run the whole test suite
#   make check - the fast tier for contributors: ruff + the tests that start no process (<= 60 s)
# DDS stays on this host: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (not ROS_LOCALHOST_ONLY).

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.catapult_twin-installed
ARGS ?=

export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
# ROS_LOCALHOST_ONLY would override the discovery range: never pass it on.
unexport ROS_LOCALHOST_ONLY
export AMENT_PREFIX_PATH := $(abspath $(VENV))$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))

.PHONY: sim test check lint bench venv clean

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet "pip==26.3"
	$(PY) -m pip install --quiet -r requirements.txt -c constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m catapult_twin.model.build_cache  # numba's on-disk cache of the offline kernel (~30 s once)
	touch $(STAMP)

# The node with the default preset (the paper's 50 kg case); ARGS are more ROS arguments,
# e.g. make sim ARGS="-p time_scale:=10.0 -r __node:=pad2". Ctrl-C stops it cleanly.
sim: $(STAMP)
	$(PY) -m catapult_twin sim --ros-args --params-file config/catapult.params.yaml $(ARGS)

# The whole suite: the tests that judge no wall-clock timing on both cores, then the timing
# tests alone (``serial``, test/conftest.py), so no other test's load is billed to them.
test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -n 3 -m "not serial" $(ARGS)
	$(PY) -m pytest -m serial $(ARGS)

# The contributors' fast tier: ruff and every test that starts no process and no DDS (<= 60 s).
check: $(STAMP)
	$(PY) -m ruff check .
	CATAPULT_TWIN_FAST_TIER=1 $(PY) -m pytest -q -n 2 -m "not ros and not process" $(ARGS)

lint: $(STAMP)
	$(PY) -m ruff check .

bench: $(STAMP)
	$(PY) bench/bench_physics.py
	$(PY) bench/bench_node.py

clean:
	rm -rf $(VENV) build install log .pytest_cache
