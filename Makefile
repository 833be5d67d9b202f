# Entry points of the project: `make demo` and `make test` each create .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PACKAGES := src/motor_sim src/controllers src/servo_sim
DEMO_OUT ?= runs/demo
# pytest-xdist workers: many tests wait on ROS discovery, timeouts and child processes, so three
# workers keep two cores busy (measured: 3 min 23 s against 4 min 26 s with two).
TEST_WORKERS ?= 3
PYTEST := $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadscope
# The quick tests only compute: one worker per core.
PYTEST_FAST := $(BIN)/python -m pytest -q -n 2 --dist loadscope

.PHONY: setup demo test test-fast test-all lint bench clean browser bytecode

setup: $(STAMP)

# Every node and command is a new Python process that imports ~60 of the project's modules;
# compiled once here they load from __pycache__ even where PYTHONDONTWRITEBYTECODE is set (a
# process then compiles them again each time: ~60 ms per process). pip does the same for
# installed packages; these are editable installs.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q $(PACKAGES) bench

$(STAMP): requirements.txt $(foreach p,$(PACKAGES),$(p)/setup.py)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps $(foreach p,$(PACKAGES),-e $(p))
	touch $(STAMP)

demo: $(STAMP) bytecode
	$(BIN)/servo-sim demo --out $(DEMO_OUT) --overwrite

# Everything CI needs: lint, then every test but the benchmark smoke test (markers: pytest.ini).
test: $(STAMP) browser bytecode
	$(BIN)/ruff check src tests scripts bench
	$(PYTEST) -m "not bench" tests

# A quick check while developing: no ROS processes, nothing slow (under 60 s on two cores).
test-fast: $(STAMP)
	$(BIN)/ruff check src tests scripts bench
	$(PYTEST_FAST) -m "not ros and not slow and not bench" tests

# Every test, the benchmark suite's smoke test included.
test-all: $(STAMP) browser
	$(BIN)/ruff check src tests scripts bench
	$(PYTEST) tests

# The lab's browser tests drive Debian's chromium through Playwright (which cannot download
# its own browsers here); installed when missing and root, else the tests say what is missing.
browser:
	@command -v chromium >/dev/null || [ -n "$$SERVO_SIM_CHROMIUM" ] || [ "$$(id -u)" != 0 ] || \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null)

lint: $(STAMP)
	$(BIN)/ruff check src tests scripts bench

bench: $(STAMP) bytecode
	$(BIN)/servo-sim bench

clean:
	rm -rf $(VENV) ros_ws/build ros_ws/install ros_ws/log
