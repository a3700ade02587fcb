# Thin wrapper over CMake (CMakeLists.txt is the source of truth).
BUILD ?= build
JOBS ?= $(shell nproc)
DATA ?= $(abspath ../shared/data)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test sanitize bench demo experiments clean
all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DCOTREG_DATA_DIR=$(DATA) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

# The whole suite built with ASan + UBSan (-fno-sanitize-recover: any report fails its test) in
# $(BUILD)-asan. About 19 min to build from scratch and 7.5-9 min to run on 2 cores; not part of CI.
# The CLI script tests get 3000 s: instrumented, the plane rotation search's 73 passes outlast 300 s.
sanitize: deps
	@cmake -S . -B $(BUILD)-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOTREG_SANITIZE=address,undefined \
	  -DCOTREG_BUILD_BENCH=OFF -DCOTREG_DATA_DIR=$(DATA) -DCOTREG_CLI_TEST_TIMEOUT=3000 $(CMAKE_FLAGS) >/dev/null
	@cmake --build $(BUILD)-asan -j $(JOBS)
	@cd $(BUILD)-asan && ASAN_OPTIONS=detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
	  UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j $(JOBS) --timeout 3000

bench: build
	@cmake --build $(BUILD) -j $(JOBS) --target benchmarks

demo: build
	@$(BUILD)/cotreg demo --data $(DATA)

experiments: configure
	@cmake --build $(BUILD) -j $(JOBS) --target experiments_build && experiments/run_all.sh $(BUILD) --data $(DATA)

clean:
	rm -rf $(BUILD)
