# The two commands (README): `make demo` runs the main job, `make test` runs every test.
# Both do their own set-up (scripts/setup) and build first.
BUILD ?= build
BUILD_ASAN ?= build-asan
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
DEMO_OUT ?= results

.PHONY: demo test setup build sanitize clean examples-installed

# The main job: the paper's five clinical scenarios in the simulator; prints the summary table
# (also written to $(DEMO_OUT)/summary.md, with metrics, time series and figures per scenario).
demo: build
	PIVOT_MODELS_DIR=$(CURDIR)/models $(BUILD)/apps/pivot scenario all --out $(DEMO_OUT)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)
	$(MAKE) examples-installed

# pivot as a library: install to a temporary prefix, build examples/ out of tree against it with
# find_package(pivot), run the first one on the installed models.
INSTALL_CHECK = $(abspath $(BUILD))/install-check
examples-installed: build
	rm -rf $(INSTALL_CHECK)
	cmake --install $(BUILD) --prefix $(INSTALL_CHECK)/prefix > /dev/null
	cmake -S examples -B $(INSTALL_CHECK)/examples -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=$(INSTALL_CHECK)/prefix
	cmake --build $(INSTALL_CHECK)/examples -j $(JOBS)
	PIVOT_MODELS_DIR=$(INSTALL_CHECK)/prefix/share/pivot/models $(INSTALL_CHECK)/examples/example_01_forward_kinematics

# Unit tests once more under AddressSanitizer + UndefinedBehaviorSanitizer (CI runs this after `make test`).
# Debug (assertions on, Eigen's size checks included) at -O1, as the sanitizers' documentation advises: at -O0
# the finite-difference and inverse-kinematics tests run 5-10x slower. -g1: line tables only (file:line in the
# sanitizers' reports) at a fraction of full debug information's compile and link time.
# PIVOT_TEST_LABELS=unit: only the suites that run here are built.
sanitize: setup
	cmake -S . -B $(BUILD_ASAN) -G Ninja -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-g1 -O1" "-DCMAKE_C_FLAGS_DEBUG=-g1 -O1" -DPIVOT_SANITIZE=ON -DPIVOT_BUILD_BENCH=OFF -DPIVOT_BUILD_EXAMPLES=OFF -DPIVOT_TEST_LABELS=unit $(CMAKE_FLAGS)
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
