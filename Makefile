# The two commands (README): `make demo` runs the main job, `make test` runs every test.
# Both do their own set-up (scripts/setup) and build first.
BUILD ?= build
BUILD_ASAN ?= build-asan
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
DEMO_OUT ?= results

.PHONY: demo test setup build sanitize clean

# The main job: the paper's five clinical scenarios in the simulator; prints the summary table
# (also written to $(DEMO_OUT)/summary.md, with metrics, time series and figures per scenario).
demo: build
	PIVOT_MODELS_DIR=$(CURDIR)/models $(BUILD)/apps/pivot scenario all --out $(DEMO_OUT)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# Unit tests once more under AddressSanitizer + UndefinedBehaviorSanitizer (CI runs this after `make test`).
sanitize: setup
	cmake -S . -B $(BUILD_ASAN) -G Ninja -DCMAKE_BUILD_TYPE=Debug -DPIVOT_SANITIZE=ON -DPIVOT_BUILD_BENCH=OFF -DPIVOT_BUILD_EXAMPLES=OFF $(CMAKE_FLAGS)
	cmake --build $(BUILD_ASAN) -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir $(BUILD_ASAN) --output-on-failure -j $(JOBS) -L unit

setup:
	scripts/setup

build: setup
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)

clean:
	rm -rf $(BUILD) $(BUILD_ASAN)
