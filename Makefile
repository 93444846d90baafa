# Two commands on a fresh machine (see README):
#   make run   - set up .venv with the ROS 2 wheels, install the package, run the main job
#   make test  - set up the same way and run the whole test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

# Keep DDS on loopback unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
DURATION ?= 60
RUN_ARGS ?=

.PHONY: install run test bench bench-latency bench-recording clean

$(STAMP): setup.py setup.cfg package.xml $(wildcard building_vibration/*.py building_vibration/*/*.py config/*.yaml config/scenarios/*.yaml config/records/* launch/*.py)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet '.[ros,test]'
	touch $@

install: $(STAMP)

run: $(STAMP)
	$(BIN)/building-vibration run --duration $(DURATION) $(RUN_ARGS)

# The tests that time streams through nodes (marker 'timed') run one at a time after the
# others, which share the cores (pytest-xdist); both parts run, either failing fails.
TEST_WORKERS ?= auto
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal -m 'not timed' --durations=10 test; \
	shared=$$?; $(BIN)/python -m pytest -q -m timed --durations=10 test; timed=$$?; \
	echo "make test: shared part exit $$shared, timed part exit $$timed"; \
	test $$shared -eq 0 -a $$timed -eq 0

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet '.[bench]'
	$(BIN)/python bench/bench_integrator.py

clean:
	rm -rf $(VENV) build *.egg-info

bench-latency: $(STAMP)
	$(BIN)/python bench/bench_latency.py

bench-recording: $(STAMP)
	$(BIN)/python bench/bench_recording.py
