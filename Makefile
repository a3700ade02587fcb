# Thin wrapper over CMake (CMakeLists.txt is the source of truth).
BUILD ?= build
JOBS ?= $(shell nproc)
DATA ?= $(abspath ../shared/data)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test bench demo experiments clean
all: build

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DCOTREG_DATA_DIR=$(DATA) $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

bench: build
	@cmake --build $(BUILD) -j $(JOBS) --target benchmarks

demo: build
	@$(BUILD)/cotreg demo --data $(DATA)

experiments: configure
	@cmake --build $(BUILD) -j $(JOBS) --target experiments_build && experiments/run_all.sh $(BUILD) --data $(DATA)

clean:
	rm -rf $(BUILD)
