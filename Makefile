# The two commands of the quick start: `make demo` and `make test`.
# Both install what is missing (tools/bootstrap.sh), build, and run.
SHELL := /bin/bash
BUILD ?= build
VENV := .venv
PY := $(VENV)/bin/python
HIL := $(VENV)/bin/hil
NETNS := tools/in_netns
JOBS ?= $(shell nproc)
PYTEST_ARGS ?=

.PHONY: all deps build demo test test-c test-py test-vcan test-san lint firmware bench clean codecs fuzz-long

all: build

deps:
	@tools/bootstrap.sh

build: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
	@cmake --build $(BUILD) -j $(JOBS)

build-san: deps
	@cmake -S . -B $(BUILD)-san -G Ninja -DCMAKE_BUILD_TYPE=Debug -DHIL_SANITIZE=ON >/dev/null
	@cmake --build $(BUILD)-san -j $(JOBS)

codecs: deps
	tools/gen_codecs.sh

demo: build
	@mkdir -p out
	$(NETNS) $(HIL) demo --out out

test: build
	@$(MAKE) --no-print-directory test-c test-py test-san test-vcan lint

test-c:
	cd $(BUILD) && ctest --output-on-failure --no-tests=error -j $(JOBS)

test-py:
	$(NETNS) $(VENV)/bin/pytest -q -m "not vcan" $(PYTEST_ARGS) tests

# Short HIL runs on the ASan + UBSan build (tests/hil/test_sanitizers.py, test_heli_san.py);
# builds only what that run needs in build-san/ (make build-san: everything).
test-san: deps
	@cmake -S . -B $(BUILD)-san -G Ninja -DCMAKE_BUILD_TYPE=Debug -DHIL_SANITIZE=ON >/dev/null
	@cmake --build $(BUILD)-san -j $(JOBS) --target plant joint_ctrl flight_ctrl_node
	HIL_SAN=1 HIL_SAN_BUILD_DIR=$(BUILD)-san $(NETNS) $(VENV)/bin/pytest -q $(PYTEST_ARGS) tests/hil/test_sanitizers.py tests/hil/test_heli_san.py

test-vcan:
	$(HIL) vm -- $(VENV)/bin/pytest -q -m vcan $(PYTEST_ARGS) tests

lint:
	$(VENV)/bin/ruff check hil_bridge tests tools

firmware: deps
	@cmake -S . -B $(BUILD)/arm -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake >/dev/null
	@cmake --build $(BUILD)/arm

bench: build
	$(NETNS) $(HIL) bench transport
	$(NETNS) $(HIL) bench plant
	$(NETNS) $(HIL) bench firmware
	$(NETNS) $(HIL) bench youbot

# every libFuzzer harness for 10^7 executions (docs/transport.md "Fuzzing", the figures)
fuzz-long: deps
	HIL_FUZZ_RUNS=10000000 tests/fuzz/run.sh

clean:
	rm -rf $(BUILD) $(BUILD)-san out
